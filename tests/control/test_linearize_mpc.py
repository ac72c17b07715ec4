"""Linearisation (eq. 1), the constrained MPC (eqs. 2–5) and the offset compensator (eq. 6)."""

import math
from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest
import torch

from workbench.control.linearize import LinearModel, jacobians, linearize, linearize_many
from workbench.control.mpc import (DEFAULT_MPC_PRESET, MPC, MPCConfig, move_expansion, mpc_preset, prediction_matrices,
                                  prediction_matrices_many)
from workbench.control.offset import OffsetCompensator, OffsetConfig
from workbench.model.nssnn import NSSNN, NSSNNConfig, step_flat
from workbench.physics.field import N_LOOPS
from workbench.physics.pump import ACUREX_PUMP


def model(tanh_u: bool | str) -> NSSNN:
    """The test model; ``tanh_u="volume"``: a volume step on the flow (input 0, F_ref = 1 l/s)."""
    volume = tanh_u == "volume"
    m = NSSNN(NSSNNConfig(n_inputs=3, n_states=3, n_hidden=4, input_in_tanh=tanh_u is True,
                          volume_input=0 if volume else None, volume_scale=(0.6, 0.2)), seed=7)
    m.set_scaling(torch.tensor([0.6, 800.0, 170.0]), torch.tensor([0.2, 100.0, 15.0]), torch.tensor([250.0]), torch.tensor([20.0]))
    return m


@pytest.mark.parametrize("tanh_u", [False, True, "volume"])
def test_jacobians_match_finite_differences(tanh_u):
    m = model(tanh_u)
    x0 = torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64)
    u0 = torch.tensor([0.1, -0.4, 0.7], dtype=torch.float64)
    phi, gamma = jacobians(m, x0, u0)
    f = lambda x, u: step_flat(x, u, m.theta.detach(), m.config)  # noqa: E731
    h = 1e-6
    for j in range(3):
        dx = torch.zeros(3, dtype=torch.float64)
        dx[j] = h
        assert torch.allclose(phi[:, j], (f(x0 + dx, u0) - f(x0 - dx, u0)) / (2 * h), atol=1e-8)
        assert torch.allclose(gamma[:, j], (f(x0, u0 + dx) - f(x0, u0 - dx)) / (2 * h), atol=1e-8)


@pytest.mark.parametrize("tanh_u", [False, True, "volume"])
def test_affine_model_is_exact_at_the_point_and_in_physical_units(tanh_u):
    m = model(tanh_u)
    x0 = torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64)
    u0 = torch.tensor([0.7, 850.0, 175.0], dtype=torch.float64)
    lin = linearize(m, x0, u0, manipulated=0)
    with torch.no_grad():
        f0 = step_flat(x0, m.scale_u(u0), m.theta, m.config).numpy()
        y0 = m.unscale_y(m.output(x0)).item()
    assert np.allclose(lin.A @ x0.numpy() + lin.B * 0.7 + lin.c, f0, atol=1e-12)
    assert lin.C @ x0.numpy() + lin.e == pytest.approx(y0, abs=1e-10)
    # a small flow change: affine prediction ≈ the model, error second order
    du = 1e-3
    with torch.no_grad():
        f1 = step_flat(x0, m.scale_u(u0 + torch.tensor([du, 0.0, 0.0], dtype=torch.float64)), m.theta, m.config).numpy()
    assert np.allclose(lin.A @ x0.numpy() + lin.B * (0.7 + du) + lin.c, f1, atol=1e-6)


def random_linear(seed: int, n: int = 2) -> LinearModel:
    rng = np.random.default_rng(seed)
    A = np.diag(rng.uniform(0.7, 0.95, n)) + 0.05 * rng.normal(size=(n, n))
    return LinearModel(A=A, B=rng.normal(size=n), c=0.1 * rng.normal(size=n), C=rng.normal(size=n) * 10, e=250.0,
                       Phi=A, Gamma=np.zeros((n, 1)))


