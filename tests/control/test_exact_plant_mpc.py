"""The exact-plant MPC: its predictions are the twin's, exact at the plan it linearises along,
its twin follows the true plant, and the registry builds it only where the world is known."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from workbench.control.exact_plant_mpc import ExactPlantMPC
from workbench.control.mpc import mpc_preset
from workbench.errors import ConfigError
from workbench.experiments.closed_loop import build_controller, run_experiment
from workbench.physics import ACUREX_PUMP, NOMINAL_FIELD
from workbench.sim.run_world import scenario_profile
from workbench.sim.scenarios import SCENARIOS

#: 12:00–12:16 of the paper-5.2 day, with a 250 → 262 °C step at 12:02 under scattered clouds
STEP = dataclasses.replace(SCENARIOS["paper-5.2"], start="12:00", end="12:16",
                           reference=(("12:00", 250.0), ("12:02", 262.0)))
CONFIG = dataclasses.replace(mpc_preset("tuned"), horizon_p=12, control_m=3, cooling_flow=False)


def _controller(**kwargs) -> ExactPlantMPC:
    profile = scenario_profile(STEP, 3)
    return ExactPlantMPC(NOMINAL_FIELD, ACUREX_PUMP, profile, 250.0, STEP.sample_time_s, CONFIG, **kwargs)


def test_predictions_are_the_twins_at_the_plan_and_nearly_affine_around_it():
    ctrl = _controller()
    moves = np.array([0.45, 0.55, 0.5])
    F, G = ctrl.predictions(moves)
    E = np.zeros((12, 3))
    E[np.arange(12), np.minimum(np.arange(12), 2)] = 1.0
    exact = ctrl.twin.outlet_plans((E @ moves)[None, :] * NOMINAL_FIELD.n_loops)[0]
    np.testing.assert_allclose(F + G @ moves, exact, atol=1e-9)
    # a small move away from the plan: the affine prediction and the twin agree to second order
    step = moves + np.array([0.01, -0.01, 0.005])
    again = ctrl.twin.outlet_plans((E @ step)[None, :] * NOMINAL_FIELD.n_loops)[0]
    assert np.max(np.abs(F + G @ step - again)) < 0.05
    assert G[-1].sum() < 0  # at mid flow on a sunny day more flow cools the outlet


def test_twin_follows_the_true_plant_and_the_run_is_sound():
    run = run_experiment(STEP, _controller(passes=2), seed=3)
    s = run.signals
    np.testing.assert_allclose(s["ctrl_oracle_twin_t_out_c"], s["t_out_true_c"], atol=1e-9, rtol=0)
    assert (s["ctrl_mpc_ok"] == 1).all() and run.metrics["max_t_out_c"] < 290.0


def test_registry_and_bad_settings():
    built = build_controller("mpc-exact-plant", STEP, 3, {"mpc": "paper", "passes": 2})
    assert isinstance(built, ExactPlantMPC) and built.config == mpc_preset("paper") and built.passes == 2
    with pytest.raises(ConfigError, match="unknown setting"):
        build_controller("mpc-exact-plant", STEP, 3, {"gain": 1.0})
    with pytest.raises(ConfigError, match="passes"):
        build_controller("mpc-exact-plant", STEP, 3, {"passes": 0})
    with pytest.raises(ConfigError, match="fault-free"):
        build_controller("mpc-exact-plant", SCENARIOS["paper-5.3"], 0)
