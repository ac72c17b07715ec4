"""Inlet sensor steps, and the outlet's verdict on them (rule 1 of the supervisor).

The inlet is the bottom of the storage tank: it moves slowly, except when the tank is
switched, when it may fall tens of degrees in minutes. A jump of the reading beyond
``inlet_jump_c`` in one sample is taken at once as a sensor's step: its size goes into the
inlet bias, and the controller and the residual models get reading − bias. Then the outlet
decides. The oil in the loops entered before the jump, so the outlet cannot tell anything
for the loops' transport delay (``inlet_delay_samples``, which the lumped balance does not
model); over the next ``inlet_verify_samples`` the energy balance fed with the raw inlet is
compared with the one fed with the corrected inlet. If the raw one fits much better (below
``verify_ratio`` times its sum of squares), the inlet really changed and the bias is
withdrawn; otherwise the sensor's step is confirmed. Until then the step is ``pending``: it
is corrected, but not alarmed.

A tank switch also shows before the outlet can: the tank's temperature moves on for minutes,
while a sensor steps once and stays. A pending step that the reading continues in the same
direction by more than ``inlet_ramp_c`` in the next sample is withdrawn at once, and no new
step is taken while the reading keeps moving by more than that per sample.

Examples
--------
>>> from workbench.diagnosis.events import Diagnosis
>>> from workbench.diagnosis.supervisor_config import SupervisorConfig
>>> check, d = InletCheck(SupervisorConfig()), Diagnosis()
>>> check.corrected_c(180.0, d), check.corrected_c(190.0, d), check.pending  # a 10 °C jump
(180.0, 180.0, True)
"""

from __future__ import annotations

import math

from workbench.diagnosis.events import Diagnosis, Event
from workbench.diagnosis.supervisor_config import SupervisorConfig

__all__ = ["InletCheck"]


class InletCheck:
    """The inlet's bias: ``corrected_c`` each sample before the residuals, ``verify`` after."""

    def __init__(self, config: SupervisorConfig) -> None:
        self.config = config
        self._t_in_prev = float("nan")
        self._raw_prev = float("nan")
        self._step_sign = 0.0
        self._ramp = False  # the inlet is moving: no new steps
        self._verify: list[float] | None = None  # Σ e² of the raw-inlet and corrected balances, samples

    @property
    def moving(self) -> bool:
        """True while the inlet is taken as moving (after a withdrawn step, as long as the
        reading changes by more than ``inlet_ramp_c`` per sample)."""
        return self._ramp

    @property
    def pending(self) -> bool:
        """True while the outlet has not yet decided on the last inlet step."""
        return self._verify is not None

    def corrected_c(self, t_in_c: float, d: Diagnosis) -> float:
        """The inlet reading ``t_in_c`` less its bias [°C], after looking for a step of the sensor
        (recorded in ``d``)."""
        c = self.config
        raw_change = t_in_c - self._raw_prev
        if math.isfinite(t_in_c):
            self._raw_prev = t_in_c
        moving = math.isfinite(raw_change) and abs(raw_change) > c.inlet_ramp_c
        if self.pending and moving and raw_change * self._step_sign > 0 and Event.INLET_STEP not in d.events:
            d.bias_t_in_c = 0.0  # the reading moves on: the inlet is changing, as a tank does
            d.events.append(Event.INLET_STEP_WITHDRAWN)
            self._verify, self._ramp = None, True
        self._ramp = self._ramp and moving
        t_in = t_in_c - d.bias_t_in_c
        if (not self._ramp and math.isfinite(t_in) and math.isfinite(self._t_in_prev)
                and abs(t_in - self._t_in_prev) > c.inlet_jump_c):
            d.bias_t_in_c += t_in - self._t_in_prev
            self._step_sign = math.copysign(1.0, t_in - self._t_in_prev)
            t_in = t_in_c - d.bias_t_in_c
            d.events.append(Event.INLET_STEP)
            self._verify = [0.0, 0.0, 0]  # the outlet will tell a real change from a sensor's
        if d.bias_t_in_c and abs(d.bias_t_in_c) < c.bias_clear_c:
            d.bias_t_in_c = 0.0
            d.events.append(Event.INLET_CLEARED)
            self._verify = None
            t_in = t_in_c
        if math.isfinite(t_in):
            self._t_in_prev = t_in
        return t_in

    def verify(self, res: dict[str, float], d: Diagnosis) -> bool:
        """One sample of the outlet's verdict on a pending step; True when it withdraws the
        bias (the inlet really changed: use the raw reading from now on)."""
        v, c = self._verify, self.config
        if v is None or Event.INLET_STEP in d.events:
            return False
        v[2] += 1
        if v[2] <= c.inlet_delay_samples:  # the oil that entered after the step is not out yet
            return False
        v[0] += res["energy_balance_raw_inlet_c"] ** 2
        v[1] += res["energy_balance_c"] ** 2
        if v[2] < c.inlet_delay_samples + c.inlet_verify_samples:
            return False
        self._verify = None
        if v[0] < c.verify_ratio * v[1]:  # the outlet answered the raw reading
            d.bias_t_in_c = 0.0
            d.events.append(Event.INLET_STEP_WITHDRAWN)
            return True
        return False