def test_prediction_matrices_match_simulation():
    lin = random_linear(0)
    x0 = np.array([0.2, -0.1])
    U = np.array([0.5, 0.7, 0.6])
    F, G = prediction_matrices(lin, x0, 10, 3)
    x, ys = x0.copy(), []
    for i in range(10):
        x = lin.A @ x + lin.B * U[min(i, 2)] + lin.c
        ys.append(lin.C @ x + lin.e)
    assert np.allclose(F + G @ U, ys, atol=1e-10)


@pytest.mark.parametrize("config", [NSSNNConfig(n_inputs=3), NSSNNConfig(n_inputs=3, input_in_tanh=True),
                                    NSSNNConfig(n_inputs=3, volume_input=0, volume_scale=(0.5, 0.4))],
                         ids=["eq7", "tanh-input", "volume-step"])
def test_batched_linearisation_and_predictions_equal_one_by_one(config):
    """linearize_many and prediction_matrices_many against linearize and prediction_matrices,
    case by case: models with their own weights, states and operating points, the volume
    step's fraction inside and outside its clamp."""
    rng = np.random.default_rng(3)
    models = [NSSNN(config, dtype=torch.float64, seed=s) for s in range(4)]
    for mdl in models:
        mdl.set_scaling(torch.tensor([0.6, 800.0, 170.0]), torch.tensor([0.2, 150.0, 20.0]),
                        torch.tensor([250.0]), torch.tensor([20.0]))
        with torch.no_grad():
            mdl.theta.add_(torch.as_tensor(rng.normal(0.0, 0.05, mdl.theta.numel())))
    # flows 0.3 and 2.5 put the volume fraction at its clamp, 0.6 and 0.7 inside it
    flow = np.array([0.3, 0.6, 0.7, 2.5])
    u0 = np.column_stack([flow, rng.uniform(600.0, 950.0, 4), rng.uniform(150.0, 200.0, 4)])
    grad = np.column_stack([np.ones(4), rng.normal(0.0, 50.0, 4), np.zeros(4)])
    x0 = torch.as_tensor(rng.normal(0.0, 1.0, (4, 2)))
    lins = linearize_many(models, x0, u0, grad, flow)
    F, G = prediction_matrices_many(lins, x0.numpy(), 12, 3)
    for i, mdl in enumerate(models):
        one = linearize(mdl, x0[i], torch.as_tensor(u0[i]), flow_gradient=grad[i], flow=float(flow[i]))
        for name in ("A", "B", "c", "C", "Phi", "Gamma"):
            np.testing.assert_allclose(getattr(lins[i], name), getattr(one, name), rtol=0, atol=1e-12, err_msg=name)
        assert lins[i].e == one.e
        F1, G1 = prediction_matrices(one, x0[i].numpy(), 12, 3)
        np.testing.assert_allclose(F[i], F1, rtol=0, atol=1e-10)
        np.testing.assert_allclose(G[i], G1, rtol=0, atol=1e-12)


@pytest.mark.parametrize("first", [True, False], ids=["closed-form", "clarabel"])
@pytest.mark.parametrize("m", [1, 3, 10])
def test_unconstrained_mpc_equals_least_squares(m, first):
    p = 10
    cfg = MPCConfig(horizon_p=p, control_m=m, q=1.0, r=0.5, s=20.0, u_min_l_s=-1e3, u_max_l_s=1e3, du_max_l_s=1e3,
                    y_min_c=-1e6, y_max_c=1e6, unconstrained_first=first)
    mpc = MPC(cfg)
    assert mpc.problem.is_dpp() and mpc.U.shape == (m,)
    lin = random_linear(1)
    x0 = np.array([0.3, 0.1])
    ref, u_prev = 262.0, 0.6
    res = mpc.solve(lin, x0, ref, u_prev)
    F, G = prediction_matrices(lin, x0, p, m)
    E = move_expansion(p, m)
    D = np.eye(m) - np.eye(m, k=-1)  # Δu = D U − u_prev e1
    d0 = np.zeros(m)
    d0[0] = u_prev
    H = cfg.q * G.T @ G + cfg.r * E.T @ E + cfg.s * D.T @ D
    g = cfg.q * G.T @ (ref - F) + cfg.s * D.T @ d0
    U = np.linalg.solve(H, g)
    assert res.ok and np.allclose(res.moves, U, atol=1e-5) and res.closed_form == first


