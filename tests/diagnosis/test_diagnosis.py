"""Detection, isolation and accommodation on simulated faults (paper experiment 5.3 and more)."""

import dataclasses

import numpy as np
import pytest
import torch

from workbench.control.registry import make_controller
from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
from workbench.diagnosis.detectors import Cusum, CusumConfig
from workbench.diagnosis.supervisor import CLASSES, Supervisor, SupervisorConfig
from workbench.experiments.closed_loop import run_experiment
from workbench.sim.scenarios import SCENARIOS
from workbench.sim.faults import ActuatorBias, SensorOffset
from workbench.signals import clock_s


def supervised(controller, config=None):
    """The supervisor around ``controller`` with the shipped residual model."""
    return Supervisor.from_checkpoint(controller, shipped_checkpoint(DEFAULT_RESIDUAL_MODEL), config)


def test_cusum_detection_delay_closed_form_and_quiet_on_noise():
    c = Cusum(CusumConfig(sigma=1.0, drift=1.0, threshold=8.0))
    alarms = [c.step(3.0) for _ in range(6)]  # g grows by z − ν = 2 per sample: 2, 4, 6, 8, 10
    assert alarms == [False, False, False, False, True, True]
    quiet = Cusum(CusumConfig(sigma=1.0, drift=1.5, threshold=30.0))
    rng = np.random.default_rng(0)
    assert not any(quiet.step(z) for z in rng.standard_normal(20000))
    with pytest.raises(ValueError, match="sigma"):
        CusumConfig(sigma=0.0)


@pytest.fixture(scope="module")
def paper_5_3_sensor_window():
    scenario = dataclasses.replace(SCENARIOS["paper-5.3"], start="15:00", end="15:55")
    on = run_experiment(scenario, "nmpc-oc", seed=0, diagnosis=True)
    off = run_experiment(scenario, "nmpc-oc", seed=0, diagnosis=False)
    return on, off


def test_paper_sensor_faults_detected_isolated_and_accommodated(paper_5_3_sensor_window):
    on, off = paper_5_3_sensor_window
    s = on.signals
    cls = s["ctrl_diag_class"].map(lambda v: CLASSES[int(v)])
    t = s["time_s"]
    outlet = (t >= clock_s("15:10")) & (t < clock_s("15:26"))
    inlet = (t >= clock_s("15:37")) & (t < clock_s("15:46"))
    # the outlet step: detected at onset (delay ≤ 1 sample), isolated for the whole window;
    # the inlet step: corrected at onset, alarmed once the outlet has confirmed it is the
    # sensor's (after the transport delay and the verification window), cleared after
    assert (cls[outlet].iloc[1:] == "sensor_offset:t_out_c").all()
    config = SupervisorConfig()
    step = int(np.argmax(s["ctrl_diag_bias_t_in_c"][inlet].to_numpy() != 0))
    assert step <= 1
    confirmed = step + config.inlet_delay_samples + config.inlet_verify_samples
    assert (cls[inlet].iloc[:confirmed] == "none").all()
    assert (cls[inlet].iloc[confirmed:] == "sensor_offset:t_in_c").all()
    assert s["ctrl_diag_bias_t_out_c"][outlet].iloc[1:].between(8.5, 11.5).all()  # the model's estimate of the +10 °C step
    assert s["ctrl_diag_bias_t_in_c"][inlet].iloc[1:].between(9.0, 11.0).all()
    after = t >= clock_s("15:48")
    assert (s["ctrl_diag_bias_t_out_c"][after] == 0).all() and (s["ctrl_diag_bias_t_in_c"][after] == 0).all()
    # accommodation keeps the true outlet on the reference; without it the controller follows the sensor
    assert on.metrics["sensor_fault_true_mae_c"] < 2.0 < off.metrics["sensor_fault_true_mae_c"]


def test_compensator_hold_through_the_inlet_perturbation_keeps_the_outlet_fault_accommodated():
    # paper-5.3's 50 °C inlet perturbation ends 7 min before the +10 °C outlet sensor fault:
    # an offset compensator that integrates the perturbation's transient enters the fault
    # wound up and drives the true outlet off the set point while the reading is corrected
    scenario = dataclasses.replace(SCENARIOS["paper-5.3"], start="14:30", end="15:30")
    held = run_experiment(scenario, "nmpc-oc", seed=0, diagnosis=True)
    wound = run_experiment(scenario, "nmpc-oc", seed=0, diagnosis=True, settings={"offset.inlet_hold_range_c": 1e9})
    assert held.metrics["sensor_fault_true_mae_c"] <= 0.5 < 1.0 < wound.metrics["sensor_fault_true_mae_c"]


