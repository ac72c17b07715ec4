"""Short closed-loop runs of every controller on the simulated field."""

import dataclasses

import numpy as np
import pytest
import torch

from workbench.control.nmpc import NeuralMPC
from workbench.control.registry import (CONTROLLER_NAMES, EXACT_MODEL_BOUNDS, NON_ADAPTIVE, OFFSET_COMPENSATED,
                                       make_controller)
from workbench.errors import ConfigError
from workbench.experiments.closed_loop import build_controller, run_experiment
from workbench.sim.plant_spec import load_plant
from workbench.sim.scenarios import SCENARIOS

SHORT = dataclasses.replace(SCENARIOS["paper-5.1"], start="12:30", end="12:50")


@pytest.mark.parametrize("name", [n for n in CONTROLLER_NAMES if n not in EXACT_MODEL_BOUNDS])
def test_each_controller_closes_the_loop(name):
    ctrl = build_controller(name, SHORT, 0)
    theta0 = ctrl.model.theta.detach().clone() if isinstance(ctrl, NeuralMPC) else None
    r = run_experiment(SHORT, ctrl, seed=0)
    s = r.signals
    assert len(s) == 80 and np.all(np.isfinite(s["t_out_true_c"]))
    assert s["flow_cmd_l_s"].between(0.2 - 1e-9, 1.2 + 1e-9).all()
    assert r.metrics["max_t_out_c"] < 305.0
    if isinstance(ctrl, NeuralMPC):
        assert (s["ctrl_mpc_ok"] == 1.0).all()
        assert np.abs(np.diff(s["flow_cmd_l_s"])).max() <= ctrl.config.mpc.du_max_l_s + 1e-7
        moved = not torch.equal(ctrl.model.theta.detach(), theta0)
        learnt = ctrl.filter.optics_factor != 1.0 if ctrl.filter.adapts_optics else moved
        assert learnt == (name not in NON_ADAPTIVE)
        assert not (moved and ctrl.filter.adapts_optics)  # the optical factor leaves the weights alone
        assert (s["ctrl_offset_c"] != 0).any() == (name in OFFSET_COMPENSATED)


def test_controller_rejects_a_checkpoint_it_cannot_serve(tmp_path):
    from workbench.model.checkpoint import Checkpoint, save_checkpoint
    from workbench.model.nssnn import NSSNN, NSSNNConfig

    path = save_checkpoint(Checkpoint(NSSNN(NSSNNConfig(n_inputs=2)), ["flow_cmd_l_s", "wind_m_s"], ["t_out_c"], 15.0),
                           tmp_path / "m.pt")
    with pytest.raises(ValueError, match="wind_m_s"):
        NeuralMPC.from_checkpoint(path)


def _flip_flow_gain_and_step(settings):
    """A controller whose adapted W_B has been negated (more flow, hotter outlet), stepped once:
    (controller, offline weights, the flipped weights, the action)."""
    from workbench.loop import Observation

    ctrl = make_controller("nmpc", settings)
    offline = ctrl.model.flat_weights()
    obs = Observation(time_s=45000.0, t_out_c=250.0, t_in_c=170.0, irradiance_w_m2=850.0, t_amb_c=25.0, flow_l_s=6.0)
    ctrl.step(obs, 255.0)
    assert ctrl.model_resets == 0
    bad = ctrl.model.weights()
    flipped = ctrl.model.flat_weights()
    n_a = bad["W_A"].numel()
    flipped[n_a:n_a + bad["W_B"].numel()] *= -1.0  # W_B follows W_A in the flat layout
    ctrl.filter.reset_weights(flipped)
    lin = ctrl._linearize(ctrl._signals(obs), ctrl.inputs.values(ctrl._signals(obs), ctrl._u_prev))
    assert not ctrl._physical(ctrl._predictions(lin)[1])
    return ctrl, offline, flipped, ctrl.step(obs, 255.0)


@pytest.mark.parametrize("keep", [0.0, 0.5, 0.8])
def test_a_non_physical_adapted_model_is_reset_part_of_the_way_to_the_offline_weights(keep):
    """If adaptation turns the flow gain the wrong way (more flow, hotter outlet), the MPC
    would drive the field the wrong way: the weights restart from
    θ_offline + reset_keep·(θ − θ_offline) (0: the offline weights themselves)."""
    ctrl, offline, flipped, action = _flip_flow_gain_and_step({"reset_keep": keep, "adapted": "all"})
    assert ctrl.model_resets == 1 and action.info["model_resets"] == 1.0
    # up to this sample's own adaptation step, taken before the reset
    assert torch.allclose(ctrl.model.flat_weights(), offline + keep * (flipped - offline), atol=1e-2)


def test_nmpc_finds_a_dirtier_field_in_its_optical_factor():
    """``nmpc`` estimates the optical efficiency factor η: on the ``drifted`` plant (optics
    0.87 and heat losses 1.35 times the model's field's) it falls well below its value on
    the nominal plant within 20 minutes; the weights stay the checkpoint's; the factor is
    logged."""
    etas = {}
    for plant in ("nominal", "drifted"):
        ctrl = make_controller("nmpc")
        theta0 = ctrl.model.theta.detach().clone()
        s = run_experiment(SHORT, ctrl, seed=0, plant=load_plant(plant)).signals
        assert torch.equal(ctrl.model.theta.detach(), theta0)
        assert s["ctrl_optics_factor"].iloc[-1] == ctrl.filter.optics_factor
        etas[plant] = ctrl.filter.optics_factor
    assert etas["drifted"] < etas["nominal"] - 0.05
    assert make_controller("nmpc", {"adapted": "all"}).filter.optics_factor == 1.0


