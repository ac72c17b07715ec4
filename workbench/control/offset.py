"""Steady-state offset compensator (paper eq. 6, described there in words; docs/control.md).

    e(k) = r(k) − y(k),   α(e) = exp(−κ e²),   ε(k) = ε(k−1) + g·α(e(k))·e(k),   |ε| ≤ ε_max

and the MPC receives r(k) + ε(k). Near the set point α ≈ 1 and ε integrates the error,
removing a constant model–plant mismatch; far from it (a reference step, a transient)
α ≈ 0 and ε holds, which prevents wind-up. With κ = 0.005 °C⁻², α(10 °C) = 0.61 and
α(30 °C) = 0.011.

ε also holds while the measured inlet temperature is in transient (conditional integration):
while the inlet readings of the last ``inlet_window_samples`` span more than
``inlet_hold_range_c``, the outlet error is the field's answer to a measured disturbance
that the model and the MPC already see, not a steady offset, and integrating it winds ε up
in one direction and then the other as the oil of the changed inlet passes the loops. The
smooth drift of a storage tank (a few °C per hour) never holds it. The window (5 min) and
the range (3 °C) are chosen on paper-5.3, whose 50 °C inlet perturbation ends 7 min before
an outlet sensor fault, and on the logged real days, whose inlet wobbles (docs/control.md).

Examples
--------
>>> oc = OffsetCompensator()
>>> round(oc.step(250.0, 248.0), 3)  # 2 °C below: ε grows by g·α(2)·2
250.059
>>> held = OffsetCompensator()
>>> [round(held.step(250.0, 248.0, t_in), 3) for t_in in (180.0, 176.0)]  # the inlet falls 4 °C: ε holds
[250.059, 250.059]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.control.inlet_transient import InletTransient
from workbench.validation import require_int, require_positive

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
    inlet_window_samples : int
        Samples of inlet readings the transient test looks back over (20 samples = 5 min at
        Ts = 15 s).
    inlet_hold_range_c : float
        ε holds while the inlet readings of that window span more than this [°C].
    """

    kappa: float = 0.005
    gain: float = 0.03
    max_offset_c: float = 30.0
    inlet_window_samples: int = 20
    inlet_hold_range_c: float = 3.0

    def __post_init__(self) -> None:
        require_positive(self, "kappa", "gain", "max_offset_c", "inlet_hold_range_c")
        require_int(self, "inlet_window_samples")


class OffsetCompensator:
    """``step(reference_c, measured_c, inlet_c) -> shifted reference`` r + ε."""

    def __init__(self, config: OffsetConfig | None = None) -> None:
        self.config = config or OffsetConfig()
        self.offset_c = 0.0
        self._inlet = InletTransient(self.config.inlet_window_samples, self.config.inlet_hold_range_c)

    def alpha(self, error_c: float) -> float:
        """α(e) = exp(−κ e²) [-] of an error ``error_c`` [°C]."""
        return math.exp(-self.config.kappa * error_c * error_c)

    @property
    def inlet_transient(self) -> bool:
        """True while the inlet readings of the window span more than ``inlet_hold_range_c``."""
        return self._inlet.transient

    def step(self, reference_c: float, measured_c: float, inlet_c: float = math.nan) -> float:
        """The shifted reference r + ε [°C] for the set point ``reference_c`` [°C], the outlet
        reading ``measured_c`` [°C] and the inlet reading ``inlet_c`` [°C] (NaN: unknown);
        ε integrates only while the outlet reading is finite and the inlet is not in transient."""
        transient = self._inlet.update(inlet_c)  # every inlet reading enters the window
        if math.isfinite(measured_c) and not transient:
            e = reference_c - measured_c
            c = self.config
            self.offset_c = min(max(self.offset_c + c.gain * self.alpha(e) * e, -c.max_offset_c), c.max_offset_c)
        return reference_c + self.offset_c
