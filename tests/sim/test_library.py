"""Each fault changes exactly the signal it should, and nothing outside its window."""

import math

import numpy as np
import pytest

from workbench.sim.faults import (
    FAULT_TYPES,
    ActuatorBias,
    ActuatorGainLoss,
    ActuatorStuck,
    InletPerturbation,
    LoopDisconnection,
    OpticalEfficiencyLoss,
    ProcessInputs,
    SensorDrift,
    SensorDropout,
    SensorNoiseBurst,
    SensorOffset,
    SensorStuck,
    fault_from_dict,
)
from workbench.signals import clock_s
from workbench.sim.fault_schedule import FaultSchedule, paper_5_3_faults

READINGS = {"t_out_c": 250.0, "t_in_c": 180.0, "irradiance_w_m2": 900.0, "t_amb_c": 25.0, "flow_l_s": 6.0}
W = dict(start_s=100.0, duration_s=50.0)


def process() -> ProcessInputs:
    return ProcessInputs(t_in_c=180.0, loop_open=np.ones(10, dtype=bool), optical_factor=np.ones(10))


def changed(before: dict, after: dict) -> set:
    return {k for k in before if not (before[k] == after[k] or (math.isnan(before[k]) and math.isnan(after[k])))}


@pytest.mark.parametrize(
    "fault",
    [SensorOffset(signal="t_out_c", offset=10.0, **W), SensorDrift(signal="t_in_c", rate_per_h=36.0, **W),
     SensorNoiseBurst(signal="irradiance_w_m2", std=20.0, **W), SensorDropout(signal="flow_l_s", **W)],
)
def test_sensor_faults_touch_only_their_signal(fault):
    sched = FaultSchedule([fault])
    inside = sched.apply_measurement(120.0, dict(READINGS))
    assert changed(READINGS, inside) == {fault.signal}
    assert sched.apply_measurement(99.0, dict(READINGS)) == READINGS
    assert sched.apply_measurement(150.0, dict(READINGS)) == READINGS
    assert sched.active_labels(120.0) == [f"{fault.kind}:{fault.signal}"]


def test_sensor_offset_drift_and_stuck_values():
    s = FaultSchedule([SensorOffset(signal="t_out_c", offset=10.0, **W)])
    assert s.apply_measurement(100.0, dict(READINGS))["t_out_c"] == 260.0
    d = FaultSchedule([SensorDrift(signal="t_in_c", rate_per_h=36.0, **W)])
    assert d.apply_measurement(110.0, dict(READINGS))["t_in_c"] == pytest.approx(180.1)
    st = FaultSchedule([SensorStuck(signal="t_out_c", **W)])
    st.apply_measurement(100.0, dict(READINGS))
    assert st.apply_measurement(115.0, {**READINGS, "t_out_c": 270.0})["t_out_c"] == 250.0
    assert st.apply_measurement(160.0, {**READINGS, "t_out_c": 270.0})["t_out_c"] == 270.0


def test_actuator_faults_change_only_the_flow():
    assert FaultSchedule([ActuatorBias(offset_l_s=-1.5, **W)]).apply_flow(120.0, 6.0) == 4.5
    assert FaultSchedule([ActuatorGainLoss(gain=0.7, **W)]).apply_flow(120.0, 6.0) == pytest.approx(4.2)
    stuck = FaultSchedule([ActuatorStuck(**W)])
    assert stuck.apply_flow(100.0, 6.0) == 6.0 and stuck.apply_flow(130.0, 9.0) == 6.0
    assert stuck.apply_flow(200.0, 9.0) == 9.0
    sched = FaultSchedule([ActuatorBias(offset_l_s=1.0, **W)])
    assert sched.apply_measurement(120.0, dict(READINGS)) == READINGS


def test_parameter_and_process_faults():
    p = FaultSchedule([LoopDisconnection(loops=(4, 6), **W)]).apply_process(120.0, process())
    assert list(np.flatnonzero(~p.loop_open) + 1) == [4, 6] and p.t_in_c == 180.0
    p = FaultSchedule([OpticalEfficiencyLoss(factor=0.8, loops=(1,), **W)]).apply_process(120.0, process())
    assert p.optical_factor[0] == 0.8 and np.all(p.optical_factor[1:] == 1.0) and p.loop_open.all()
    p = FaultSchedule([InletPerturbation(magnitude_c=-50.0, **W)]).apply_process(125.0, process())
    assert p.t_in_c == pytest.approx(130.0)  # the half-sine peaks mid-window


def test_paper_schedule_times_and_round_trip():
    faults = paper_5_3_faults()
    assert [f.start_s for f in faults] == [clock_s(t) for t in ("13:03", "13:07", "14:36", "15:10", "15:37")]
    assert faults[0].end_s == faults[1].end_s == clock_s("13:53")
    assert faults[3].duration_s == 16 * 60 and faults[4].duration_s == 9 * 60
    for f in faults:
        assert fault_from_dict(f.to_dict()) == f
    assert set(FAULT_TYPES) >= {"loop_disconnection", "inlet_perturbation", "sensor_offset"}


def test_bad_faults_rejected():
    with pytest.raises(ValueError, match="signal"):
        SensorOffset(signal="t_outlet", offset=1.0, **W)
    with pytest.raises(ValueError, match="duration_s"):
        SensorOffset(signal="t_out_c", offset=1.0, start_s=0.0, duration_s=0.0)
    with pytest.raises(ValueError, match="unknown field"):
        fault_from_dict({"kind": "sensor_offset", "signal": "t_out_c", "offset": 1, "start_s": 0, "duration_s": 1, "x": 2})
    with pytest.raises(ValueError, match="kind"):
        fault_from_dict({"kind": "gremlin"})
    with pytest.raises(ValueError, match="clock time"):
        clock_s("25:00")
