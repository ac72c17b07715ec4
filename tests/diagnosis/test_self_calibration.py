"""The supervisor on plants that are not its model: what it learns, and that it does not alarm on
healthy realistic plants and real days while it still finds the faults of the library."""

import dataclasses

import numpy as np
import pytest

from workbench.diagnosis.events import CLASSES, Diagnosis, Event
from workbench.diagnosis.inlet_check import InletCheck
from workbench.diagnosis.self_calibration import FlowCalibration, RepeatRate
from workbench.diagnosis.supervisor_config import SupervisorConfig
from workbench.experiments.closed_loop import run_experiment
from workbench.sim.faults import ActuatorBias, SensorOffset, SensorStuck
from workbench.sim.plant_spec import PLANT_PRESETS, PlantSpec
from workbench.sim.scenarios import SCENARIOS
from workbench.signals import clock_s


def test_flow_calibration_learns_the_meter_and_still_sees_a_fault():
    rng = np.random.default_rng(0)
    cal = FlowCalibration()
    flows = rng.uniform(3.0, 10.0, 400)
    for q in flows:
        cal.step(1.03 * q + 0.05 + 0.02 * rng.standard_normal(), q, learn=True)
    assert cal.gain == pytest.approx(1.03, abs=0.005) and cal.offset_l_s == pytest.approx(0.05, abs=0.03)
    healthy = [cal.step(1.03 * 6.0 + 0.05 + 0.02 * rng.standard_normal(), 6.0, learn=True) for _ in range(50)]
    assert np.abs(healthy).max() < 0.1
    faulty = cal.step(1.03 * 6.0 + 0.05 - 1.0, 6.0, learn=True)  # a pump delivering 1 l/s less
    assert faulty < -0.5
    assert cal.gain == pytest.approx(1.03, abs=0.005)  # beyond the gate: not learnt


def test_flow_calibration_discounts_a_standing_error_while_uncertain():
    cal = FlowCalibration()
    first = cal.step(6.0 * 1.04, 6.0, learn=True)
    assert abs(first) < 0.25 * 0.24  # a 4 % meter error, scaled down by the prior's spread


def test_repeat_rate_closed_form_equals_sample_by_sample():
    a, b = RepeatRate(3), RepeatRate(3)
    for run in (0, 3, 1, 7, 0, 2):
        a.observe_run(run)
        for _ in range(run):
            b.observe(True)
        b.observe(False)
    assert a.rate == pytest.approx(b.rate, rel=1e-12)
    # a quantised reading that repeats 60 % of the time needs a run of ln 1e-4 / ln 0.6 = 18.03
    rate = RepeatRate(3)
    rate.rate = 0.6
    assert rate.required_run() == 19


def test_a_reading_is_stuck_after_its_required_run_and_learnt_only_from_runs_that_ended():
    # a healthy reading quantised so that every value stands for 3 samples: runs of 2 repeats
    healthy = RepeatRate(3)
    readings = np.repeat(250.0 + 0.1 * np.arange(200), 3)
    assert not any(healthy.stuck(v) for v in readings)
    assert healthy.rate == pytest.approx(2 / 3, abs=0.05)  # two in three samples repeat
    required = healthy.required_run()
    assert [healthy.stuck(270.0) for _ in range(required + 1)][-2:] == [False, True]
    # the stuck run has not ended: nothing of it is learnt, and a missing reading ends none
    rate = healthy.rate
    assert healthy.stuck(float("nan")) is False and healthy.rate == rate and healthy.run == 0
    # while a fault is alarmed, an ended run is not learnt
    frozen = RepeatRate(3)
    for v in (1.0, 1.0, 1.0, 2.0):
        frozen.stuck(v, learn=False)
    assert frozen.rate == 0.5  # the prior