def test_fault_free_day_raises_no_sensor_alarm_and_few_alarms():
    scenario = dataclasses.replace(SCENARIOS["paper-5.1"], start="12:00", end="13:30")
    s = run_experiment(scenario, "nmpc-fixed", seed=1, diagnosis=True).signals
    assert not s["ctrl_diag_class"].isin([1.0, 2.0]).any()
    assert s["ctrl_diag_alarm"].mean() < 0.05


def test_actuator_bias_shows_in_the_flow_residual_and_is_isolated():
    fault = ActuatorBias(offset_l_s=-1.5, start_s=clock_s("12:20"), duration_s=900.0)
    scenario = dataclasses.replace(SCENARIOS["paper-5.1"], start="12:00", end="12:40", faults=(fault,))
    s = run_experiment(scenario, "pi-ff", seed=0, diagnosis=True).signals
    window = (s["time_s"] >= fault.start_s + 60) & (s["time_s"] < fault.end_s)
    assert s["ctrl_res_flow_l_s"][window].mean() == pytest.approx(-1.5, abs=0.1)
    assert (s["ctrl_diag_class"][window].map(lambda v: CLASSES[int(v)]) == "actuator").mean() > 0.8
    before = s["time_s"] < fault.start_s
    assert s["ctrl_res_flow_l_s"][before].abs().max() < 0.2


@pytest.mark.parametrize("adapted", ["optics", "all"])
def test_adaptation_is_frozen_while_an_alarm_is_up(adapted):
    """Whatever the parameter filter estimates (nmpc's optical factor, or the weights), it
    holds still while an alarm is up and moves otherwise."""
    scenario = dataclasses.replace(SCENARIOS["paper-5.3"], start="15:05", end="15:30")
    ctrl = make_controller("nmpc", {"adapted": adapted})
    thetas = []
    original = ctrl.step

    def recording(obs, ref):
        action = original(obs, ref)
        thetas.append(ctrl.filter.wf.x.detach().clone())
        return action

    ctrl.step = recording
    s = run_experiment(scenario, supervised(ctrl), seed=0).signals
    alarm = s["ctrl_diag_alarm"].to_numpy() > 0.5
    assert alarm.sum() > 30
    for k in range(1, len(thetas)):
        if alarm[k]:
            assert torch.equal(thetas[k], thetas[k - 1])
    assert any(not torch.equal(thetas[k], thetas[k - 1]) for k in range(1, len(thetas)) if not alarm[k])


def test_every_paper_fault_raises_an_alarm_in_its_window():
    """The loops' disconnection and the two sensor offsets are alarmed; the inlet perturbation
    is a real change of the process that a healthy sensor measures (the controller's
    feedforward answers it), so no alarm starts in it and no inlet bias is subtracted."""
    scenario = SCENARIOS["paper-5.3"]
    s = run_experiment(scenario, "nmpc-oc", seed=0, diagnosis=True).signals
    for fault in scenario.faults:
        window = (s["time_s"] >= fault.start_s) & (s["time_s"] < fault.end_s)
        if fault.kind == "inlet_perturbation":  # no alarm starts in it
            assert not (s["ctrl_diag_alarm"][window].diff() > 0).any()
            assert (s["ctrl_diag_bias_t_in_c"][window] == 0).all()
        else:
            assert s["ctrl_diag_alarm"][window].any(), fault.label
    # and a quiet start: no alarm in the fault-free half hour before the first fault; nor
    # after the loops are back (the valve states report it, the CUSUMs restart), up to the
    # inlet perturbation: the disconnection's alarm does not outlast it
    quiet = s["time_s"] < scenario.faults[0].start_s
    assert not s["ctrl_diag_alarm"][quiet].any()
    back = (s["time_s"] >= scenario.faults[1].end_s) & (s["time_s"] < scenario.faults[2].start_s)
    assert back.sum() > 100 and not s["ctrl_diag_alarm"][back].any()
    # the valve states reach the supervisor: the open loops keep their flow over the
    # disconnection, and after the reconnection's flush the outlet overshoots by little
    # (without them: 246.7 °C at the disconnection, 272.3 °C after the reconnection; with
    # them 260.7 °C; the open loops, heated ahead of the reconnection, are at 279.6 °C as it opens)
    loops = scenario.faults[0]
    out = (s["time_s"] >= loops.start_s) & (s["time_s"] < loops.end_s)
    after = (s["time_s"] > loops.end_s) & (s["time_s"] < loops.end_s + 900.0)  # to the 14:10 set-point step
    assert s["t_out_true_c"][out].min() > 252.0 and s["t_out_true_c"][after].max() < 262.0