@pytest.mark.parametrize("preset", ["tuned", "paper"])
@pytest.mark.parametrize("m", [1, 3])
def test_closed_form_is_the_solvers_optimum_and_taken_only_where_it_is_one(preset, m):
    """The closed form (one move: the minimiser clipped to the flow and move bounds; more:
    the free minimiser if it meets them), where the outputs then meet their bounds, is the
    QP's optimum (Clarabel's to its tolerance); elsewhere the solver runs, and its optimum
    lies on a bound (a convex problem whose free minimiser is infeasible is solved on its
    boundary) and, with one move, on an output bound or beyond it by its slack."""
    cfg = replace(mpc_preset(preset), control_m=m, r=0.1, y_max_c=252.0)
    first, solver = MPC(cfg), MPC(replace(cfg, unconstrained_first=False))
    rng = np.random.default_rng(7)
    p = cfg.horizon_p
    taken = 0
    for _ in range(200):
        G = -np.abs(rng.normal(20.0, 5.0, (p, m))) * np.linspace(0.1, 1.0, p)[:, None] / m
        F, ref = rng.normal(250.0, 2.0, p), np.full(p, 250.0 + rng.normal(0.0, 2.0))
        u_prev = rng.uniform(0.3, 1.1)
        a, b = first.solve_affine(F, G, ref, u_prev), solver.solve_affine(F, G, ref, u_prev)
        assert a.ok and b.ok and not b.closed_form
        du = np.diff(np.r_[u_prev, b.moves])
        margin = min(b.moves.min() - cfg.u_min_l_s, cfg.u_max_l_s - b.moves.max(), cfg.du_max_l_s - np.abs(du).max(),
                     cfg.y_max_c - b.y_pred.max(), b.y_pred.min() - cfg.y_min_c)
        if a.closed_form:
            taken += 1
            np.testing.assert_allclose(a.moves, b.moves, rtol=0, atol=1e-6)
            assert a.solver_time_s == 0.0 and margin > -1e-7
        else:
            assert np.array_equal(a.moves, b.moves) and margin < 1e-6
            if m == 1:
                assert b.y_pred.max() > cfg.y_max_c - 1e-6 or b.y_pred.min() < cfg.y_min_c + 1e-6
    assert 0 < taken < 200  # both branches were exercised


def test_solve_affine_many_decides_as_each_mpc_alone():
    """A batch of one-move MPCs of different weights, bounds and cooling settings decides
    exactly as each MPC's own solve_affine: in closed form where that is taken alone, by
    the solver where it is refused (an output bound binds) or the problem is not finite; a
    batch of three-move MPCs solves each alone."""
    rng = np.random.default_rng(11)
    base = replace(mpc_preset("tuned"), y_max_c=252.0)
    configs = [base, replace(base, q=3.0, s=5.0), replace(base, cooling_flow=False, du_max_l_s=0.05),
               replace(base, r=0.2, u_max_l_s=0.9)] * 6
    p = base.horizon_p
    F = rng.normal(250.0, 2.0, (len(configs), p))
    G = rng.normal(-15.0, 8.0, (len(configs), p, 1)) * np.linspace(0.1, 1.0, p)[None, :, None]
    F[5, 3] = np.nan
    refs = [250.0 + rng.normal(0.0, 2.0) if i % 2 else np.full(p, 249.0) for i in range(len(configs))]
    u_prev = rng.uniform(0.25, 1.15, len(configs))
    batch = MPC.solve_affine_many([MPC(c) for c in configs], F, G, refs, u_prev)
    alone = [MPC(c).solve_affine(F[i], G[i], refs[i], u_prev[i]) for i, c in enumerate(configs)]
    for a, b in zip(batch, alone):
        assert (a.u, a.ok, a.closed_form, a.status) == (b.u, b.ok, b.closed_form, b.status)
        assert np.array_equal(a.moves, b.moves) and np.array_equal(a.y_pred, b.y_pred, equal_nan=True)
    assert {a.closed_form for a in batch} == {True, False} and not batch[5].ok  # every branch exercised
    three = [MPC(replace(c, control_m=3)) for c in configs[:2]]
    G3 = np.repeat(G[:2] / 3.0, 3, axis=2)
    for i, a in enumerate(MPC.solve_affine_many(three, F[:2], G3, refs[:2], u_prev[:2])):
        assert np.array_equal(a.moves, three[i].solve_affine(F[i], G3[i], refs[i], u_prev[i]).moves)


