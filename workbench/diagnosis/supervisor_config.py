"""Thresholds of the supervisor's detection, isolation and accommodation rules
(:mod:`workbench.diagnosis.supervisor` describes the rules they set).

Examples
--------
>>> SupervisorConfig().inlet_jump_c
4.0
>>> SupervisorConfig(stuck_samples=0)
Traceback (most recent call last):
...
workbench.errors.ConfigError: SupervisorConfig.stuck_samples must be a positive integer, got 0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from workbench.diagnosis.detectors import CusumConfig
from workbench.errors import ConfigError

__all__ = ["SupervisorConfig"]


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of detection and isolation (see the module docstring).

    Attributes
    ----------
    inlet_jump_c : float
        Inlet step per sample taken as a sensor fault [°C].
    inlet_ramp_c : float
        A pending inlet step that the reading continues in the same direction by more than
        this in the next sample [°C] is a real change (the tank), withdrawn at once.
    inlet_delay_samples, inlet_verify_samples : int
        After an inlet step, the samples skipped (the loops' transport delay: 87 l per loop
        at 0.6 l/s is 145 s) and the samples over which the outlet then decides between a
        sensor's step and a real change of the inlet.
    outlet_jump_sigma, outlet_jump_min_c : float
        Outlet step: the innovation's change over one sample in predicted standard deviations,
        and the reading's in °C.
    stuck_samples : int
        Consecutive samples with an identical outlet reading after which the sensor is
        taken as stuck (the simulated sensor has 0.1 °C of noise; a quantised one needs a
        longer count).
    outlet_trend_c : float
        An outlet step must also differ from the reading's previous one-sample change by
        this much [°C] (0 disables): a sensor steps out of the trend, while a fast real rise
        under the closed loop changes by similar amounts sample after sample.
    bias_clear_c : float
        |bias| below which a sensor counts as healthy again [°C].
    confirm_samples, confirm_sigma : int, float
        An outlet step is tentative for this many samples and is withdrawn if the corrected
        reading then leaves the model by more than ``confirm_sigma`` predicted standard
        deviations (a real sudden change, such as stagnant oil flushed on reconnection).
    verify_samples, verify_ratio : int, float
        Window [samples] and ratio of the check of a subtracted outlet bias (see 4.): when
        loops are reconnected, the flush of their stagnant oil looks like a sensor step, and
        without the check it would be subtracted for the rest of the day.
    misfit_factor, misfit_memory_samples : float, int
        A subtracted outlet bias is withdrawn only when the corrected reading's energy balance
        misfits by more than ``misfit_factor`` times the mean square the balance has on this
        plant when healthy (learnt over ``misfit_memory_samples``): on a plant that differs
        from the lumped model, its standing misfit is no evidence against the bias.
    cloud_step_w_m2, cloud_hold_samples : float, int
        An irradiance change beyond ``cloud_step_w_m2`` in one sample (a cloud edge) pauses
        the slow-fault CUSUMs of the energy-balance and innovation residuals for
        ``cloud_hold_samples`` samples: the models' transient errors after a cloud edge are
        expected, not a fault (the price: slow faults that start under clouds are found later).
        A moving inlet (a tank switch, see ``inlet_ramp_c``) holds them likewise.
    low_sun_w_m2 : float
        Below this irradiance [W/m²] the same CUSUMs are paused too (0 disables): under deep
        clouds at minimum flow both models drift from the plant for minutes, while the heat a
        parameter fault removes, and so the evidence for it, shrinks with the sun.
    transient_step_c : float
        Likewise, a change of the (corrected) outlet reading beyond this in one sample [°C]
        pauses them: the lumped energy balance has no transport delay, so it is wrong
        during fast closed-loop transients (set to inf to disable).
    flow_isolation_samples : int
        Samples after a flow alarm over which the two energy balances are compared: the
        lumped balances have no transport delay, so too short a window takes pump faults for
        flow-meter faults, and too long a one starts the correction late (docs/diagnosis.md).
    actuator_gain, actuator_limit_l_s : float
        Per-sample gain [-] of the pump-error estimate that corrects the command, and its
        limit [l/s] (reached: the pump is taken as stuck and the correction dropped).
    defocus_above_c, refocus_below_c, defocus_step : float
        The overheating interlock (see 7.): outlet temperature [°C] above which collectors
        are defocused, below which they are refocused, and the share of the field moved per
        sample [-]. ``defocus_step`` = 0 disables it.
    flush_samples : int
        After loops are reconnected (the valve states' count of open loops rises), their
        stagnant oil, cooled in the dark, and their cold receivers flush through the outlet
        for a few minutes. Until the reading is back within ``outlet_jump_min_c`` of the
        model's estimate, for at most this many samples, the controller controls on the open
        loops' outlet, solved from the reading with the returning loops' nominal models
        (:mod:`~workbench.diagnosis.returning_loops`; on the model's estimate, as for a lost
        reading, where those are not known), adaptation is frozen and the slow-fault CUSUMs
        pause (0 disables). The default, 10 min, is about four loop volumes
        (4 × 87 l) at 0.6 l/s per loop: the stagnant oil and the receivers it must warm.
    preheat_dip_c, preheat_max_c, preheat_lead_s, preheat_hold_s, preheat_follow_delay_s : float
        An announced reconnection prepared
        (:class:`~workbench.diagnosis.reconnection_preheat.ReconnectionPreheat`): the dip
        below the set point allowed in the mix as the valves open [°C]; the highest raised
        set point [°C] (under ``refocus_below_c``, so that the interlock stays out of it); how
        long before the reconnection the set point is raised [s] (``preheat_lead_s`` = 0
        disables it); over how long the raise falls back to nothing once one loop volume
        has passed after the reconnection, where the returning loops are not modelled [s];
        and how late the raise follows the returning loops' forecast outlet once they are
        back [s]. The lead, the fall and the delay come from sweeps on
        paper-5.3 with nmpc-oc (docs/diagnosis.md): 4 min is the shortest lead that halves
        the dip, a longer one holds the open loops hot for longer (a hotter outlet and a
        larger day's error for a shallower dip); following the forecast at once lets the
        one-move MPC pull the open loops down early, following it later overshoots more.
        Only a controller with its own model of the outlet (``predicts_without_outlet``: the
        neural MPCs) is prepared for: pi-ff on paper-5.3 halves the dip too, but its
        integral lags the falling raise (an overshoot of 18.6 °C after it, against 0.1 °C
        unprepared, and the day's IAE 5.86 against 4.84 °C·h).
    energy, innovation, flow : CusumConfig
        CUSUMs of the energy-balance [°C], normalised innovation [-] and flow [l/s] residuals.
        The neural model's innovation is biased under passing clouds, so its CUSUM's high
        threshold only catches gross model failures; slow faults are found by the energy
        balance.

    The defaults of ``transient_step_c``, ``outlet_trend_c``, ``low_sun_w_m2`` and the energy
    threshold come from a sweep over random cloudy days, checked on other days by the
    shipped campaign ``diagnosis-tuning`` (docs/diagnosis.md); ``workbench campaign
    diagnosis-tuning`` reruns the comparison.
    """

    inlet_jump_c: float = 4.0
    inlet_ramp_c: float = 2.0
    inlet_delay_samples: int = 8
    inlet_verify_samples: int = 16
    outlet_jump_sigma: float = 3.0
    outlet_jump_min_c: float = 5.0
    outlet_trend_c: float = 5.0
    stuck_samples: int = 3
    bias_clear_c: float = 1.5
    confirm_samples: int = 4
    confirm_sigma: float = 3.0
    verify_samples: int = 40
    verify_ratio: float = 0.25
    misfit_factor: float = 4.0
    misfit_memory_samples: int = 240
    cloud_step_w_m2: float = 40.0
    cloud_hold_samples: int = 12
    low_sun_w_m2: float = 500.0
    transient_step_c: float = 3.0
    flow_isolation_samples: int = 20
    actuator_gain: float = 0.3
    actuator_limit_l_s: float = 3.0
    defocus_above_c: float = 300.0
    refocus_below_c: float = 290.0
    defocus_step: float = 0.1
    flush_samples: int = 40
    preheat_dip_c: float = 10.0
    preheat_max_c: float = 288.0
    preheat_lead_s: float = 240.0
    preheat_hold_s: float = 300.0
    preheat_follow_delay_s: float = 60.0
    energy: CusumConfig = CusumConfig(sigma=3.0, drift=1.5, threshold=50.0)
    innovation: CusumConfig = CusumConfig(sigma=2.0, drift=1.5, threshold=200.0)
    flow: CusumConfig = CusumConfig(sigma=0.05, drift=2.0, threshold=15.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, CusumConfig):
                continue
            infinite_ok = f.name in ("transient_step_c", "outlet_trend_c")  # inf switches the gate off
            if (isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or v < 0
                    or (math.isinf(v) and not infinite_ok)):
                raise ConfigError(f"SupervisorConfig.{f.name} must be a {'' if infinite_ok else 'finite '}number >= 0, "
                                  f"got {v!r}")
        if self.refocus_below_c >= self.defocus_above_c or self.defocus_step > 1.0:
            raise ConfigError(f"SupervisorConfig: refocus_below_c ({self.refocus_below_c}) must be below "
                             f"defocus_above_c ({self.defocus_above_c}) and defocus_step ({self.defocus_step}) at most 1")
        if not isinstance(self.flush_samples, int):
            raise ConfigError(f"SupervisorConfig.flush_samples must be an integer >= 0, got {self.flush_samples!r}")
        for name in ("stuck_samples", "verify_samples", "flow_isolation_samples", "inlet_verify_samples", "misfit_memory_samples",
                     "inlet_delay_samples"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ConfigError(f"SupervisorConfig.{name} must be a positive integer, got {v!r}")
