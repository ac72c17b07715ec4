"""Change detectors on residuals: a two-sided CUSUM with fixed threshold (Page, 1954).

    g⁺(k) = max(0, g⁺(k−1) + z(k) − ν),   g⁻(k) = max(0, g⁻(k−1) − z(k) − ν)

with z the residual divided by its fault-free scale σ and ν the drift allowance (half the
smallest shift to detect, in σ); an alarm while max(g⁺, g⁻) > h. The statistic adapts its
evidence to the shift: a large jump alarms in one sample, a small persistent bias after a
few, white noise of unit variance almost never (average run length grows as exp(2νh)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.validation import require_positive

__all__ = ["CusumConfig", "Cusum"]


@dataclass(frozen=True)
class CusumConfig:
    """Attributes
    ----------
    sigma : float
        Fault-free scale of the residual (its unit).
    drift : float
        ν [σ].
    threshold : float
        h [σ].
    """

    sigma: float
    drift: float = 1.0
    threshold: float = 8.0

    def __post_init__(self) -> None:
        require_positive(self, "sigma", "drift", "threshold")


class Cusum:
    """``step(residual) -> bool`` (alarm); ``g_pos``, ``g_neg`` hold the statistics."""

    def __init__(self, config: CusumConfig) -> None:
        self.config = config
        self.g_pos = 0.0
        self.g_neg = 0.0

    def reset(self) -> None:
        self.g_pos = self.g_neg = 0.0

    @property
    def statistic(self) -> float:
        return max(self.g_pos, self.g_neg)

    @property
    def sign(self) -> int:
        return 1 if self.g_pos >= self.g_neg else -1

    def step(self, residual: float) -> bool:
        c = self.config
        if math.isfinite(residual):
            z = residual / c.sigma
            self.g_pos = max(0.0, self.g_pos + z - c.drift)
            self.g_neg = max(0.0, self.g_neg - z - c.drift)
        return self.statistic > c.threshold