def test_a_tank_switch_is_withdrawn_and_a_sensor_step_is_kept():
    config = SupervisorConfig()
    tank, d = InletCheck(config), Diagnosis()
    for t_in in (172.0, 172.0, 165.0, 157.5, 150.0, 142.5):  # the inlet falls for minutes
        d.events = []
        tank.corrected_c(t_in, d)
    assert d.bias_t_in_c == 0.0 and tank.moving and not tank.pending
    sensor, d = InletCheck(config), Diagnosis()
    for t_in in (172.0, 172.0, 182.0, 182.1, 181.9, 182.0):  # a sensor steps once and stays
        d.events = []
        sensor.corrected_c(t_in, d)
    assert d.bias_t_in_c == pytest.approx(10.0) and sensor.pending and not sensor.moving
    assert Event.INLET_STEP_WITHDRAWN not in d.events


@pytest.fixture(scope="module")
def realistic_runs():
    plant = PLANT_PRESETS["realistic"]
    return [run_experiment(SCENARIOS[name], "pi-ff", seed=seed, diagnosis=True, plant=plant).signals
            for name, seed in (("paper-5.1", 1), ("cloudy-day", 2))]


def test_no_alarm_on_healthy_realistic_plants(realistic_runs):
    """Two draws with a flow meter 3.9 % and 1.5 % low, optics, losses, biases, a quantised
    coloured outlet reading and the real inlet: at most 0.5 % of the samples alarmed."""
    for s in realistic_runs:
        assert s["ctrl_diag_alarm"].mean() <= 0.005


def test_faults_are_still_found_on_a_realistic_plant():
    plant = PLANT_PRESETS["realistic"]
    base = dataclasses.replace(SCENARIOS["paper-5.1"], start="12:00", end="13:30")
    cases = [(ActuatorBias(offset_l_s=-1.5, start_s=clock_s("13:00"), duration_s=900.0), "actuator"),
             (SensorOffset(signal="t_out_c", offset=10.0, start_s=clock_s("13:00"), duration_s=900.0),
              "sensor_offset:t_out_c"),
             (SensorStuck(signal="t_out_c", start_s=clock_s("13:00"), duration_s=900.0), "sensor_stuck:t_out_c")]
    for fault, isolated in cases:
        s = run_experiment(dataclasses.replace(base, faults=(fault,)), "pi-ff", seed=1, diagnosis=True,
                           plant=plant).signals
        window = (s["time_s"] >= fault.start_s + 600) & (s["time_s"] < fault.end_s)
        classes = s["ctrl_diag_class"][window].map(lambda v: CLASSES[int(v)])
        assert (classes == isolated).mean() > 0.9, isolated
        assert s["ctrl_diag_alarm"][s["time_s"] < fault.start_s].mean() <= 0.005


@pytest.mark.parametrize("day, start, end", [("day1", "10:20", "15:50"), ("day3", "10:05", "14:25")])
def test_no_alarm_on_the_real_fault_free_days(shared_data, day, start, end):
    """Day 1 runs the inlet at 45–125 °C, outside the neural model's range; day 3 has a real
    80 °C tank-switch drop of the inlet. Neither is a fault."""
    base = SCENARIOS["paper-5.1"]
    scenario = dataclasses.replace(base, start=start, end=end, reference=((start, 240.0),) + base.reference[1:],
                                   weather=dataclasses.replace(base.weather, logged_profile=str(
                                       shared_data / "acurex_disturbances" / f"{day}.csv")))
    on = run_experiment(scenario, "pi-ff", seed=0, diagnosis=True)
    off = run_experiment(scenario, "pi-ff", seed=0, diagnosis=False)
    assert on.signals["ctrl_diag_alarm"].mean() <= 0.005
    assert on.metrics["iae_c_h"] <= 1.05 * off.metrics["iae_c_h"]
    if day == "day1":
        assert on.signals["ctrl_diag_out_of_range"].mean() > 0.9


def test_a_nominal_description_file_gives_the_nominal_supervisor_run():
    spec = PlantSpec.from_dict({"name": "n", "parameters": {"flow_meter_gain": 1.0}})
    short = dataclasses.replace(SCENARIOS["paper-5.3"], start="15:00", end="15:30")
    a = run_experiment(short, "pi-ff", seed=0, diagnosis=True, plant=spec).signals
    b = run_experiment(short, "pi-ff", seed=0, diagnosis=True).signals
    cols = [c for c in a.columns if not c.endswith("_ms")]
    assert a[cols].equals(b[cols])
