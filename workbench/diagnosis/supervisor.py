"""The supervisor: detect, isolate and accommodate faults around any controller.

Each sample, before the controller sees the readings (each rule is one method; the full
account is in docs/diagnosis.md):

1. **inlet sensor** (:class:`~workbench.diagnosis.inlet_check.InletCheck`) — a jump of the inlet
   reading beyond ``inlet_jump_c`` in one sample is corrected at once: its size goes into the
   inlet bias, and the controller and the residual models get reading − bias. It is withdrawn as
   a real change of the inlet (a tank switch) if the reading moves on in the same direction, or
   if, past the loops' transport delay, the outlet answers the raw reading better than the
   corrected one; otherwise it is confirmed, and only then alarmed;
2. **residuals** — :class:`~workbench.diagnosis.residuals.ResidualGenerator` on the corrected
   readings. An outlet reading that is missing, or unchanged to the bit for longer than a
   healthy one ever is (at least ``stuck_samples`` samples; the run is learnt from the plant's
   own readings, :class:`~workbench.diagnosis.self_calibration.RepeatRate`), is not used: the
   controller controls on the model's estimate (a controller with its own model,
   ``predicts_without_outlet``, gets no reading);
3. **outlet sensor** — a one-sample change beyond ``outlet_jump_min_c`` that exceeds the model's
   predicted change and the reading's own trend by as much, with an innovation that steps by
   more than ``outlet_jump_sigma`` and an energy-balance residual of the same sign, is a sensor
   step; its excess goes into the outlet bias. It stays tentative for ``confirm_samples``
   samples and is withdrawn if the corrected reading then departs from the model;
4. a bias back within ``bias_clear_c`` of zero clears its sensor; a subtracted outlet bias is
   withdrawn if, over ``verify_samples`` samples, the energy balance fed with the raw reading
   fits much better (below ``verify_ratio`` times) than the corrected one's, and the corrected
   one fits much worse (``misfit_factor`` times) than the balance fits this plant when it is
   healthy (its mean square, learnt on fault-free samples);
5. **actuator / parameter faults** — CUSUMs on the flow, energy-balance and innovation residuals
   alarm on slow faults. The flow residual is taken against the flow meter's calibration as
   learnt on fault-free samples
   (:class:`~workbench.diagnosis.self_calibration.FlowCalibration`); the innovation's CUSUM
   pauses while the readings are outside the neural model's range (flagged out of range, not a
   fault). A flow alarm is isolated over ``flow_isolation_samples`` by which of two energy
   balances fits, one on the measured flow and one on the flow the pump model says the command
   delivered: the pump (**actuator**) or the flow meter (**flow sensor**). A pump fault is
   accommodated by correcting the command by a running estimate of the pump's error (dropped
   when it runs to its limit: a stuck pump); a flow-meter fault by handing the controller the
   pump model's flow;
6. on any alarm the controller's adaptation is **frozen** (a fault must not be learned into the
   model) and resumes when every alarm has cleared;
7. **overheating** — above ``defocus_above_c`` a further ``defocus_step`` of the collectors is
   defocused each sample, refocused below ``refocus_below_c``. The residual models get the
   irradiance times the focused share; the controller is told the full sun, so that its flow
   stays where the focused field needs it;
8. **open loops** (:class:`~workbench.diagnosis.open_loops.OpenLoops`) — n of N open: n·u in
   total; a reconnection restarts the energy and innovation CUSUMs; while it flushes, nothing
   is learnt or alarmed and the controller gets the open loops' outlet solved from the mix
   (:mod:`~workbench.diagnosis.returning_loops`); around an announced one, a controller with its
   own outlet model gets a raised set point (:mod:`~workbench.diagnosis.reconnection_preheat`).

The isolated class, the alarm, the biases and the residuals go to the controller's info
(and so to the run's MCAP log under /control); what happened in a sample is a list of
:class:`Event`.

Examples
--------
>>> from workbench.control.baselines import PIFeedforward
>>> from workbench.loop import Observation
>>> from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
>>> sup = Supervisor.from_checkpoint(PIFeedforward(), shipped_checkpoint(DEFAULT_RESIDUAL_MODEL))
>>> obs = Observation(43200.0, t_out_c=250.0, t_in_c=180.0, irradiance_w_m2=900.0, t_amb_c=28.0, flow_l_s=6.6)
>>> _ = sup.step(obs, 250.0)
>>> from dataclasses import replace
>>> _ = sup.step(replace(obs, time_s=43215.0, t_in_c=190.0), 250.0)  # the inlet reading jumps 10 °C
>>> sup.diagnosis.bias_t_in_c, sup.diagnosis.events, sup.diagnosis.fault_class  # corrected, not yet alarmed
(10.0, [<Event.INLET_STEP: 'inlet step'>], 'none')
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple, Sequence

from workbench.diagnosis.detectors import Cusum
from workbench.diagnosis.events import CLASSES, Diagnosis, Event
from workbench.diagnosis.inlet_check import InletCheck
from workbench.diagnosis.interlock import OverheatInterlock
from workbench.diagnosis.open_loops import OpenLoops
from workbench.diagnosis.reconnection_preheat import ReconnectionPreheat
from workbench.diagnosis.returning_loops import ReturningLoops
from workbench.diagnosis.residuals import ResidualGenerator
from workbench.diagnosis.self_calibration import FlowCalibration, RepeatRate
from workbench.diagnosis.supervisor_config import SupervisorConfig
from workbench.diagnosis.supervisor_log import supervisor_columns
from workbench.loop import ControlAction, Controller, Observation, Reference, step_all
from workbench.physics.field import N_LOOPS, NOMINAL_FIELD, FieldParameters

__all__ = ["CLASSES", "Event", "Diagnosis", "SupervisorConfig", "Supervisor"]

_SlowAlarms = NamedTuple("_SlowAlarms", [("energy", bool), ("innovation", bool), ("flow", bool)])


class Supervisor:
    """``step(observation, reference_c) -> ControlAction``: a diagnosing wrapper of ``controller``.

    Parameters
    ----------
    controller : Controller
        The controller it protects (any loop component).
    generator : ResidualGenerator
        The residuals' models (nominal parameters).
    config : SupervisorConfig, optional
    field : FieldParameters
        The nominal field (its loops and pipes, for those of a reconnection).
    """

    def __init__(self, controller: Controller, generator: ResidualGenerator,
                 config: SupervisorConfig | None = None, field: FieldParameters = NOMINAL_FIELD) -> None:
        self.controller = controller
        self.name = f"{controller.name}+diag"
        self.config = c = config or SupervisorConfig()
        self.generator = generator
        self.cusum = {"energy": Cusum(c.energy), "innovation": Cusum(c.innovation), "flow": Cusum(c.flow)}
        self.diagnosis = Diagnosis()
        self.inlet = InletCheck(self.config)
        self.flow_calibration = FlowCalibration(self.config.flow.sigma, sample_time_s=generator.config.sample_time_s)
        self.repeats = RepeatRate(self.config.stuck_samples)
        self.out_of_range = False
        self._t_out_prev = self._irr_prev = self._cmd_total_prev = float("nan")
        self._innovation_prev = self._change_prev = self._bias_before = 0.0
        self._misfit_c2 = self.config.energy.sigma ** 2  # mean square of the healthy energy balance
        self._pending = self._cloud_hold = 0
        self._verify = [0.0, 0.0, 0]  # Σ e² of the raw-reading and corrected-reading balances, samples
        self._flow_fit = [0.0, 0.0, 0]  # Σ e² of the measured-flow and the commanded-flow balances, samples
        self._flow_class: str | None = None
        self._pump_stuck, self.pump_error_l_s = False, 0.0  # measured − modelled delivered flow (actuator faults)
        self.interlock = OverheatInterlock(self.config)
        self.loops = OpenLoops(N_LOOPS, c.flush_samples, c.outlet_jump_min_c)
        lead_s = c.preheat_lead_s if getattr(controller, "predicts_without_outlet", False) else 0.0  # see the config
        self.preheat = ReconnectionPreheat(N_LOOPS, generator.config.sample_time_s, c.preheat_dip_c, c.preheat_max_c,
                                           lead_s, c.preheat_hold_s, field, c.preheat_follow_delay_s)
        self.returning = ReturningLoops(field, generator.config.sample_time_s)

    @classmethod
    def from_checkpoint(cls, controller: Controller, path: str | Path,
                        config: SupervisorConfig | None = None) -> "Supervisor":
        """The supervisor with the residual generator of a checkpoint file (nominal models)."""
        return cls(controller, ResidualGenerator.from_checkpoint(path), config)

    @property
    def preview_samples(self) -> int:
        """The wrapped controller's reference preview (the reference is passed through)."""
        return int(getattr(self.controller, "preview_samples", 0) or 0)

    @property
    def focus(self) -> float:
        """Share of the collectors the overheating interlock keeps focused (7.) [-]."""
        return self.interlock.focus

    def _freeze(self, on: bool) -> None:
        getattr(self.controller, "freeze" if on else "unfreeze", lambda: None)()

    # 2. a lost outlet reading -----------------------------------------------------------------
    def _outlet_lost(self, raw_c: float) -> str | None:
        """``sensor_missing:t_out_c``, ``sensor_stuck:t_out_c`` (unchanged to the bit for
        longer than a healthy reading is) or None."""
        stuck = self.repeats.stuck(raw_c, learn=not self.diagnosis.alarm)
        if not math.isfinite(raw_c):
            return "sensor_missing:t_out_c"
        return "sensor_stuck:t_out_c" if stuck else None

    # 3. outlet sensor steps -------------------------------------------------------------------
    def _confirm_pending_step(self, observation: Observation, corrected: Observation,
                              res: dict[str, float]) -> Observation:
        """Withdraw a tentative outlet step if the corrected reading leaves the model."""
        d = self.diagnosis
        if self._pending > 0:
            if abs(res["innovation"]) > self.config.confirm_sigma:
                d.bias_t_out_c = self._bias_before
                self._pending = 0
                d.events.append(Event.OUTLET_STEP_WITHDRAWN)
                corrected = replace(corrected, t_out_c=observation.t_out_c - d.bias_t_out_c)
            else:
                self._pending -= 1
        return corrected

    def _outlet_step(self, observation: Observation, corrected: Observation, res: dict[str, float],
                     outlet_lost: str | None) -> tuple[Observation, float]:
        """Take a step of the outlet reading out of the trend, unexplained by the model and by
        the energy balance, as a sensor step; returns the corrected observation and the
        reading's change [°C]."""
        c, d, gen = self.config, self.diagnosis, self.generator
        change = corrected.t_out_c - self._t_out_prev
        jump = change - (gen.y_pred_c - gen.y_prev_c)
        out_of_trend = not math.isfinite(change) or abs(change - self._change_prev) > c.outlet_trend_c
        flush = self.loops.flushing or self.loops.just_ended
        outlet_lost = outlet_lost or ("flush" if flush else None)  # a flush, nor its end, is no sensor step
        # the innovation must step by outlet_jump_sigma: on a plant that differs from the model
        # it carries a standing bias of its own, which a step's evidence is not measured from
        innovation_step = res["innovation"] - self._innovation_prev
        if (outlet_lost is None and Event.INLET_STEP not in d.events and abs(innovation_step) > c.outlet_jump_sigma
                and out_of_trend and abs(change) > c.outlet_jump_min_c and abs(jump) > c.outlet_jump_min_c
                and res["energy_balance_c"] * jump > 0 and res["innovation"] * jump > 0):
            self._bias_before = d.bias_t_out_c
            self._pending = c.confirm_samples
            d.bias_t_out_c += jump
            d.events.append(Event.OUTLET_STEP)
            if abs(d.bias_t_out_c) < c.bias_clear_c:
                d.bias_t_out_c = 0.0
                d.events.append(Event.OUTLET_CLEARED)
            corrected = replace(corrected, t_out_c=observation.t_out_c - d.bias_t_out_c)
        return corrected, change

    # 4. a subtracted outlet bias must keep fitting the physics ----------------------------------
    def _verify_outlet_bias(self, observation: Observation, corrected: Observation, res: dict[str, float],
                            outlet_lost: str | None) -> Observation:
        """Withdraw the outlet bias if the raw reading fits the energy balance much better, and the
        corrected one fits it much worse than the balance fits this plant when it is healthy."""
        c, d = self.config, self.diagnosis
        if not d.alarm and not d.events and outlet_lost is None:  # the balance's healthy misfit, learnt
            self._misfit_c2 += (res["energy_balance_c"] ** 2 - self._misfit_c2) / c.misfit_memory_samples
        if d.bias_t_out_c and self._pending == 0 and not d.events and outlet_lost is None:
            v = self._verify
            v[0] += res["energy_balance_raw_c"] ** 2
            v[1] += res["energy_balance_c"] ** 2
            v[2] += 1
            if v[2] >= c.verify_samples:
                if v[0] < c.verify_ratio * v[1] and v[1] / v[2] > c.misfit_factor * self._misfit_c2:
                    d.bias_t_out_c = 0.0
                    d.events.append(Event.OUTLET_BIAS_WITHDRAWN)
                    corrected = replace(corrected, t_out_c=observation.t_out_c)
                self._verify = [0.0, 0.0, 0]
        elif d.events or not d.bias_t_out_c:
            self._verify = [0.0, 0.0, 0]
        return corrected

    def _track_outlet(self, corrected: Observation, res: dict[str, float], outlet_lost: str | None) -> None:
        """Remember the corrected reading, its change and the innovation: what the next sample is
        judged against. While the reading is lost, those of the last reading stay: its return is
        judged against that reading, not against the estimate that stood in for it."""
        if outlet_lost is not None:
            return
        self._innovation_prev = res["innovation"]
        if math.isfinite(corrected.t_out_c):
            self._change_prev = corrected.t_out_c - self._t_out_prev if math.isfinite(self._t_out_prev) else 0.0
            self._t_out_prev = corrected.t_out_c

    # 5. slow faults -------------------------------------------------------------------------
    def _slow_alarms(self, corrected: Observation, res: dict[str, float], change: float) -> _SlowAlarms:
        """The CUSUMs, not fed with the samples of a sensor step, nor just after a cloud edge,
        under low sun or in a fast outlet transient (there they hold their statistic)."""
        c, d = self.config, self.diagnosis
        irr = corrected.irradiance_w_m2
        if math.isfinite(irr) and math.isfinite(self._irr_prev) and abs(irr - self._irr_prev) > c.cloud_step_w_m2:
            self._cloud_hold = c.cloud_hold_samples
        if math.isfinite(irr):
            self._irr_prev = irr
            if irr < c.low_sun_w_m2:
                self._cloud_hold = max(self._cloud_hold, 1)
        if not d.events and math.isfinite(change) and abs(change) > c.transient_step_c:
            self._cloud_hold = c.cloud_hold_samples
        if self.inlet.moving:  # the lumped balance has no transport delay: wrong while the inlet moves
            self._cloud_hold = c.cloud_hold_samples
        model_residuals_valid = not d.events and self._cloud_hold == 0 and not self.inlet.pending
        self._cloud_hold = max(0, self._cloud_hold - 1)
        self.out_of_range = not self.generator.in_model_range(corrected)
        energy = (self.cusum["energy"].step(res["energy_balance_c"]) if model_residuals_valid
                  else self.cusum["energy"].statistic > c.energy.threshold)
        in_range = model_residuals_valid and not self.out_of_range
        innovation = (self.cusum["innovation"].step(res["innovation"]) if in_range
                      else self.cusum["innovation"].statistic > c.innovation.threshold)
        learn = not d.events and not d.alarm
        res["flow_calibrated_l_s"] = self.flow_calibration.step(corrected.flow_l_s, self.generator.delivered_l_s, learn)
        flow = (self.cusum["flow"].step(res["flow_calibrated_l_s"]) if not d.events
                else self.cusum["flow"].statistic > c.flow.threshold)
        return _SlowAlarms(energy, innovation, flow)

    def _isolate_flow(self, flow_alarm: bool, res: dict[str, float]) -> None:
        """Pump or flow meter: the energy balance that fits the outlet over the first samples
        of a flow alarm is driven by the true flow. Reset when the alarm clears."""
        if not flow_alarm:
            self._flow_fit, self._flow_class, self.pump_error_l_s, self._pump_stuck = [0.0, 0.0, 0], None, 0.0, False
            return
        if self._flow_class is None:
            fit = self._flow_fit
            fit[0] += res["energy_balance_c"] ** 2
            fit[1] += res["energy_balance_cmd_c"] ** 2
            fit[2] += 1
            if fit[2] >= self.config.flow_isolation_samples:
                self._flow_class = "actuator" if fit[0] <= fit[1] else "sensor:flow_l_s"

    def _classify(self, outlet_lost: str | None, alarms: _SlowAlarms) -> str:
        """The isolated class: sensors first (their evidence is direct), then the pump, then
        the plant's parameters."""
        d = self.diagnosis
        if outlet_lost is not None:
            return outlet_lost
        if d.bias_t_out_c:
            return "sensor_offset:t_out_c"
        if d.bias_t_in_c and not self.inlet.pending:  # confirmed by the outlet
            return "sensor_offset:t_in_c"
        if alarms.flow:
            return self._flow_class or "actuator"
        if alarms.energy or alarms.innovation:
            return "parameter"
        return "none"

    # accommodation ----------------------------------------------------------------------------
    def _accommodate_pump(self, action: ControlAction, res: dict[str, float]) -> None:
        """Ask an isolated faulty pump for less by its running error (measured − modelled
        flow); an error that runs to its limit means the pump is not responding."""
        c, d = self.config, self.diagnosis
        if d.fault_class == "actuator" and self._flow_class == "actuator" and not self._pump_stuck:
            self.pump_error_l_s += c.actuator_gain * (res["flow_l_s"] - self.pump_error_l_s)
            if abs(self.pump_error_l_s) >= c.actuator_limit_l_s:
                self._pump_stuck = True
                self.pump_error_l_s = 0.0
                d.events.append(Event.PUMP_NOT_RESPONDING)
            action.flow_per_loop_l_s -= self.pump_error_l_s / N_LOOPS

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """u(k) of the wrapped controller on the corrected readings, accommodated (a batch of one)."""
        return self.step_batch([self], [observation], [reference_c])[0]

    @classmethod
    def step_batch(cls, supervisors: Sequence["Supervisor"], observations: Sequence[Observation],
                   references: Sequence[Reference]) -> list[ControlAction]:
        """:meth:`step` of several supervisors (one per field of a batched plant): each diagnoses
        its own readings, their residual filters step together (:meth:`ResidualGenerator.step_batch`),
        and so do the controllers (:func:`workbench.loop.step_all`); each accommodates its own."""
        pre = [sup._before_residuals(obs) for sup, obs in zip(supervisors, observations)]
        residuals = ResidualGenerator.step_batch([sup.generator for sup in supervisors], [p[-1] for p in pre])
        before = [sup._after_residuals(o, r, *p[:-1]) for sup, o, r, p in zip(supervisors, observations, residuals, pre)]
        refs = [sup.preheat.reference(o, r, b[1][0].t_out_c, sup.returning)  # 8. a reconnection prepared
                for sup, o, r, b in zip(supervisors, observations, references, before)]
        actions = step_all([sup.controller for sup in supervisors], [b[0] for b in before], refs)
        return [sup._after_controller(action, *b[1]) for sup, action, b in zip(supervisors, actions, before)]

    def _before_residuals(self, observation: Observation) -> tuple:
        """Items 1, 7, 8 up to the residuals: corrected readings, context, the generator's arguments."""
        d = self.diagnosis
        d.events = []
        loops_event = self.loops.observe(observation.loops_open)
        d.events.extend([loops_event] if loops_event else [])
        if loops_event is Event.LOOPS_RECONNECTED:  # the loops back: the evidence of their absence restarts
            for name in ("energy", "innovation"):
                self.cusum[name].reset()
        open_share, flushing = self.loops.share, self.loops.flushing
        self._cloud_hold = max(self._cloud_hold, self.loops.flush_left)  # no slow alarm on a flush
        t_in = self.inlet.corrected_c(observation.t_in_c, d)
        # the collectors defocused by the interlock (7.) collect that much less of the sun
        corrected = replace(observation, t_in_c=t_in, t_out_c=observation.t_out_c - d.bias_t_out_c,
                            irradiance_w_m2=observation.irradiance_w_m2 * self.focus)
        self.returning.observe(corrected, flushing)
        raw = observation.t_out_c
        outlet_lost = self._outlet_lost(raw)
        cmd_prev = self._cmd_total_prev if math.isfinite(self._cmd_total_prev) else observation.flow_l_s
        call = dict(obs=corrected, flow_total_cmd_prev_l_s=cmd_prev, outlet_valid=outlet_lost is None and not flushing,
                    raw_t_out_c=raw, raw_t_in_c=observation.t_in_c)
        return corrected, raw, outlet_lost, open_share, flushing, call

    def _after_residuals(self, observation: Observation, res: dict[str, float], corrected: Observation, raw: float,
                         outlet_lost: str | None, open_share: float, flushing: bool) -> tuple[Observation, tuple]:
        """Items 1–8 from the residuals on: the controller's readings and the sample's context."""
        d = self.diagnosis
        d.residuals = res
        if self.inlet.verify(res, d):  # a real change of the inlet: the reading is right
            for name in ("energy", "innovation"):
                self.cusum[name].reset()
            corrected = replace(corrected, t_in_c=observation.t_in_c)
        estimate_outlet = outlet_lost is not None or flushing
        if estimate_outlet and math.isfinite(self.generator.y_pred_c):
            corrected = replace(corrected, t_out_c=self.generator.y_pred_c)  # the model's estimate
        corrected = self._confirm_pending_step(observation, corrected, res)
        corrected, change = self._outlet_step(observation, corrected, res, outlet_lost)
        corrected = self._verify_outlet_bias(observation, corrected, res, outlet_lost)
        self._track_outlet(corrected, res, outlet_lost)
        alarms = self._slow_alarms(corrected, res, change)
        self._isolate_flow(alarms.flow, res)
        d.fault_class = self._classify(outlet_lost, alarms)
        d.alarm = d.fault_class != "none"
        self._freeze(d.alarm or flushing)  # 6. no learning of faults (nor of a flush)
        if d.fault_class == "sensor:flow_l_s":
            corrected = replace(corrected, flow_l_s=self.generator.delivered_l_s)
        if from_mix := flushing and outlet_lost is None and self.returning.returning > 0:  # 8. open loops, from the mix
            corrected = replace(corrected, t_out_c=self.returning.open_loops_outlet_c(raw - d.bias_t_out_c))
        to_controller = replace(corrected, irradiance_w_m2=observation.irradiance_w_m2)  # the full sun (see 7.)
        if 0.0 < open_share < 1.0:  # 8. the flow per open loop, as if all loops were open
            to_controller = replace(to_controller, flow_l_s=to_controller.flow_l_s / open_share)
        own_estimate = estimate_outlet and not from_mix and getattr(self.controller, "predicts_without_outlet", False)
        if own_estimate:  # a controller with its own outlet model (the neural MPC) controls on its estimate
            to_controller = replace(to_controller, t_out_c=float("nan"))
        return to_controller, (corrected, res, raw, open_share, own_estimate)

    def _after_controller(self, action: ControlAction, corrected: Observation, res: dict[str, float], raw: float,
                          open_share: float, own_estimate: bool) -> ControlAction:
        """The controller's action per open loop (8), accommodated (5, 7) and logged."""
        action.flow_per_loop_l_s *= open_share  # n·u in total: u in each open loop
        self._accommodate_pump(action, res)
        self._cmd_total_prev = N_LOOPS * action.flow_per_loop_l_s
        action.focus = min(action.focus, self.interlock.update(corrected.t_out_c))  # 7. overheating
        action.info.update(supervisor_columns(
            self.diagnosis, action, corrected, res, own_estimate, pump_error_l_s=self.pump_error_l_s, loops=self.loops,
            out_of_range=self.out_of_range, flow_calibration=self.flow_calibration, cusum=self.cusum,
            preheat_c=self.preheat.raise_c))
        self.loops.end_flush(raw, self.generator.y_pred_c)
        return action
