import dataclasses

import numpy as np
import pytest
import torch

from workbench.loop import ControlAction
from workbench.sim.metrics import compute_metrics
from workbench.sim.runner import run_batch
from workbench.experiments.closed_loop import run_experiment
from workbench.sim.scenarios import SCENARIOS, Scenario, get_scenario
from workbench.sim.faults import SensorOffset
from workbench.signals import clock_s

METRIC_KEYS = {"iae_c_h", "rmse_c", "max_t_out_c", "time_above_305_s", "energy_mwh", "flow_total_variation_l_s", "settled_mae_c"}


def short(name: str = "paper-5.1", start: str = "12:00", end: str = "12:40", **kw) -> Scenario:
    return dataclasses.replace(SCENARIOS[name], start=start, end=end, **kw)


def test_paper_scenarios_exist_with_paper_dates_and_bands():
    dates = {n: SCENARIOS[n].date for n in ("paper-5.1", "paper-5.2", "paper-5.3")}
    assert dates == {"paper-5.1": "2002-07-17", "paper-5.2": "2002-07-23", "paper-5.3": "2002-07-31"}
    for s in SCENARIOS.values():
        assert all(200 <= v <= 300 for _, v in s.reference)
        assert Scenario.from_dict(s.to_dict()) == s
    assert len(SCENARIOS["paper-5.3"].faults) == 5


def test_run_is_reproducible_and_seed_dependent():
    a = run_experiment(short("cloudy-day"), "pi-ff", seed=1)
    b = run_experiment(short("cloudy-day"), "pi-ff", seed=1)
    c = run_experiment(short("cloudy-day"), "pi-ff", seed=2)
    timing = ["sample_wall_ms"]  # wall-clock timing is the one column that may differ
    assert a.signals.drop(columns=timing).equals(b.signals.drop(columns=timing))
    assert not np.allclose(a.signals["irradiance_true_w_m2"], c.signals["irradiance_true_w_m2"])
    assert METRIC_KEYS <= set(a.metrics)
    assert a.metrics["n_samples"] == 160


def test_outlet_sensor_offset_misleads_the_controller_by_about_the_offset():
    fault = SensorOffset(signal="t_out_c", offset=10.0, start_s=clock_s("12:10"), duration_s=1800.0)
    r = run_experiment(short(end="12:40", faults=(fault,)), "pi-ff", seed=0)
    late = r.signals[r.signals["time_s"] >= clock_s("12:30")]
    assert (late["t_out_c"] - late["t_out_true_c"]).mean() == pytest.approx(10.0, abs=0.1)
    assert (late["reference_c"] - late["t_out_true_c"]).mean() == pytest.approx(10.0, abs=1.5)
    assert set(r.signals["faults"][r.signals["time_s"] >= fault.start_s]) == {"sensor_offset:t_out_c"}


def test_metrics_closed_form():
    import pandas as pd

    t = np.arange(0, 3600.0, 15.0)
    sig = pd.DataFrame({"time_s": t, "reference_c": 250.0, "t_out_true_c": 248.0, "power_w": 1e6,
                        "flow_total_l_s": 5.0 + (t >= 1800)})
    m = compute_metrics(sig, 15.0, [1800.0])
    assert m["iae_c_h"] == pytest.approx(2.0) and m["rmse_c"] == pytest.approx(2.0)
    assert m["energy_mwh"] == pytest.approx(1.0) and m["flow_total_variation_l_s"] == pytest.approx(1.0)
    assert m["settled_samples"] == (1800 - 600) // 15 * 2 and m["settled_mae_c"] == pytest.approx(2.0)


def test_unknown_names_are_clear_errors():
    with pytest.raises(ValueError, match="unknown scenario"):
        get_scenario("paper-9")
    with pytest.raises(ValueError, match="unknown controller"):
        run_experiment(short(), "bang-bang")
    with pytest.raises(ValueError, match="scenario: unknown setting"):
        Scenario.from_dict({**SCENARIOS["paper-5.1"].to_dict(), "colour": "red"})


class _Fixed:
    """Constant flow and focus."""

    name = "fixed"

    def __init__(self, focus: float) -> None:
        self.focus = focus

    def step(self, observation, reference_c):
        from workbench.loop import ControlAction

        return ControlAction(0.6, {}, focus=self.focus)


def test_defocusing_half_the_field_equals_halving_its_optical_efficiency():
    from workbench.sim.faults import OpticalEfficiencyLoss

    loss = OpticalEfficiencyLoss(factor=0.5, start_s=clock_s("11:00"), duration_s=7200.0)
    a = run_experiment(short(), _Fixed(0.5), seed=0).signals
    b = run_experiment(short(faults=(loss,)), _Fixed(1.0), seed=0).signals
    np.testing.assert_array_equal(a["t_out_true_c"].to_numpy(), b["t_out_true_c"].to_numpy())
    full = run_experiment(short(), _Fixed(1.0), seed=0).signals
    assert full["power_w"].iloc[-1] > 1.5 * a["power_w"].iloc[-1] > 0


def test_focus_outside_zero_one_is_refused():
    from workbench.loop import ControlAction

    with pytest.raises(ValueError, match="ControlAction.focus"):
        ControlAction(0.6, {}, focus=1.2)


