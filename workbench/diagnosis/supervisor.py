"""The supervisor: detect, isolate and accommodate faults around any controller.

Each sample, before the controller sees the readings:

1. **inlet sensor** — a jump of the inlet reading larger than ``inlet_jump_c`` in one sample
   (the tank cannot do that) is taken as a sensor step; its size is added to the inlet
   bias estimate, and the controller (and the residual model) get reading − bias;
2. **residuals** — :class:`~workbench.diagnosis.residuals.ResidualGenerator` on the corrected
   readings. An outlet reading that is missing, or has not changed by a single bit for
   ``stuck_samples`` samples (a live sensor always moves with its noise), is not used:
   the model runs on without it and the controller controls on the model's estimate
   until the sensor is back (a controller with its own model, ``predicts_without_outlet``,
   as the neural MPC, is handed no reading and controls on its own estimate);
3. **outlet sensor** — a one-sample change of the reading of over ``outlet_jump_min_c`` °C
   that also exceeds the model's predicted change and the reading's own previous change
   by as much (a step out of the trend, not a fast real rise), with an innovation beyond ``outlet_jump_sigma``
   standard deviations and an independent energy-balance residual of the same sign, is a
   sensor step; the excess (the model's estimate of the step) is added to the bias, and the
   controller controls on reading − bias;
   The step stays tentative for ``confirm_samples`` samples and is withdrawn if the corrected
   reading then departs from the model (a real sudden change);
4. a bias back within ``bias_clear_c`` of zero (the opposite step at the fault's end)
   clears that sensor; and an outlet bias is checked for as long as it is subtracted: the
   energy-balance observer fed with the raw reading runs beside the one fed with the
   corrected reading, and if over ``verify_samples`` samples the raw one fits the physics
   much better (mean squared residual below ``verify_ratio`` times the other's), the step
   was real (stagnant oil flushed when loops are reconnected, say) and the bias is withdrawn;
5. **actuator / parameter faults** — CUSUMs on the flow residual and on the energy-balance
   and innovation residuals raise an alarm for slow faults (loop disconnection, soiling, a
   pump bias). A flow alarm is isolated over ``flow_isolation_samples`` samples by which of
   two energy balances fits the outlet, one driven by the measured flow and one by the
   flow the pump model says the command delivered: the first means the pump is at fault
   (**actuator**), the second the flow meter (**flow sensor**). An actuator fault is
   accommodated: the commanded flow is corrected by a running estimate of the pump's
   error (measured − modelled flow), so the pump delivers what the controller asked;
   if that estimate runs to its limit the pump is not responding (stuck) and the
   correction is dropped. A flow-meter fault is accommodated by handing the controller
   the pump model's flow instead of the reading. Parameter faults are not accommodated, but
6. on any alarm the controller's adaptation is **frozen** (a fault must not be learned into
   the model) and resumes when every alarm has cleared. Letting it learn a parameter fault
   (a real change of the plant) was tried on 10 days with scattered clouds: it did not
   lower the tracking error in the fault windows, and after a 30 % optical loss ended the
   adapted model drove the outlet to 348 °C (310 °C frozen).

7. **overheating** — whatever the cause (a stuck pump cannot be accommodated by the flow),
   while the outlet (the corrected reading, or the model's estimate when the reading is
   lost) is above ``defocus_above_c`` the supervisor defocuses a further
   ``defocus_step`` of the collectors each sample, and refocuses them by the same steps
   once it is below ``refocus_below_c``: the field's own protection, as ACUREX's collectors
   defocus to keep the oil below its limit. The residual models are given the irradiance
   times the focused share, the sun the field actually collects; the controller is told the
   full sun, so that its flow stays where the focused field needs it (told the reduced sun,
   it cut the flow, and each refocusing overheated the outlet again).

The isolated class, the alarm, the biases and the residuals go to the controller's info
(and so to the run's MCAP log under /control).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from workbench.control.base import ControlAction, Controller, Observation, Reference
from workbench.diagnosis.detectors import Cusum, CusumConfig
from workbench.diagnosis.residuals import RESIDUALS, ResidualGenerator

#: Isolated classes (codes logged as floats in ``diag_class``).
CLASSES = ("none", "sensor_offset:t_out_c", "sensor_offset:t_in_c", "actuator", "parameter", "sensor:flow_l_s",
           "sensor_stuck:t_out_c", "sensor_missing:t_out_c")


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of detection and isolation (see the module docstring).

    Attributes
    ----------
    inlet_jump_c : float
        Inlet step per sample taken as a sensor fault [°C].
    outlet_jump_sigma, outlet_jump_min_c : float
        Outlet step: innovation in predicted standard deviations, and in °C.
    stuck_samples : int
        Consecutive samples with an identical outlet reading after which the sensor is
        taken as stuck (the simulated sensor has 0.1 °C of noise; a quantised one needs a
        longer count).
    outlet_trend_c : float
        An outlet step must also differ from the reading's previous one-sample change by
        this much [°C] (0 disables): a sensor steps out of the trend, while a fast real rise
        under the closed loop (measured on random cloudy days with nmpc-oc) changes by
        similar amounts sample after sample.
    bias_clear_c : float
        |bias| below which a sensor counts as healthy again [°C].
    confirm_samples, confirm_sigma : int, float
        An outlet step is tentative for this many samples and is withdrawn if the corrected
        reading then leaves the model by more than ``confirm_sigma`` predicted standard
        deviations (a real sudden change, such as stagnant oil flushed on reconnection).
    verify_samples, verify_ratio : int, float
        Window [samples] and ratio of the check of a subtracted outlet bias (see 4.): on
        days with loops reconnected, a flush of stagnant oil was taken for a sensor step
        and, with nothing to clear it, subtracted for the rest of the day (30 °C tracking
        errors on 3 of 10 days).
    cloud_step_w_m2, cloud_hold_samples : float, int
        An irradiance change beyond ``cloud_step_w_m2`` in one sample (a cloud edge) pauses
        the slow-fault CUSUMs of the energy-balance and innovation residuals for
        ``cloud_hold_samples`` samples: the models' transient errors after a cloud edge are
        expected, not a fault (the price: slow faults that start under clouds are found later).
    low_sun_w_m2 : float
        Below this irradiance [W/m²] the same CUSUMs are paused too (0 disables): under deep
        clouds at minimum flow both models drift from the plant (innovations of −16 σ for
        minutes were measured on fault-free cloudy days), while the heat a parameter fault
        removes, and so the evidence for it, shrinks with the sun.
    transient_step_c : float
        Likewise, a change of the (corrected) outlet reading beyond this in one sample [°C]
        pauses them: the lumped energy balance has no transport delay, so it is wrong
        during fast closed-loop transients (set to inf to disable).
    flow_isolation_samples : int
        Samples after a flow alarm over which the two energy balances are compared (the
        lumped balances have no transport delay: with pi-ff on paper-5.1, 8 samples took a
        +1.5 l/s pump bias and a gain loss for flow-meter faults, and 40 started the
        correction so late that it hurt; 20 isolated all the cases tried there, and on the
        ``actuator-accommodation`` campaign 9 of 10 flow-meter offsets).
    actuator_gain, actuator_limit_l_s : float
        Per-sample gain [-] of the pump-error estimate that corrects the command, and its
        limit [l/s] (reached: the pump is taken as stuck and the correction dropped).
    defocus_above_c, refocus_below_c, defocus_step : float
        The overheating interlock (see 7.): outlet temperature [°C] above which collectors
        are defocused, below which they are refocused, and the share of the field moved per
        sample [-]. ``defocus_step`` = 0 disables it.
    energy, innovation, flow : CusumConfig
        CUSUMs of the energy-balance [°C], normalised innovation [-] and flow [l/s] residuals.
        The neural model's innovation is biased under passing clouds (measured on cloudy-day
        with nmpc-oc: threshold 30 → 35 % of samples in alarm, 200 → 4 %), so its CUSUM only
        catches gross model failures; slow faults are found by the energy balance.

    The defaults of ``transient_step_c``, ``outlet_trend_c`` and the energy threshold were
    chosen by a sweep over 16 random cloudy days (fault-free and with slow faults, nmpc-oc,
    seed 77) and checked by the shipped campaign ``diagnosis-tuning`` on other days (seed
    78), where one fault-free day still had alarms under deep clouds; ``low_sun_w_m2`` was
    then chosen on those days (0, 300, 500 W/m² tried) and made no difference on the days of
    seeds 77 and 79 (no false alarms with any of the three; the same faults detected). With
    all of them, ``diagnosis-tuning`` (at 1701422) gives no alarms on any of its 16
    fault-free days, against 11.5 % of the samples (12 days above 0.5 %) with the earlier
    settings, at the price of fewer alarms during faults (on 5 of 16 faulted days against
    9, a figure the earlier false alarms inflate); ``workbench campaign diagnosis-tuning``
    reruns the comparison.
    """

    inlet_jump_c: float = 4.0
    outlet_jump_sigma: float = 3.0
    outlet_jump_min_c: float = 5.0
    outlet_trend_c: float = 5.0
    stuck_samples: int = 3
    bias_clear_c: float = 1.5
    confirm_samples: int = 4
    confirm_sigma: float = 3.0
    verify_samples: int = 40
    verify_ratio: float = 0.25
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
    energy: CusumConfig = CusumConfig(sigma=3.0, drift=1.5, threshold=50.0)
    innovation: CusumConfig = CusumConfig(sigma=2.0, drift=1.5, threshold=200.0)
    flow: CusumConfig = CusumConfig(sigma=0.05, drift=2.0, threshold=15.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, CusumConfig):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or v < 0:
                raise ValueError(f"SupervisorConfig.{f.name} must be a number >= 0, got {v!r}")
        if self.refocus_below_c >= self.defocus_above_c or self.defocus_step > 1.0:
            raise ValueError(f"SupervisorConfig: refocus_below_c ({self.refocus_below_c}) must be below "
                             f"defocus_above_c ({self.defocus_above_c}) and defocus_step ({self.defocus_step}) at most 1")
        for name in ("stuck_samples", "verify_samples", "flow_isolation_samples"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"SupervisorConfig.{name} must be a positive integer, got {v!r}")

    @classmethod
    def from_settings(cls, settings: dict[str, float], where: str = "supervisor") -> "SupervisorConfig":
        """The defaults with ``settings`` applied: ``{"field": v}`` or, for the CUSUMs,
        ``{"energy.threshold": v}``; unknown names are errors naming ``where``."""
        config = cls()
        known = {f.name for f in fields(cls)}
        for key, value in settings.items():
            path = key.split(".")
            if path[0] not in known:
                raise ValueError(f"{where}: unknown supervisor setting {key!r}; known: {sorted(known)}")
            current = getattr(config, path[0])
            if isinstance(current, CusumConfig):
                cknown = {f.name for f in fields(CusumConfig)}
                if len(path) != 2 or path[1] not in cknown:
                    raise ValueError(f"{where}: {key!r} needs a CUSUM field: {path[0]}.{sorted(cknown)}")
                value = replace(current, **{path[1]: value})
            elif len(path) != 1:
                raise ValueError(f"{where}: unknown supervisor setting {key!r}")
            config = replace(config, **{path[0]: value})
        return config