class _Hold:
    """A controller that holds the flow: the supervisor's decisions alone are under test."""

    name = "hold"

    def step(self, observation, reference_c):
        from workbench.loop import ControlAction

        return ControlAction(0.6, {})


def _feed(supervisor, outlet_c):
    """Outlet readings (with the 0.1 °C noise of a live sensor) at constant sun, inlet,
    ambient and flow; the isolated classes."""
    from workbench.loop import Observation

    noise = np.random.default_rng(0).normal(0.0, 0.1, len(outlet_c))
    out = []
    for k, t_out in enumerate(outlet_c):
        obs = Observation(time_s=43200.0 + 15.0 * k, t_out_c=float(t_out + noise[k]), t_in_c=170.0, irradiance_w_m2=850.0,
                          t_amb_c=25.0, flow_l_s=6.0)
        supervisor.step(obs, 250.0)
        out.append(supervisor.diagnosis.fault_class)
    return out


def test_the_interlock_defocuses_above_its_limit_and_refocuses_below_the_lower_one():
    """A slow rise (2 °C per sample, no sensor step) past 300 °C defocuses 10 % of the
    field per sample; inside the 290–300 °C band the focus is held; below, it returns."""
    from workbench.loop import Observation

    sup = supervised(_Hold())
    _feed(sup, np.arange(250.0, 299.0, 2.0))  # up to 298: below the limit
    assert sup.focus == 1.0
    _feed(sup, [302.0, 304.0, 306.0])
    assert sup.focus == pytest.approx(0.7)
    _feed(sup, [304.0, 302.0, 298.0, 296.0, 294.0, 292.0])
    assert sup.focus == pytest.approx(0.5)  # 304 and 302 still defocus; then held
    obs = Observation(time_s=0.0, t_out_c=288.0, t_in_c=170.0, irradiance_w_m2=850.0, t_amb_c=25.0, flow_l_s=6.0)
    action = sup.step(obs, 250.0)
    assert action.focus == pytest.approx(0.6) and action.info["diag_focus"] == pytest.approx(0.6)
    _feed(sup, np.arange(286.0, 270.0, -2.0))
    assert sup.focus == 1.0


@pytest.mark.parametrize("level_c", [235.0, 265.0])
def test_a_stuck_readings_return_to_the_live_value_is_no_sensor_step(level_c):
    """While the outlet reading is stuck, the model's estimate stands in for it and drifts
    to the model's own steady outlet (12–17 °C away here: the readings are not this model's
    plant). When the reading moves again, the step from that estimate back to it is the
    estimate leaving, not a sensor step: nothing but the stuck sensor is isolated."""
    from workbench.loop import Observation

    rng = np.random.default_rng(0)
    live = level_c + rng.normal(0.0, 0.1, 90)
    readings = np.concatenate([live[:40], np.full(20, live[39]), live[60:]])  # stuck for 5 min
    sup = supervised(_Hold())
    classes = []
    for k, t_out in enumerate(readings):
        sup.step(Observation(43200.0 + 15.0 * k, float(t_out), 170.0, 850.0, 25.0, 6.0), 250.0)
        classes.append(sup.diagnosis.fault_class)
        if k == 59:
            assert classes[-1] == "sensor_stuck:t_out_c" and abs(sup.generator.y_pred_c - level_c) > 10.0
    assert set(classes) == {"none", "sensor_stuck:t_out_c"} and classes[-1] == "none"


def test_a_sensor_fault_that_clears_as_a_stuck_reading_returns_is_seen_to_clear():
    """On a `realistic` plant (paper-5.3, seed 2, the compensator's inlet hold at 10 min and
    2 °C) the outlet reading, quantised to 0.1 °C and +10 °C off in the sensor fault, repeats
    long enough to pass for stuck in the sample before the fault clears at 15:26. The
    reading's return is judged against the last reading, not the estimate that stood in for
    it, so the −10 °C step is seen and the fault's bias is taken off."""
    from workbench.sim.plant_spec import PLANT_PRESETS

    settings = {"offset.inlet_window_samples": 40, "offset.inlet_hold_range_c": 2.0}
    s = run_experiment(SCENARIOS["paper-5.3"], "nmpc-oc", seed=2, diagnosis=True, settings=settings,
                       plant=PLANT_PRESETS["realistic"]).signals
    fault = SCENARIOS["paper-5.3"].faults[3]
    before = s[s["time_s"] == fault.end_s - 15.0]
    after = (s["time_s"] >= fault.end_s) & (s["time_s"] < fault.end_s + 600.0)
    assert CLASSES[int(before["ctrl_diag_class"].iloc[0])] == "sensor_stuck:t_out_c"
    assert (s["ctrl_diag_bias_t_out_c"][after] == 0.0).all()


