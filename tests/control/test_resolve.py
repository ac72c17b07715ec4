"""The compiled re-solve agrees with CVXPY's problem.solve (two implementations)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from workbench.control.linearize import LinearModel
from workbench.control.mpc import MPC, MPCConfig
from workbench.control.resolve import CompiledClarabel


def _random_model(rng: np.random.Generator) -> LinearModel:
    a = np.diag(rng.uniform(0.6, 0.95, 2))
    b = rng.uniform(-3, -1, 2)
    return LinearModel(A=a, B=b, c=rng.uniform(-1, 1, 2), C=np.array([1.0, 0.5]), e=float(rng.uniform(200, 260)),
                       Phi=a, Gamma=b[:, None])


@pytest.mark.parametrize("m", [1, 3])
def test_mpc_compiled_equals_problem_solve(m):
    """Over random problems, many with active input, rate and (softened) output bounds."""
    rng = np.random.default_rng(4)
    compiled = MPC(MPCConfig(control_m=m, resolve="compiled"))
    reference = MPC(MPCConfig(control_m=m, resolve="cvxpy"))
    active = 0
    for _ in range(40):
        lin = _random_model(rng)
        x0 = rng.uniform(-20, 20, 2)
        r = float(rng.uniform(200, 320))
        u_prev = float(rng.uniform(0.2, 1.2))
        a = compiled.solve(lin, x0, r, u_prev)
        b = reference.solve(lin, x0, r, u_prev)
        assert a.ok and b.ok
        np.testing.assert_allclose(a.moves, b.moves, atol=1e-6)
        np.testing.assert_allclose(a.y_pred, b.y_pred, atol=1e-4)
        assert a.slack_max == pytest.approx(b.slack_max, abs=1e-4)
        active += bool(np.any(np.isclose(a.moves[:, None], [0.2, 1.2], atol=1e-6)) or a.slack_max > 1e-6
                       or np.isclose(abs(a.moves[0] - u_prev), 0.15, atol=1e-6))
    assert active >= 10  # the comparison covered constrained solutions


def test_compiled_general_problem_and_shapes():
    """A parametrised box-constrained least squares with a matrix parameter."""
    rng = np.random.default_rng(1)
    x = cp.Variable(3, name="x")
    a, b, lo = cp.Parameter((4, 3), name="a"), cp.Parameter(4, name="b"), cp.Parameter(name="lo")
    prob = cp.Problem(cp.Minimize(cp.sum_squares(a @ x - b) + 0.1 * cp.sum(x)), [x >= lo, x <= 2.0])
    a.value, b.value, lo.value = np.zeros((4, 3)), np.zeros(4), 0.0
    fast = CompiledClarabel(prob, [a, b, lo], [x])
    for _ in range(10):
        av, bv, lov = rng.normal(size=(4, 3)), rng.normal(size=4), float(rng.uniform(-1, 0))
        a.value, b.value, lo.value = av, bv, lov
        prob.solve(solver=cp.CLARABEL)
        sol = fast.solve(av, bv, lov)
        assert sol.status == cp.OPTIMAL
        np.testing.assert_allclose(sol.values["x"], x.value, atol=2e-6)  # both within Clarabel's tolerances


def test_compiled_refuses_what_it_cannot_do():
    x = cp.Variable(2, name="x")
    s = cp.Variable(2, nonneg=True, name="s")
    p = cp.Parameter(2, name="p")
    p.value = np.zeros(2)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(x - p) + cp.sum(s)), [x <= s])
    with pytest.raises(ValueError, match="rewritten"):
        CompiledClarabel(prob, [p], [s])
    soc = cp.Problem(cp.Minimize(cp.norm(x - p, 2)))
    with pytest.raises(ValueError, match="cones"):
        CompiledClarabel(soc, [p], [x])
    q = cp.Parameter(nonneg=True, name="q")
    q.value = 1.0
    nondpp = cp.Problem(cp.Minimize(q * q * cp.sum_squares(x)))
    with pytest.raises(ValueError, match="DPP"):
        CompiledClarabel(nondpp, [q], [x])


def test_bad_resolve_mode_is_named():
    with pytest.raises(ValueError, match="MPCConfig.resolve"):
        MPCConfig(resolve="osqp")


def test_ok_statuses_are_cvxpys_own():
    """The statuses the MPC accepts, spelled without importing CVXPY, are CVXPY's constants."""
    from workbench.control import resolve
    from workbench.control.mpc import OK_STATUSES

    assert OK_STATUSES == (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    assert set(resolve._STATUS.values()) == set(OK_STATUSES)
