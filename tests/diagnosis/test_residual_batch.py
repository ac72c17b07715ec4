"""The batched residual replay against the one-run generator, case by case."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.control.registry import ControllerContext, make_controller
from workbench.datasets.faultset import make_case
from workbench.diagnosis.residual_batch import replay_residuals_batch
from workbench.diagnosis.residuals import ResidualGenerator, replay_residuals
from workbench.errors import DataError
from workbench.loop import Observation
from workbench.model.checkpoint import load_checkpoint
from workbench.model.features import InputMap
from workbench.physics.lumped import LUMPED_ACUREX
from workbench.physics.pump import ACUREX_PUMP, delivered_flow_l_s, pump_response
from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
from workbench.signals import SIGNALS
from workbench.sim.plant_spec import PLANT_PRESETS
from workbench.sim.runner import run_batch
from workbench.sim.scenarios import Scenario


@pytest.fixture(scope="module")
def runs():
    """Six realistic 90-min cases (faults of several kinds among them), and the readings with
    a dropout of every reading in one case and a missing command in another."""
    rng = np.random.default_rng(11)
    cases = [make_case(i, rng, PLANT_PRESETS["realistic"]) for i in range(6)]
    scenarios = [Scenario.from_dict(c.scenario) for c in cases]
    results = run_batch(scenarios, [make_controller("pi-ff", context=ControllerContext(sample_time_s=15.0))
                                    for _ in cases], [c.seed for c in cases], plant=PLANT_PRESETS["realistic"])
    readings = {n: np.stack([r.signals[n].to_numpy() for r in results]) for n in SIGNALS}
    cmd = np.stack([r.signals["flow_total_cmd_l_s"].to_numpy() for r in results])
    for name in SIGNALS:
        readings[name][1, 40:46] = np.nan
    readings["t_out_c"][2, 100:103] = readings["t_out_c"][2, 100:103] + 60.0  # outliers: gated, then followed
    cmd[3, 50] = np.nan
    return readings, cmd


def test_each_case_equals_the_one_run_generator_on_its_readings(runs):
    readings, cmd = runs
    ckpt = shipped_checkpoint(DEFAULT_RESIDUAL_MODEL)
    batched = replay_residuals_batch(load_checkpoint(ckpt), readings, cmd)
    for i in range(cmd.shape[0]):
        alone = replay_residuals(ResidualGenerator.from_checkpoint(ckpt), np.arange(cmd.shape[1]) * 15.0,
                                 {n: readings[n][i] for n in SIGNALS}, cmd[i])
        for name, values in alone.items():
            np.testing.assert_allclose(batched[name][i], values, rtol=0, atol=1e-9, err_msg=name)
    assert np.abs(batched["innovation"][2, 100]) > 10  # the outlier shows


def test_generators_stepped_together_equal_their_own_steps(runs):
    """``ResidualGenerator.step_batch`` (the supervisors of a campaign batch) against each
    generator's own ``step`` on the same readings: dropouts, an outlier gated then followed
    (each filter's rejection flag switched on its own), a missing outlet for one generator
    (``outlet_valid=False``) and a raw reading beside the corrected one."""
    readings, cmd = runs
    ckpt = load_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL))
    n_cases, n_samples = cmd.shape
    together = [ResidualGenerator(ckpt, LUMPED_ACUREX, ACUREX_PUMP) for _ in range(n_cases)]
    alone = [ResidualGenerator(ckpt, LUMPED_ACUREX, ACUREX_PUMP) for _ in range(n_cases)]
    gated = 0
    for k in range(n_samples):
        calls = []
        for i in range(n_cases):
            obs = Observation(k * 15.0, **{n: float(readings[n][i, k]) for n in SIGNALS})
            prev = float(cmd[i, k - 1]) if k > 0 and np.isfinite(cmd[i, k - 1]) else 6.0
            calls.append(dict(obs=obs, flow_total_cmd_prev_l_s=prev,
                              outlet_valid=bool(np.isfinite(obs.t_out_c)) and not (i == 5 and 60 <= k < 70),
                              raw_t_out_c=obs.t_out_c + (0.5 if i == 0 else 0.0), raw_t_in_c=obs.t_in_c - 1.0))
        batched = ResidualGenerator.step_batch(together, calls)
        for i, (gen, call) in enumerate(zip(alone, calls)):
            want = gen.step(**call)
            assert batched[i].keys() == want.keys()
            for name, value in want.items():
                assert batched[i][name] == pytest.approx(value, rel=0, abs=1e-9), (k, i, name)
            assert together[i].y_pred_c == pytest.approx(gen.y_pred_c, rel=0, abs=1e-9)
            assert together[i].filter.xf.reject_gated == gen.filter.xf.reject_gated
        gated += sum(not g.filter.xf.reject_gated for g in together)
    assert gated > 0  # a filter followed a second outlier in a row


def test_a_case_does_not_depend_on_its_batch(runs):
    readings, cmd = runs
    model = load_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL))
    batched = replay_residuals_batch(model, readings, cmd)
    alone = replay_residuals_batch(model, {n: v[4:5] for n, v in readings.items()}, cmd[4:5])
    for name in alone:
        np.testing.assert_array_equal(batched[name][4], alone[name][0])


def test_a_missing_first_outlet_and_mismatched_shapes_are_refused(runs):
    readings, cmd = runs
    model = load_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL))
    bad = {n: v.copy() for n, v in readings.items()}
    bad["t_out_c"][0, 0] = np.nan
    with pytest.raises(DataError, match="first outlet reading"):
        replay_residuals_batch(model, bad, cmd)
    with pytest.raises(DataError, match="must be"):
        replay_residuals_batch(model, readings, cmd[:, :-1])


def test_the_array_helpers_equal_their_scalar_forms():
    rng = np.random.default_rng(3)
    prev, command = rng.uniform(2.0, 12.0, 50), rng.uniform(0.0, 15.0, 50)
    want = [pump_response(p, c, 15.0, ACUREX_PUMP).flow_total_l_s for p, c in zip(prev, command)]
    np.testing.assert_array_equal(delivered_flow_l_s(prev, command, 15.0, ACUREX_PUMP), want)
    t, q, irr, t_in = (rng.uniform(*r, 50) for r in ((150, 300), (2, 12), (-5, 1000), (140, 190)))
    want = [float(LUMPED_ACUREX.step_c(*v, 25.0, 15.0)) for v in zip(t, q, irr, t_in)]
    np.testing.assert_array_equal(LUMPED_ACUREX.step_c(t, q, irr, t_in, 25.0, 15.0), want)
    inputs = InputMap(load_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL)).inputs, "flow_cmd_l_s",
                      ("irradiance_w_m2", "t_in_c", "t_amb_c"))
    signals = {"irradiance_w_m2": irr, "t_in_c": t_in, "t_amb_c": np.full(50, 25.0)}
    want = [inputs.values({k: v[i] for k, v in signals.items()}, q[i] / 10) for i in range(50)]
    np.testing.assert_array_equal(inputs.values_array(signals, q / 10), np.array(want))
    with pytest.raises(DataError, match="command_total_l_s must be finite"):
        delivered_flow_l_s(prev, np.full(50, np.nan), 15.0, ACUREX_PUMP)