def test_the_optical_factor_holds_while_the_inlet_is_in_transient():
    """A 10 °C inlet step holds η while the window of ``optics_hold_window_samples`` readings
    holds readings from both sides of the step (8 − 1 samples), and the weights' filter is
    never held (it adapts a hundred times slower)."""
    from workbench.loop import Observation

    ctrl = make_controller("nmpc", {"optics_hold_window_samples": 8})
    etas, held = [], []
    for k in range(40):
        t_in = 170.0 if k < 20 else 180.0
        obs = Observation(time_s=45000.0 + 15.0 * k, t_out_c=250.0 + 0.2 * np.sin(k), t_in_c=t_in,
                          irradiance_w_m2=850.0, t_amb_c=25.0, flow_l_s=6.0)
        ctrl.step(obs, 255.0)
        etas.append(ctrl.filter.optics_factor)
        held.append(ctrl.filter.held)
    assert held == [False] * 20 + [True] * 7 + [False] * 13
    assert len(set(etas[19:27])) == 1 and etas[27] != etas[26]  # η still while held, then moves again
    weights = make_controller("nmpc", {"adapted": "all"})
    assert weights._inlet is None and not weights.filter.held
    with pytest.raises(ConfigError, match="optics_hold_window_samples must be an integer >= 1"):
        make_controller("nmpc", {"optics_hold_window_samples": 0})


def test_reset_keep_is_checked():
    with pytest.raises(ConfigError, match=r"reset_keep must be a number in \[0, 1\), got 1.0"):
        make_controller("nmpc", {"reset_keep": 1.0})
    assert make_controller("nmpc-oc").config.reset_keep == 0.5


def test_healthy_runs_need_no_model_reset():
    s = run_experiment(SHORT, make_controller("nmpc-oc"), seed=0).signals
    assert (s["ctrl_model_resets"] == 0).all()


def test_reference_helpers_read_a_scalar_and_a_preview():
    from workbench.loop import reference_ahead, reference_now

    assert reference_now(250.0) == 250.0
    assert reference_now(np.array([250.0, 270.0])) == 250.0
    np.testing.assert_array_equal(reference_ahead(250.0, 3), [250.0, 250.0, 250.0])
    # the preview as far as given, then its last value held
    np.testing.assert_array_equal(reference_ahead([250.0, 260.0, 270.0], 4), [260.0, 270.0, 270.0, 270.0])
    np.testing.assert_array_equal(reference_ahead([250.0, 260.0, 270.0, 280.0], 2), [260.0, 270.0])
    for bad in (float("nan"), [], [250.0, float("inf")]):
        with pytest.raises(ValueError, match="reference_c must be finite"):
            reference_now(bad)


def test_preview_of_a_coming_step_up_lowers_the_flow_before_the_step():
    """Told that the set point rises 20 °C within the horizon, the MPC cuts the flow now (less
    flow, hotter outlet); without the preview it holds r(k) and decides as before."""
    from workbench.loop import Observation
    from workbench.control.mpc import MPCConfig

    obs = Observation(time_s=45000.0, t_out_c=250.0, t_in_c=170.0, irradiance_w_m2=850.0, t_amb_c=25.0, flow_l_s=6.0)
    plain = make_controller("nmpc-fixed", {"mpc": "paper"})
    ahead = make_controller("nmpc-fixed", {"mpc": "paper", "mpc.reference_preview": True})
    assert plain.preview_samples == 0 and ahead.preview_samples == 10 and ahead.name == "nmpc-fixed+paper"
    assert make_controller("nmpc-fixed").preview_samples == 15  # the default preset previews
    step_up = np.r_[np.full(6, 250.0), np.full(5, 270.0)]  # r(k..k+10): the step at k+6
    flat = np.full(11, 250.0)
    u_plain = plain.step(obs, 250.0).flow_per_loop_l_s
    u_flat = make_controller("nmpc-fixed", {"mpc": "paper", "mpc.reference_preview": True}).step(obs, flat).flow_per_loop_l_s
    u_ahead = ahead.step(obs, step_up).flow_per_loop_l_s
    assert u_flat == pytest.approx(u_plain, abs=1e-9)
    assert u_ahead < u_plain - 1e-3
    with pytest.raises(ValueError, match="MPCConfig.reference_preview"):
        MPCConfig(reference_preview="yes")


def test_offset_settings_reach_the_compensator_of_nmpc_oc_and_nmpc_fixed_oc_only():
    for name in ("nmpc-oc", "nmpc-fixed-oc"):
        ctrl = make_controller(name, {"offset.inlet_hold_range_c": 5.0, "offset.gain": 0.1})
        assert ctrl.offset.config.inlet_hold_range_c == 5.0 and ctrl.offset.config.gain == 0.1
    with pytest.raises(ConfigError, match="offset.gain"):
        make_controller("nmpc", {"offset.gain": 0.1})  # nmpc has no compensator
    with pytest.raises(ConfigError, match="unknown setting 'window'"):
        make_controller("nmpc-oc", {"offset.window": 3})


def test_nmpc_fixed_oc_is_nmpc_oc_without_adaptation():
    adaptive, frozen = make_controller("nmpc-oc"), make_controller("nmpc-fixed-oc")
    assert adaptive.config.adapt and not frozen.config.adapt
    assert frozen.config == dataclasses.replace(adaptive.config, adapt=False)
