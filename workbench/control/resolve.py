"""Fast re-solves of a DPP CVXPY problem by Clarabel, through CVXPY's own compiled data.

For a DPP problem CVXPY canonicalises once; every ``problem.solve()`` then maps the
parameter values to the solver's data (P, q, A, b) — an affine map — and unpacks the
solution. On small problems, like the MPC's (11 variables), that bookkeeping costs about
three times Clarabel's own solve (scipy.sparse objects built on every call).

:class:`CompiledClarabel` extracts the same affine map once, by evaluating CVXPY's
``get_problem_data`` at the zero parameter vector and at each unit vector (checked at a
random point), keeps the sparsity pattern fixed, and then, per solve, evaluates the map as
one dense matrix product and calls Clarabel with CVXPY's cones and default settings. The
solution is the one ``problem.solve(solver=cp.CLARABEL)`` returns (tested). Problems with
cones other than zero and non-negative ones, or with parameters in P, are refused (use
``problem.solve``).

Examples
--------
>>> import cvxpy as cp
>>> x, a = cp.Variable(name="x"), cp.Parameter(value=0.0)
>>> solver = CompiledClarabel(cp.Problem(cp.Minimize(cp.square(x - a)), [x >= 0]), [a], [x])
>>> round(float(solver.solve(2.0).values["x"]), 6), round(float(solver.solve(-1.0).values["x"]), 6)
(2.0, 0.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import clarabel
import numpy as np

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["CompiledSolution", "CompiledClarabel"]

#: Clarabel statuses with a usable solution, as CVXPY names them.
_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate"}


@dataclass
class CompiledSolution:
    """One re-solve: CVXPY-style status, each variable's value (None on failure), Clarabel's
    objective (without the cost's constant terms) and its own solve time [s]."""

    status: str
    values: dict[str, np.ndarray | None]
    objective: float
    solver_time_s: float


class CompiledClarabel:
    """Re-solve ``problem`` for new parameter values, bypassing CVXPY's per-call bookkeeping.

    Parameters
    ----------
    problem : cvxpy.Problem
        A DPP problem whose parameters all have values (any: they only fix the shapes).
    parameters : sequence of cvxpy.Parameter
        The parameters, in the order :meth:`solve` receives their values.
    variables : sequence of cvxpy.Variable
        The variables whose values :meth:`solve` returns (by name); they must reach the
        solver unchanged (a variable with an attribute such as ``nonneg`` is rewritten).
    """

    def __init__(self, problem: cp.Problem, parameters: list[cp.Parameter], variables: list[cp.Variable]) -> None:
        import scipy.sparse as sp  # imported with the first solver, as CVXPY (which needs it)

        if not problem.is_dpp():
            raise ValueError("CompiledClarabel needs a DPP problem (problem.is_dpp() is False)")
        self.parameters = list(parameters)
        self.variables = list(variables)
        unlisted = {q.name() for q in problem.parameters()} - {q.name() for q in self.parameters}
        if unlisted:
            raise ValueError(f"CompiledClarabel: parameter(s) {sorted(unlisted)} of the problem are not listed")
        self._sizes = [int(np.prod(p.shape)) if p.shape else 1 for p in self.parameters]
        n_theta = sum(self._sizes)
        saved = [p.value for p in self.parameters]
        try:
            base = self._data(problem, np.zeros(n_theta))
            probes = [self._data(problem, e) for e in np.eye(n_theta)]
            theta_check = np.random.default_rng(0).uniform(0.1, 1.0, n_theta)  # valid for nonneg ones too
            check = self._data(problem, theta_check)
        finally:
            for p, v in zip(self.parameters, saved):
                p.value = v
        dims = base["dims"]
        if dims.exp or dims.soc or dims.psd or getattr(dims, "p3d", None):
            raise ValueError("CompiledClarabel supports zero and non-negative cones only")
        self._cones = ([clarabel.ZeroConeT(dims.zero)] if dims.zero else []) + \
                      ([clarabel.NonnegativeConeT(dims.nonneg)] if dims.nonneg else [])
        if any(np.any(pr["P"] != base["P"]) for pr in probes):
            raise ValueError("CompiledClarabel: the quadratic cost P must not depend on the parameters")
        self._P = sp.csc_matrix(np.triu(base["P"]))
        # affine maps: value(θ) = value0 + θ·Δ, on the union sparsity pattern of A
        d_a = np.stack([pr["A"] - base["A"] for pr in probes])
        pattern = (base["A"] != 0) | np.any(d_a != 0, axis=0)
        cols, rows = np.nonzero(pattern.T)  # column-major order, as CSC stores it
        self._a_shape = base["A"].shape
        self._a_indices = rows.astype(np.int64)
        self._a_indptr = np.searchsorted(cols, np.arange(self._a_shape[1] + 1)).astype(np.int64)
        self._a0 = base["A"][rows, cols]
        self._da = d_a[:, rows, cols]
        self._q0, self._dq = base["q"], np.stack([pr["q"] - base["q"] for pr in probes])
        self._b0, self._db = base["b"], np.stack([pr["b"] - base["b"] for pr in probes])
        got = self._evaluate(theta_check)
        want = (check["A"][rows, cols], check["q"], check["b"])
        if not all(np.allclose(g, w, rtol=1e-12, atol=1e-12) for g, w in zip(got[:3], want)) or \
                np.count_nonzero(check["A"][~pattern]):
            raise ValueError("CompiledClarabel: the problem data are not affine in the parameters")
        missing = [v.name() for v in self.variables if v.id not in base["columns"]]
        if missing:
            raise ValueError(f"CompiledClarabel: variable(s) {missing} are rewritten by CVXPY's canonicalisation "
                             "(e.g. a nonneg attribute) and cannot be read back; recover them from the others")
        # one CSC matrix whose values are overwritten per solve (Clarabel copies its input)
        self._A = sp.csc_matrix((self._a0.copy(), self._a_indices, self._a_indptr), shape=self._a_shape)
        if not np.array_equal(self._A.indices, self._a_indices):  # pragma: no cover - scipy kept our order
            raise RuntimeError("CompiledClarabel: scipy reordered the CSC pattern")
        self._columns = {v.name(): (base["columns"][v.id], int(np.prod(v.shape)) if v.shape else 1, v.shape)
                         for v in self.variables}
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False

    def _data(self, problem: cp.Problem, theta: np.ndarray) -> dict:
        """CVXPY's own problem data at the parameter vector ``theta``, densified."""
        import cvxpy as cp  # loaded already: ``problem`` was built with it

        start = 0
        for p, n in zip(self.parameters, self._sizes):
            chunk = theta[start:start + n]
            p.value = chunk.reshape(p.shape, order="F") if p.shape else float(chunk[0])
            start += n
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        prog = data[cp.settings.PARAM_PROB]
        n = data["c"].size
        return {
            "A": np.asarray(data["A"].todense(), dtype=float),
            "b": np.asarray(data["b"], dtype=float).copy(),
            "q": np.asarray(data["c"], dtype=float).copy(),
            "P": np.asarray(data["P"].todense(), dtype=float) if "P" in data else np.zeros((n, n)),
            "dims": data["dims"],
            "columns": prog.var_id_to_col,
        }

    def _evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._a0 + theta @ self._da, self._q0 + theta @ self._dq, self._b0 + theta @ self._db

    def solve(self, *values: np.ndarray | float) -> CompiledSolution:
        """Solve for the parameter values (in the constructor's order, arrays as the parameters)."""
        theta = np.concatenate([np.asarray(v, dtype=float).reshape(-1, order="F") for v in values])
        a_vals, q, b = self._evaluate(theta)
        self._A.data[:] = a_vals
        solver = clarabel.DefaultSolver(self._P, q, self._A, b, self._cones, self.settings)
        sol = solver.solve()
        status = _STATUS.get(str(sol.status), str(sol.status))
        x = np.asarray(sol.x, dtype=float)
        ok = status in _STATUS.values()
        values_out = {name: (x[c:c + n].reshape(shape, order="F") if shape else float(x[c])) if ok else None
                      for name, (c, n, shape) in self._columns.items()}
        return CompiledSolution(status=status, values=values_out, objective=float(sol.obj_val),
                                solver_time_s=float(sol.solve_time))