@pytest.mark.parametrize("trend_c, isolated", [(5.0, False), (0.0, True)])
def test_a_fast_real_rise_is_not_taken_for_a_sensor_step(trend_c, isolated):
    """A rise that accelerates (1, 2, ... 7 °C per sample, as under an oscillating closed
    loop) is physics; without the trend test it passes for an outlet sensor step."""
    from workbench.diagnosis.supervisor_config import SupervisorConfig

    rise = 250.0 + np.concatenate([np.zeros(20), np.cumsum(np.arange(1.0, 8.0)), np.full(5, 28.0)])
    classes = _feed(supervised(_Hold(), config=SupervisorConfig(outlet_trend_c=trend_c)), rise)
    assert ("sensor_offset:t_out_c" in classes) is isolated


def test_a_sensor_step_out_of_a_steady_trend_is_isolated():
    step = 250.0 + np.concatenate([np.zeros(20), np.full(6, 10.0)])
    classes = _feed(supervised(_Hold()), step)
    assert classes[20] == "sensor_offset:t_out_c"
    assert set(classes[:20]) == {"none"}


@pytest.mark.parametrize("gate_c, grows", [(3.0, False), (float("inf"), True)])
def test_fast_outlet_transients_pause_the_energy_cusum(gate_c, grows):
    from workbench.diagnosis.supervisor_config import SupervisorConfig

    ramp = 250.0 + np.concatenate([np.zeros(20), 4.0 * np.arange(1, 11), np.full(3, 40.0)])
    sup = supervised(_Hold(), config=SupervisorConfig(transient_step_c=gate_c, outlet_trend_c=5.0))
    _feed(sup, ramp[:21])
    before = sup.cusum["energy"].statistic
    _feed(sup, ramp[21:30])
    assert (sup.cusum["energy"].statistic > before + 1.0) is grows


@pytest.mark.parametrize("fault, isolated", [
    (ActuatorBias(offset_l_s=1.5, start_s=clock_s("13:20"), duration_s=1800.0), "actuator"),
    (ActuatorBias(offset_l_s=-1.5, start_s=clock_s("13:20"), duration_s=1800.0), "actuator"),
    (SensorOffset(signal="flow_l_s", offset=1.0, start_s=clock_s("13:20"), duration_s=1800.0), "sensor:flow_l_s"),
])
def test_pump_and_flow_meter_faults_are_told_apart_and_a_pump_bias_is_accommodated(fault, isolated):
    """The flow residual alone cannot say whether the pump or the meter is wrong; the energy
    balance driven by the true flow fits the outlet. A pump bias is then estimated and
    taken off the command (the estimate converges to the injected bias)."""
    scenario = dataclasses.replace(SCENARIOS["paper-5.1"], start="13:00", end="14:00", reference=(("12:00", 255.0),),
                                   faults=(fault,))
    s = run_experiment(scenario, "pi-ff", seed=1, diagnosis=True).signals
    late = (s["time_s"] >= fault.start_s + 900) & (s["time_s"] < fault.end_s)
    classes = s["ctrl_diag_class"][late].map(lambda v: CLASSES[int(v)])
    assert (classes == isolated).all()
    if isolated == "actuator":
        # the command sent is the controller's minus this estimate, so the pump delivers what was asked
        assert s["ctrl_diag_pump_error_l_s"][late].mean() == pytest.approx(fault.offset_l_s, abs=0.15)
    else:
        assert (s["ctrl_diag_pump_error_l_s"] == 0.0).all()


