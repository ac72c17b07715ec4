"""Change detectors on residuals: a two-sided CUSUM with fixed threshold (Page, 1954).

    g⁺(k) = max(0, g⁺(k−1) + z(k) − ν),   g⁻(k) = max(0, g⁻(k−1) − z(k) − ν)

with z the residual divided by its fault-free scale σ and ν the drift allowance (half the
smallest shift to detect, in σ); an alarm while max(g⁺, g⁻) > h. The statistic adapts its
evidence to the shift: a large jump alarms in one sample, a small persistent bias after a
few, white noise of unit variance almost never (average run length grows as exp(2νh)).

Examples
--------
>>> c = Cusum(CusumConfig(sigma=1.0, drift=1.0, threshold=8.0))
>>> [c.step(3.0) for _ in range(5)]  # g grows by 3 − 1 = 2 per sample
[False, False, False, False, True]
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
        """Both statistics back to zero."""
        self.g_pos = self.g_neg = 0.0

    @property
    def statistic(self) -> float:
        return max(self.g_pos, self.g_neg)

    @property
    def sign(self) -> int:
        return 1 if self.g_pos >= self.g_neg else -1

    def step(self, residual: float) -> bool:
        """Feed one residual (its unit; NaN is skipped); True while in alarm."""
        c = self.config
        if math.isfinite(residual):
            z = residual / c.sigma
            self.g_pos = max(0.0, self.g_pos + z - c.drift)
            self.g_neg = max(0.0, self.g_neg - z - c.drift)
        return self.statistic > c.threshold