@dataclass
class Diagnosis:
    """The supervisor's view after a sample."""

    fault_class: str = "none"
    alarm: bool = False
    bias_t_out_c: float = 0.0
    bias_t_in_c: float = 0.0
    residuals: dict[str, float] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)


class Supervisor:
    """``step(observation, reference_c) -> ControlAction``: a diagnosing wrapper of ``controller``."""

    def __init__(self, controller: Controller, generator: ResidualGenerator | None = None,
                 config: SupervisorConfig | None = None) -> None:
        self.controller = controller
        self.name = f"{controller.name}+diag"
        self.config = config or SupervisorConfig()
        self.generator = generator or ResidualGenerator()
        self.cusum = {"energy": Cusum(self.config.energy), "innovation": Cusum(self.config.innovation),
                      "flow": Cusum(self.config.flow)}
        self.diagnosis = Diagnosis()
        self._t_in_prev = float("nan")
        self._t_out_prev = float("nan")
        self._change_prev = 0.0
        self._t_out_raw_prev = float("nan")
        self._same_count = 0
        self._pending = 0
        self._bias_before = 0.0
        self._verify = [0.0, 0.0, 0]  # Σ e² of the raw-reading and corrected-reading balances, samples
        self._irr_prev = float("nan")
        self._cloud_hold = 0
        self._cmd_total_prev = float("nan")
        self._flow_fit = [0.0, 0.0, 0]  # Σ e² of the measured-flow and the commanded-flow balances, samples
        self._flow_class: str | None = None
        self.pump_error_l_s = 0.0  # estimate of measured − modelled delivered flow (actuator faults)
        self._pump_stuck = False
        self.focus = 1.0  # share of the collectors focused (the overheating interlock)

    def _freeze(self, on: bool) -> None:
        hook = getattr(self.controller, "freeze" if on else "unfreeze", None)
        if hook is not None:
            hook()

    def _isolate_flow(self, flow_alarm: bool, res: dict[str, float]) -> None:
        """Pump or flow meter: the energy balance that fits the outlet over the first samples
        of a flow alarm is driven by the true flow. Reset when the alarm clears."""
        if not flow_alarm:
            self._flow_fit = [0.0, 0.0, 0]
            self._flow_class = None
            self.pump_error_l_s = 0.0
            self._pump_stuck = False
            return
        if self._flow_class is None:
            fit = self._flow_fit
            fit[0] += res["energy_balance_c"] ** 2
            fit[1] += res["energy_balance_cmd_c"] ** 2
            fit[2] += 1
            if fit[2] >= self.config.flow_isolation_samples:
                self._flow_class = "actuator" if fit[0] <= fit[1] else "sensor:flow_l_s"

    @property
    def preview_samples(self) -> int:
        """The wrapped controller's reference preview (the reference is passed through)."""
        return int(getattr(self.controller, "preview_samples", 0) or 0)

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        c = self.config
        d = self.diagnosis
        d.events = []
        # 1. inlet sensor steps
        t_in = observation.t_in_c - d.bias_t_in_c
        if math.isfinite(t_in) and math.isfinite(self._t_in_prev) and abs(t_in - self._t_in_prev) > c.inlet_jump_c:
            d.bias_t_in_c += t_in - self._t_in_prev
            t_in = observation.t_in_c - d.bias_t_in_c
            d.events.append("inlet step")
        if d.bias_t_in_c and abs(d.bias_t_in_c) < c.bias_clear_c:
            d.bias_t_in_c = 0.0
            d.events.append("inlet cleared")
            t_in = observation.t_in_c
        if math.isfinite(t_in):
            self._t_in_prev = t_in
        # the collectors defocused by the interlock (7.) collect that much less of the sun
        corrected = replace(observation, t_in_c=t_in, t_out_c=observation.t_out_c - d.bias_t_out_c,
                            irradiance_w_m2=observation.irradiance_w_m2 * self.focus)
        # 2. residuals, without an outlet reading that is missing or stuck
        raw = observation.t_out_c
        self._same_count = self._same_count + 1 if raw == self._t_out_raw_prev else 0
        self._t_out_raw_prev = raw
        outlet_lost = ("sensor_missing:t_out_c" if not math.isfinite(raw) else
                       "sensor_stuck:t_out_c" if self._same_count >= c.stuck_samples else None)
        cmd_prev = self._cmd_total_prev if math.isfinite(self._cmd_total_prev) else observation.flow_l_s
        res = self.generator.step(corrected, cmd_prev, outlet_valid=outlet_lost is None, raw_t_out_c=raw)
        d.residuals = res
        if outlet_lost is not None and math.isfinite(self.generator.y_pred_c):
            corrected = replace(corrected, t_out_c=self.generator.y_pred_c)  # the model's estimate
        # 3. outlet sensor steps: the reading's own one-sample change beyond the model's
        if self._pending > 0:
            if abs(res["innovation"]) > c.confirm_sigma:
                d.bias_t_out_c = self._bias_before
                self._pending = 0
                d.events.append("outlet step withdrawn")
                corrected = replace(corrected, t_out_c=observation.t_out_c - d.bias_t_out_c)
            else:
                self._pending -= 1
        change = corrected.t_out_c - self._t_out_prev
        jump = change - (self.generator.y_pred_c - self.generator.y_prev_c)
        out_of_trend = not math.isfinite(change) or abs(change - self._change_prev) > c.outlet_trend_c
        if (outlet_lost is None and "inlet step" not in d.events and abs(res["innovation"]) > c.outlet_jump_sigma
                and out_of_trend
                and abs(change) > c.outlet_jump_min_c and abs(jump) > c.outlet_jump_min_c and res["energy_balance_c"] * jump > 0
                and res["innovation"] * jump > 0):
            self._bias_before = d.bias_t_out_c
            self._pending = c.confirm_samples
            d.bias_t_out_c += jump
            d.events.append("outlet step")
            if abs(d.bias_t_out_c) < c.bias_clear_c:
                d.bias_t_out_c = 0.0
                d.events.append("outlet cleared")
            corrected = replace(corrected, t_out_c=observation.t_out_c - d.bias_t_out_c)
        # 4. a subtracted outlet bias must keep fitting the physics better than the raw reading
        if d.bias_t_out_c and self._pending == 0 and not d.events and outlet_lost is None:
            v = self._verify
            v[0] += res["energy_balance_raw_c"] ** 2
            v[1] += res["energy_balance_c"] ** 2
            v[2] += 1
            if v[2] >= c.verify_samples:
                if v[0] < c.verify_ratio * v[1]:
                    d.bias_t_out_c = 0.0
                    d.events.append("outlet bias withdrawn")
                    corrected = replace(corrected, t_out_c=observation.t_out_c)
                self._verify = [0.0, 0.0, 0]
        elif d.events or not d.bias_t_out_c:
            self._verify = [0.0, 0.0, 0]
        if math.isfinite(corrected.t_out_c):
            # the trend the next sample is judged against: the corrected reading's own change
            self._change_prev = corrected.t_out_c - self._t_out_prev if math.isfinite(self._t_out_prev) else 0.0
            self._t_out_prev = corrected.t_out_c
        # 5. slow faults (not fed with the samples of a sensor step, nor just after a cloud edge)
        irr = corrected.irradiance_w_m2
        if math.isfinite(irr) and math.isfinite(self._irr_prev) and abs(irr - self._irr_prev) > c.cloud_step_w_m2:
            self._cloud_hold = c.cloud_hold_samples
        if math.isfinite(irr):
            self._irr_prev = irr
            if irr < c.low_sun_w_m2:
                self._cloud_hold = max(self._cloud_hold, 1)
        if not d.events and math.isfinite(change) and abs(change) > c.transient_step_c:
            self._cloud_hold = c.cloud_hold_samples
        model_residuals_valid = not d.events and self._cloud_hold == 0
        self._cloud_hold = max(0, self._cloud_hold - 1)
        if model_residuals_valid:
            energy_alarm = self.cusum["energy"].step(res["energy_balance_c"])
            innovation_alarm = self.cusum["innovation"].step(res["innovation"])
        else:
            energy_alarm = self.cusum["energy"].statistic > c.energy.threshold
            innovation_alarm = self.cusum["innovation"].statistic > c.innovation.threshold
        flow_alarm = self.cusum["flow"].step(res["flow_l_s"]) if not d.events else \
            self.cusum["flow"].statistic > c.flow.threshold
        self._isolate_flow(flow_alarm, res)
        if outlet_lost is not None:
            d.fault_class = outlet_lost
        elif d.bias_t_out_c:
            d.fault_class = "sensor_offset:t_out_c"
        elif d.bias_t_in_c:
            d.fault_class = "sensor_offset:t_in_c"
        elif flow_alarm:
            d.fault_class = self._flow_class or "actuator"
        elif energy_alarm or innovation_alarm:
            d.fault_class = "parameter"
        else:
            d.fault_class = "none"
        d.alarm = d.fault_class != "none"
        # 6. no learning of faults
        self._freeze(d.alarm)
        if d.fault_class == "sensor:flow_l_s":
            corrected = replace(corrected, flow_l_s=self.generator.delivered_l_s)
        # the controller is told the full sun (see 7.)
        to_controller = replace(corrected, irradiance_w_m2=observation.irradiance_w_m2)
        own_estimate = outlet_lost is not None and getattr(self.controller, "predicts_without_outlet", False)
        if own_estimate:
            # a controller with its own model of the outlet (the neural MPC) runs on without the
            # lost reading: it controls on its own estimate rather than on the residual model's
            to_controller = replace(to_controller, t_out_c=float("nan"))
        action = self.controller.step(to_controller, reference_c)
        if d.fault_class == "actuator" and self._flow_class == "actuator" and not self._pump_stuck:
            # the pump delivers measured − modelled more than commanded: ask for that much less
            self.pump_error_l_s += c.actuator_gain * (res["flow_l_s"] - self.pump_error_l_s)
            if abs(self.pump_error_l_s) >= c.actuator_limit_l_s:
                self._pump_stuck = True
                self.pump_error_l_s = 0.0
                d.events.append("pump not responding")
            action.flow_per_loop_l_s -= self.pump_error_l_s / 10.0
        self._cmd_total_prev = 10.0 * action.flow_per_loop_l_s
        # 7. overheating: defocus above the limit, refocus below the lower one
        t_hot = corrected.t_out_c
        if math.isfinite(t_hot) and c.defocus_step > 0:
            if t_hot > c.defocus_above_c:
                self.focus = max(0.0, self.focus - c.defocus_step)
            elif t_hot < c.refocus_below_c:
                self.focus = min(1.0, self.focus + c.defocus_step)
        action.focus = min(action.focus, self.focus)
        action.info.update({
            "diag_alarm": float(d.alarm),
            "diag_class": float(CLASSES.index(d.fault_class)),
            "diag_bias_t_out_c": d.bias_t_out_c,
            "diag_bias_t_in_c": d.bias_t_in_c,
            "diag_t_out_used_c": action.info.get("y_filt_c", float("nan")) if own_estimate else corrected.t_out_c,
            "diag_t_in_used_c": corrected.t_in_c,
            "diag_pump_error_l_s": self.pump_error_l_s,
            "diag_focus": action.focus,
            **{f"res_{k}": res[k] for k in RESIDUALS},
            **{f"cusum_{k}": v.statistic for k, v in self.cusum.items()},
        })
        return action