class _Recording:
    """Constant flow; records the references it is given."""

    name = "recording"

    def __init__(self, preview_samples: int) -> None:
        self.preview_samples = preview_samples
        self.seen: list = []

    def step(self, observation, reference_c):
        from workbench.loop import ControlAction

        self.seen.append((observation.time_s, reference_c))
        return ControlAction(0.6, {})


def test_the_runner_passes_the_schedule_ahead_to_a_controller_that_asks():
    scenario = short(start="12:30", end="12:50", reference=(("12:30", 250.0), ("12:40", 270.0), ("12:50", 240.0)))
    none, three = _Recording(0), _Recording(3)
    run_experiment(scenario, none, seed=0)
    run_experiment(scenario, three, seed=0)
    assert all(isinstance(r, float) for _, r in none.seen)
    ts = scenario.sample_time_s
    for (t, r), (_, r_now) in zip(three.seen, none.seen):
        expected = scenario.reference_c(t + ts * np.arange(4))  # r(k..k+3), past the run's end too
        np.testing.assert_array_equal(r, expected)
        assert r[0] == r_now
    # the last sample (12:49:45) sees the step to 240 °C scheduled for 12:50, after the run
    np.testing.assert_array_equal(three.seen[-1][1], [270.0, 240.0, 240.0, 240.0])
    # the diagnosing supervisor passes the preview through
    wrapped = _Recording(3)
    run_experiment(scenario, wrapped, seed=0, diagnosis=True)
    np.testing.assert_array_equal(np.array([r for _, r in wrapped.seen]), np.array([r for _, r in three.seen]))


class _Constant:
    """A constant flow command [l/s per loop]."""

    name = "constant"

    def __init__(self, flow_per_loop_l_s: float) -> None:
        self.flow_per_loop_l_s = flow_per_loop_l_s

    def step(self, observation, reference_c):
        from workbench.loop import ControlAction

        return ControlAction(self.flow_per_loop_l_s, {})


@pytest.mark.parametrize("command_l_s, fault_kw, delivered_l_s", [
    (0.2, {"gain": 0.6}, 1.2),          # at the 2 l/s minimum a worn pump still delivers less
    (0.2, {"offset_l_s": -1.5}, 0.5),
    (0.2, {"offset_l_s": -3.0}, 0.0),   # it cannot run backwards
    (1.2, {"offset_l_s": 1.0}, 12.0),   # nor beyond its 12 l/s capacity
    (0.6, {"gain": 0.5}, 3.0),
])
def test_actuator_faults_act_on_the_delivered_flow_after_the_pump_limits(command_l_s, fault_kw, delivered_l_s):
    from workbench.sim.faults import ActuatorBias, ActuatorGainLoss

    cls = ActuatorGainLoss if "gain" in fault_kw else ActuatorBias
    fault = cls(start_s=clock_s("12:20"), duration_s=600.0, **fault_kw)
    s = run_experiment(short(faults=(fault,)), _Constant(command_l_s), seed=0).signals
    before = s[(s["time_s"] >= clock_s("12:15")) & (s["time_s"] < fault.start_s)]
    during = s[(s["time_s"] >= fault.start_s) & (s["time_s"] < fault.end_s)]
    after = s[s["time_s"] >= fault.end_s]
    np.testing.assert_allclose(before["flow_total_l_s"], 10 * command_l_s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(during["flow_total_l_s"], delivered_l_s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(after["flow_total_l_s"], 10 * command_l_s, rtol=0, atol=1e-12)
    # the pump reports a limit when asked for exactly its 2 or 12 l/s, and not in between
    at_limit = 10 * command_l_s in (2.0, 12.0)
    assert (during["pump_saturated"] == at_limit).all()


def test_a_stuck_pump_holds_the_flow_it_delivered_at_onset():
    from workbench.sim.faults import ActuatorStuck

    class Step(_Constant):
        def step(self, observation, reference_c):
            from workbench.loop import ControlAction

            return ControlAction(0.4 if observation.time_s < clock_s("12:25") else 0.9, {})

    fault = ActuatorStuck(start_s=clock_s("12:20"), duration_s=600.0)
    s = run_experiment(short(faults=(fault,)), Step(0.0), seed=0).signals
    during = s[(s["time_s"] >= fault.start_s) & (s["time_s"] < fault.end_s)]
    np.testing.assert_allclose(during["flow_total_l_s"], 4.0, rtol=0, atol=1e-12)
    assert s["flow_total_l_s"].iloc[-1] == pytest.approx(9.0)


class _ThreadRecorder:
    """A constant flow per loop that records the torch threads it is stepped with."""

    name = "threads"

    def __init__(self) -> None:
        self.threads: list[int] = []

    def step(self, observation, reference_c):
        self.threads.append(torch.get_num_threads())
        return ControlAction(0.6)


def test_the_loop_runs_on_one_torch_thread_and_restores_the_caller_s():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        scenario = short(end="12:05")
        controllers = [_ThreadRecorder(), _ThreadRecorder()]
        run_batch([scenario, scenario], controllers, [0, 1])
        assert all(c.threads == [1] * len(scenario.times_s()) for c in controllers)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