@pytest.mark.parametrize("kind", ["sensor_stuck", "sensor_missing"])
def test_a_lost_outlet_reading_is_replaced_by_the_model_estimate(kind):
    """A stuck outlet reading misleads the controller; the supervisor isolates a stuck or a
    missing one and the neural MPC controls on its own model's estimate instead. (A missing
    reading the neural MPC already bridges by itself, so there diagnosis must do no worse.)
    With the paper's MPC settings, which a stuck reading misleads most: the default ``tuned``
    preset leans on its model's feedforward and is misled far less (docs/diagnosis.md)."""
    from workbench.sim.faults import SensorDropout, SensorStuck

    onset = clock_s("12:55")
    fault = (SensorStuck if kind == "sensor_stuck" else SensorDropout)(signal="t_out_c", start_s=onset, duration_s=1200.0)
    scenario = dataclasses.replace(SCENARIOS["paper-5.2"], start="12:30", end="13:30", faults=(fault,))
    window = None
    errors = {}
    for diag in (False, True):
        s = run_experiment(scenario, "nmpc-oc", seed=2, diagnosis=diag, settings={"mpc": "paper"}).signals
        window = (s["time_s"] >= onset + 60) & (s["time_s"] < fault.end_s)
        errors[diag] = float((s["reference_c"] - s["t_out_true_c"])[window].abs().mean())
        if diag:
            classes = s["ctrl_diag_class"][window].map(lambda v: CLASSES[int(v)])
            assert (classes == f"{kind}:t_out_c").all()
            used = s["ctrl_diag_t_out_used_c"][window]
            assert used.notna().all() and (used.diff().iloc[1:] != 0).all()  # a live estimate, not the stuck value
    if kind == "sensor_stuck":
        assert errors[True] < errors[False]
    else:
        assert errors[True] <= errors[False] + 1e-9


def test_a_controller_without_a_model_gets_the_residual_model_estimate():
    """pi-ff has no model of its own: for a lost outlet reading the supervisor hands it the
    residual model's estimate."""
    from workbench.sim.faults import SensorDropout

    onset = clock_s("12:55")
    fault = SensorDropout(signal="t_out_c", start_s=onset, duration_s=600.0)
    scenario = dataclasses.replace(SCENARIOS["paper-5.2"], start="12:30", end="13:15", faults=(fault,))
    s = run_experiment(scenario, "pi-ff", seed=2, diagnosis=True).signals
    window = (s["time_s"] >= onset + 60) & (s["time_s"] < fault.end_s)
    used = s["ctrl_diag_t_out_used_c"][window]
    assert used.notna().all() and (used.diff().iloc[1:] != 0).all()
    assert np.isfinite(s["flow_cmd_l_s"]).all()


class _ValvesUnreported:
    """The supervisor on a plant whose valve states do not reach it (``loops_open`` None)."""

    def __init__(self, supervisor):
        self.supervisor = supervisor
        self.name = supervisor.name

    def __getattr__(self, name):
        return getattr(self.supervisor, name)

    def step(self, observation, reference_c):
        return self.supervisor.step(dataclasses.replace(observation, loops_open=None), reference_c)


def _reconnection_day():
    """Random day 8 of the parameter-fault trial: loops 4 and 6 out for 50 min."""
    from workbench.sim.faults import LoopDisconnection

    base = SCENARIOS["paper-5.2"]
    return dataclasses.replace(
        base, name="reconnection", date="2002-07-09", start="12:40", end="14:40",
        reference=(("12:00", 254.5), ("12:50", 263.0), ("13:40", 250.0), ("14:30", 273.0)),
        weather=dataclasses.replace(base.weather, t_in_start_c=175.97),
        faults=(LoopDisconnection(loops=(4, 6), start_s=46800.0, duration_s=3000.0),))


@pytest.mark.parametrize("verify_samples, withdrawn", [(40, True), (10**6, False)])
def test_a_false_outlet_step_at_loop_reconnection_is_withdrawn(verify_samples, withdrawn):
    """Reconnecting loops 4 and 6 flushes stagnant oil: a sudden outlet rise the step test
    took for a sensor offset, when the valve states do not reach the supervisor. The
    observer fed with the raw reading fits the physics; the subtracted bias is withdrawn.
    The controller runs on the model and the MPC settings the case was found with
    (acurex-physics.pt, the paper's): the false step depends on how the controller moved
    the flow before it."""
    from workbench.diagnosis.supervisor_config import SupervisorConfig

    ctrl = supervised(make_controller("nmpc-oc", {"checkpoint": shipped_checkpoint(DEFAULT_RESIDUAL_MODEL), "mpc": "paper"}),
                      config=SupervisorConfig(verify_samples=verify_samples))
    s = run_experiment(_reconnection_day(), _ValvesUnreported(ctrl), seed=261037649).signals
    classes = s["ctrl_diag_class"].map(lambda v: CLASSES[int(v)])
    assert (classes == "sensor_offset:t_out_c").any()  # the false step happens
    late = s["time_s"] >= clock_s("14:20")
    assert bool((s["ctrl_diag_bias_t_out_c"][late] == 0.0).all()) == withdrawn


