"""Steady-state offset compensator (paper eq. 6, described there in words; docs/control.md).

    e(k) = r(k) − y(k),   α(e) = exp(−κ e²),   ε(k) = ε(k−1) + g·α(e(k))·e(k),   |ε| ≤ ε_max

and the MPC receives r(k) + ε(k). Near the set point α ≈ 1 and ε integrates the error,
removing a constant model–plant mismatch; far from it (a reference step, a transient)
α ≈ 0 and ε holds, which prevents wind-up. With κ = 0.005 °C⁻², α(10 °C) = 0.61 and
α(30 °C) = 0.011.

Examples
--------
>>> oc = OffsetCompensator()
>>> round(oc.step(250.0, 248.0), 3)  # 2 °C below: ε grows by g·α(2)·2
250.059
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.validation import require_positive

__all__ = ["OffsetConfig", "OffsetCompensator"]


@dataclass(frozen=True)
class OffsetConfig:
    """Settings of the offset compensator.

    Attributes
    ----------
    kappa : float
        κ [1/°C²]: width of the region where ε integrates (paper reading: 0.005).
    gain : float
        Integration gain g per sample [-]. The paper's words give none (g = 1); at Ts = 15 s
        g = 1 is an integrator far faster than the field's minutes-long response, and slower
        gains track better (docs/control.md): 0.03 is the default.
    max_offset_c : float
        Bound on |ε| [°C].
    """

    kappa: float = 0.005
    gain: float = 0.03
    max_offset_c: float = 30.0

    def __post_init__(self) -> None:
        require_positive(self, "kappa", "gain", "max_offset_c")


class OffsetCompensator:
    """``step(reference_c, measured_c) -> shifted reference`` r + ε."""

    def __init__(self, config: OffsetConfig | None = None) -> None:
        self.config = config or OffsetConfig()
        self.offset_c = 0.0

    def alpha(self, error_c: float) -> float:
        """α(e) = exp(−κ e²) [-] of an error ``error_c`` [°C]."""
        return math.exp(-self.config.kappa * error_c * error_c)

    def step(self, reference_c: float, measured_c: float) -> float:
        """The shifted reference r + ε [°C]; ε integrates only while the reading is finite."""
        if math.isfinite(measured_c):
            e = reference_c - measured_c
            c = self.config
            self.offset_c = min(max(self.offset_c + c.gain * self.alpha(e) * e, -c.max_offset_c), c.max_offset_c)
        return reference_c + self.offset_c