def test_cooling_flow_clip_equals_the_mpc_on_the_clipped_gains():
    """With ``cooling_flow`` the MPC decides as the plain MPC would on G clipped at zero around
    the current input: the least squares of ŷ = F + G·u(k−1) + min(G, 0)·(U − u(k−1)); a model
    whose flow heats then gets no reason to pump (a zero gain leaves only the move weight:
    hold u(k−1))."""
    p, m = 10, 3
    free = dict(horizon_p=p, control_m=m, q=1.0, r=0.0, s=20.0, u_min_l_s=-1e3, u_max_l_s=1e3, du_max_l_s=1e3,
                y_min_c=-1e6, y_max_c=1e6)
    lin = random_linear(49)
    x0, ref, u_prev = np.array([0.3, 0.1]), 262.0, 0.6
    F, G = prediction_matrices(lin, x0, p, m)
    assert (G > 1e-3).any() and (G < -1e-3).any()  # the clip matters for this model
    Gc = np.minimum(G, 0.0)
    Fc = F + G @ np.full(m, u_prev) - Gc @ np.full(m, u_prev)
    D = np.eye(m) - np.eye(m, k=-1)
    d0 = np.r_[u_prev, np.zeros(m - 1)]
    U = np.linalg.solve(Gc.T @ Gc + 20.0 * D.T @ D, Gc.T @ (ref - Fc) + 20.0 * D.T @ d0)
    res = MPC(MPCConfig(**free, cooling_flow=True)).solve(lin, x0, ref, u_prev)
    assert res.ok and np.allclose(res.moves, U, atol=1e-5)
    np.testing.assert_allclose(res.y_pred, Fc + Gc @ res.moves, atol=1e-9)
    heating = LinearModel(A=0.9 * np.eye(1), B=np.array([1.0]), c=np.zeros(1), C=np.array([5.0]), e=250.0,
                          Phi=0.9 * np.eye(1), Gamma=np.zeros((1, 1)))
    res = MPC(MPCConfig(cooling_flow=True)).solve(heating, np.zeros(1), 200.0, 0.6)
    assert res.ok and res.u == pytest.approx(0.6, abs=1e-5)  # Clarabel's tolerance
    assert MPC(MPCConfig()).solve(heating, np.zeros(1), 200.0, 0.6).u < 0.5  # unclipped: it drives the wrong way


def test_mpc_presets():
    assert mpc_preset("paper") == MPCConfig()  # the paper's field tests are MPCConfig's defaults
    tuned = mpc_preset(DEFAULT_MPC_PRESET)
    assert tuned.horizon_p == 15 and tuned.control_m == 1 and tuned.reference_preview and tuned.cooling_flow
    # the largest move is the pump's slew over one 15-s sample, shared by the ten loops
    assert tuned.du_max_l_s == pytest.approx(ACUREX_PUMP.max_rate_l_s2 * 15.0 / N_LOOPS, rel=1e-12)
    with pytest.raises(ValueError, match="cooling_flow"):
        MPCConfig(cooling_flow=1)


def test_bounds_hold_and_output_bound_is_soft():
    lin = random_linear(2)
    x0 = np.array([0.0, 0.0])
    cfg = MPCConfig(du_max_l_s=0.05, y_max_c=255.0)
    mpc = MPC(cfg)
    for ref in (150.0, 260.0, 400.0):
        res = mpc.solve(lin, x0, ref, 0.6)
        assert res.ok
        assert cfg.u_min_l_s - 1e-7 <= res.u <= cfg.u_max_l_s + 1e-7
        assert abs(res.u - 0.6) <= cfg.du_max_l_s + 1e-7
    # an unreachable bound stays feasible through the slack, with the violation reported
    res = MPC(MPCConfig(y_max_c=1.0, y_min_c=0.0)).solve(lin, x0, 260.0, 0.6)
    assert res.ok and res.slack_max > 0


