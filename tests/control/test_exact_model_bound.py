"""The exact-model bound (the oracle): its twin follows the true plant, its one-loop plans
agree with the ten-loop field, and it is a bound worth the name."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from workbench.control.exact_model_bound import ExactModelBound, ExactModelBoundConfig
from workbench.experiments.closed_loop import build_controller, run_experiment
from workbench.physics import ACUREX_PUMP, NOMINAL_FIELD
from workbench.sim.field import AcurexField
from workbench.sim.run_world import scenario_profile
from workbench.sim.scenarios import SCENARIOS

OracleConfig = ExactModelBoundConfig

SMALL = OracleConfig(horizon_samples=16, first_move_samples=4, grid=4, refine_rounds=2)
#: 12:00–12:16 of the paper-5.2 day, with a 250 → 262 °C step at 12:02 under scattered clouds
STEP = dataclasses.replace(SCENARIOS["paper-5.2"], start="12:00", end="12:16",
                           reference=(("12:00", 250.0), ("12:02", 262.0)))


def OracleController(scenario, seed, config=None):
    """The bound of a run of ``scenario`` with ``seed``, as the closed-loop experiments build it."""
    profile = scenario_profile(scenario, seed)
    return ExactModelBound(NOMINAL_FIELD, ACUREX_PUMP, profile, float(scenario.reference_c(profile.time_s[:1])[0]),
                           scenario.sample_time_s, config)


def test_the_registry_builds_the_same_bound():
    built = build_controller("oracle", STEP, 3, dataclasses.asdict(SMALL) | {"forecast": True})
    assert isinstance(built, ExactModelBound) and built.config == SMALL
    np.testing.assert_array_equal(built.profile.irradiance_w_m2, OracleController(STEP, 3, SMALL).profile.irradiance_w_m2)


@pytest.fixture(scope="module")
def oracle_run():
    return run_experiment(STEP, OracleController(STEP, seed=3, config=SMALL), seed=3)


def test_twin_follows_the_true_plant(oracle_run):
    s = oracle_run.signals
    np.testing.assert_allclose(s["ctrl_oracle_twin_t_out_c"], s["t_out_true_c"], atol=1e-9, rtol=0)


def test_profile_is_the_runs_own(oracle_run):
    p = scenario_profile(STEP, 3)
    np.testing.assert_array_equal(p.irradiance_w_m2, oracle_run.signals["irradiance_true_w_m2"])
    np.testing.assert_array_equal(p.t_in_c, oracle_run.signals["t_in_true_c"])


def test_one_loop_plans_equal_the_ten_loop_field():
    oracle = OracleController(STEP, seed=3, config=SMALL)
    first, second = np.array([3.0, 7.5, 12.0]), np.array([5.0, 2.0, 9.0])
    ahead = np.full(SMALL.horizon_samples, 256.0)
    costs = oracle._plan_costs(first, second, ahead)
    p = scenario_profile(STEP, 3)
    for a, b, cost in zip(first, second, costs):
        field = AcurexField(oracle.params, batch_size=1)
        field.t_fluid_c, field.t_metal_c = oracle.twin.fluid_c.copy(), oracle.twin.metal_c.copy()
        delivered, expected = oracle.twin.flow_l_s, 0.0
        for j in range(SMALL.horizon_samples):
            target = a if j < SMALL.first_move_samples else b
            step = oracle.pump_config.max_rate_l_s2 * 15.0
            delivered += float(np.clip(target - delivered, -step, step))
            out = field.step(delivered, p.irradiance_w_m2[j], p.t_in_c[j], p.t_amb_c[j], dt_s=15.0)
            expected += abs(256.0 - float(out.t_out_c[0]))
        assert cost == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_oracle_bounds_the_baseline(oracle_run):
    """With the plant known, the step and the cloud after it are tracked with less than half
    pi-ff's IAE and settled error (measured: 0.36 against 1.40 °C·h, 0.83 against 3.57 °C)."""
    pi = run_experiment(STEP, "pi-ff", seed=3)
    assert oracle_run.metrics["iae_c_h"] < 0.5 * pi.metrics["iae_c_h"]
    assert oracle_run.metrics["settled_mae_c"] < 0.5 * pi.metrics["settled_mae_c"]


def test_forecast_off_holds_the_present_disturbances():
    oracle = OracleController(STEP, seed=3, config=dataclasses.replace(SMALL, forecast=False))
    oracle.twin.k = 5
    irr, t_in, _ = oracle.twin.disturbances(SMALL.horizon_samples)
    assert np.all(irr == oracle.profile.irradiance_w_m2[5]) and np.all(t_in == oracle.profile.t_in_c[5])
    forecast = OracleController(STEP, seed=3, config=SMALL)
    k = len(STEP.times_s()) - 8
    forecast.twin.k = k
    irr, _, _ = forecast.twin.disturbances(SMALL.horizon_samples)  # past the end: the last sample held
    np.testing.assert_array_equal(irr[:8], forecast.profile.irradiance_w_m2[k:])
    assert np.all(irr[8:] == forecast.profile.irradiance_w_m2[-1])


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("horizon_samples", 0, "horizon_samples"), ("grid", 1, "grid"), ("refine_rounds", -1, "refine_rounds"),
     ("first_move_samples", 40, "first_move_samples"), ("grid", 2.5, "grid")],
)
def test_bad_config_names_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(SMALL, **{field: value})


def test_faulted_scenario_and_skipped_samples_are_errors():
    with pytest.raises(ValueError, match="fault-free"):
        build_controller("oracle", SCENARIOS["paper-5.3"], 0)
    oracle = OracleController(STEP, seed=0, config=SMALL)
    from workbench.loop import Observation

    late = Observation(time_s=STEP.times_s()[3], t_out_c=250.0, t_in_c=170.0, irradiance_w_m2=800.0,
                       t_amb_c=25.0, flow_l_s=5.0)
    with pytest.raises(ValueError, match="in order"):
        oracle.step(late, 250.0)