def test_reported_valve_states_flush_a_reconnection_instead_of_taking_it_for_a_sensor_step():
    """The same day with the valve states reported: the reconnection starts a flush, which
    ends within ``flush_samples``, and no outlet step is taken; over the disconnection the
    pump is asked for the open loops' share of the flow, so no false step happens."""
    ctrl = supervised(make_controller("nmpc-oc", {"checkpoint": shipped_checkpoint(DEFAULT_RESIDUAL_MODEL), "mpc": "paper"}))
    s = run_experiment(_reconnection_day(), ctrl, seed=261037649).signals
    classes = s["ctrl_diag_class"].map(lambda v: CLASSES[int(v)])
    assert not (classes == "sensor_offset:t_out_c").any()
    flushing = s["ctrl_diag_flushing"] > 0
    reconnected = int(np.flatnonzero(np.diff(s["loops_open"].to_numpy()) > 0)[0]) + 1
    assert flushing.iloc[reconnected] and 0 < flushing.sum() <= SupervisorConfig().flush_samples
    assert (s["ctrl_diag_loops_open"] == s["loops_open"]).all()


@pytest.mark.parametrize("announced", [True, False])
def test_an_announced_reconnection_is_prepared_and_halves_the_dip(announced):
    """The stagnant oil's dip is made as the valves open: 2 of 10 loops at about 80 °C in 255
    °C make 35 °C. paper-5.3's operators announce the 13:53 reconnection; the supervisor
    raises the set point ahead of it and the dip below 255 °C is at most 16 °C (half of the
    unprepared 32 °C). Without the announcement the same supervisor cannot prepare it."""
    scenario = SCENARIOS["paper-5.3"] if announced else dataclasses.replace(SCENARIOS["paper-5.3"], valve_plan=())
    r = run_experiment(scenario, "nmpc-oc", seed=0, diagnosis=True)
    m, raised = r.metrics, r.signals["ctrl_diag_preheat_c"] > 0
    if announced:
        assert m["reconnection_dip_c"] <= 16.0 and m["max_t_out_c"] < 290.0
        window = r.signals["time_s"][raised]
        assert clock_s("13:53") - 300 < window.min() and window.max() < clock_s("13:53") + 900  # only around it
    else:
        assert m["reconnection_dip_c"] > 30.0 and not raised.any()
    assert m["false_alarm_fraction"] == 0.0 and m["sensor_fault_true_mae_c"] < 0.5


def test_the_open_loops_get_the_flow_per_loop_the_controller_meant():
    """With 8 of 10 loops open, the controller sees the measured flow per open loop as if all
    were open (÷ 0.8) and the pump is asked for 8 · u."""
    from workbench.loop import Observation

    seen = []

    class _Record(_Hold):
        def step(self, observation, reference_c):
            seen.append(observation.flow_l_s)
            return super().step(observation, reference_c)

    sup = supervised(_Record())
    obs = Observation(43200.0, t_out_c=250.0, t_in_c=180.0, irradiance_w_m2=900.0, t_amb_c=28.0, flow_l_s=4.8,
                      loops_open=8)
    action = sup.step(obs, 250.0)
    assert seen[-1] == pytest.approx(6.0)
    assert action.flow_per_loop_l_s == pytest.approx(0.6 * 0.8)
    assert sup.diagnosis.events[0].name == "LOOPS_DISCONNECTED"
    action = sup.step(dataclasses.replace(obs, time_s=43215.0, loops_open=None), 250.0)  # not reported: all open
    assert action.flow_per_loop_l_s == pytest.approx(0.6)
    assert sup.diagnosis.events[0].name == "LOOPS_RECONNECTED"


@pytest.mark.parametrize("field, value", [("verify_samples", 0), ("low_sun_w_m2", -1.0), ("verify_ratio", float("nan")),
                                          ("stuck_samples", 2.5), ("refocus_below_c", 305.0)])
def test_bad_supervisor_settings_name_the_field(field, value):
    from workbench.diagnosis.supervisor_config import SupervisorConfig
    from workbench.validation import config_from_settings

    with pytest.raises(ValueError, match=f"SupervisorConfig.*{field}"):
        config_from_settings(SupervisorConfig, {field: value})