def test_solver_failure_holds_last_input():
    mpc = MPC()
    lin = random_linear(3)
    bad = LinearModel(A=lin.A * np.nan, B=lin.B, c=lin.c, C=lin.C, e=lin.e, Phi=lin.A, Gamma=lin.Gamma)
    res = mpc.solve(bad, np.zeros(2), 260.0, 0.55)
    assert not res.ok and res.u == 0.55 and mpc.failures == 1


def test_offset_compensator_removes_constant_mismatch_on_a_linear_plant():
    # plant y(k+1) = a y(k) + (1 − a)(v(k) + d): unit gain, unknown constant offset d; the
    # "controller" believes the model v = r (perfect inverse without d)
    a, d = 0.8, -6.0
    oc = OffsetCompensator(OffsetConfig(gain=0.1))
    y, r = 250.0, 250.0
    for _ in range(400):
        v = oc.step(r, y)
        y = a * y + (1 - a) * (v + d)
    assert abs(y - r) < 1e-3 and oc.offset_c == pytest.approx(-d, abs=1e-2)


def test_offset_compensator_does_not_wind_up_far_from_set_point():
    oc = OffsetCompensator()
    for _ in range(1000):
        oc.step(280.0, 200.0)  # 80 °C away: α = exp(−0.005·6400) ≈ 1e-14
    assert abs(oc.offset_c) < 1e-9
    oc = OffsetCompensator(OffsetConfig(max_offset_c=5.0))
    for _ in range(1000):
        oc.step(260.0, 258.0)
    assert oc.offset_c == 5.0
    assert OffsetCompensator().alpha(10.0) == pytest.approx(math.exp(-0.5))


def test_bad_mpc_configs():
    with pytest.raises(ValueError, match="control_m"):
        MPCConfig(horizon_p=5, control_m=6)
    with pytest.raises(ValueError, match="u_min_l_s"):
        MPCConfig(u_min_l_s=1.0, u_max_l_s=0.5)
    assert cp.CLARABEL in cp.installed_solvers()


def test_offset_compensator_holds_through_an_inlet_transient_and_not_on_a_tank_drift():
    # conditional integration: the same 2 °C error integrates with a still inlet, not while
    # the inlet of the last window spans more than the hold range
    cfg = OffsetConfig()
    still, moving = OffsetCompensator(cfg), OffsetCompensator(cfg)
    for k in range(30):
        still.step(250.0, 248.0, 180.0 + 4.0 * k * 15.0 / 3600.0)  # a tank drifting 4 °C/h
        moving.step(250.0, 248.0, 180.0 - 2.0 * k)  # a tank switch: 2 °C per sample
    assert still.offset_c == pytest.approx(30 * cfg.gain * still.alpha(2.0) * 2.0, rel=1e-12)
    assert not still.inlet_transient and moving.inlet_transient
    # the first sample integrates (one reading spans nothing); then the range exceeds 3 °C
    assert moving.offset_c == pytest.approx(2 * cfg.gain * moving.alpha(2.0) * 2.0, rel=1e-12)
    # the inlet settles at 122 °C with no error to integrate; the window holds the last
    # 20 readings: transient while it still holds a reading of the ramp over 125 °C
    for n in range(1, cfg.inlet_window_samples):
        moving.step(250.0, 250.0, 122.0)
        window = [180.0 - 2.0 * k for k in range(30)][-(cfg.inlet_window_samples - n):] + [122.0] * n
        assert moving.inlet_transient == (max(window) - min(window) > cfg.inlet_hold_range_c)
    held = moving.offset_c
    moving.step(250.0, 248.0, 122.0)
    assert not moving.inlet_transient
    assert moving.offset_c == pytest.approx(held + cfg.gain * moving.alpha(2.0) * 2.0, rel=1e-12)


def test_offset_config_rejects_a_bad_hold_window():
    with pytest.raises(ValueError, match="inlet_window_samples"):
        OffsetConfig(inlet_window_samples=0)
    with pytest.raises(ValueError, match="inlet_hold_range_c"):
        OffsetConfig(inlet_hold_range_c=-1.0)
