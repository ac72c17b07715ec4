"""Constrained MPC of the paper (eqs. 2–5), posed once in CVXPY and solved by Clarabel
wherever a closed form does not give its optimum.

With the local affine model x⁺ = A x + B u + c, y = C x + e of the adapted NSSNN
(:mod:`workbench.control.linearize`), the predicted outputs over the horizon are affine in
the free moves U = (u_0, …, u_{M−1}) (u_i = u_{M−1} for i ≥ M, i.e. Δu = 0 beyond M):

    ŷ = F + G U,    F_i = C Aⁱ x0 + Σ_{j<i} C A^{i−1−j} c + e,    G_im = Σ_{j<i, min(j, M−1)=m} C A^{i−1−j} B

and the MPC solves, each sample,

    min  Σ_{i=1..P} Q (ŷ_i − r_i)² + Σ_{i=0..P−1} R u_i² + Σ_{i=0..M−1} S Δu_i² + ρ₁ Σ s_i + ρ₂ Σ s_i²
    s.t. u_min ≤ u_i ≤ u_max,  |Δu_i| ≤ Δu_max,  y_min − s_i ≤ ŷ_i ≤ y_max + s_i,  s ≥ 0

The output bounds are softened by the slack s with heavy penalties, so every problem is
feasible. F, G, r and u(k−1) are CVXPY Parameters: the problem is DPP (``is_dpp()``), so
CVXPY canonicalises it once and each re-solve only maps parameter values to Clarabel's data.
By default (``resolve="compiled"``) that map is CVXPY's own, extracted once
(:class:`~workbench.control.resolve.CompiledClarabel`), and Clarabel is called directly:
the same solution as ``problem.solve(solver=cp.CLARABEL)`` (``resolve="cvxpy"``) at a
fraction of its overhead. On a solver failure the previous input is held and the result
flagged.

Most samples need no solver (``unconstrained_first``, on by default): with the slack at
zero the cost is a convex quadratic in U; with one move its minimum over the flow and move
bounds is its minimiser clipped to them, with more the free minimiser if it meets them.
Where the predicted outputs then stay within their bounds, that is the problem's optimum,
and Clarabel is called only where an output bound binds, or, with more than one move, a
flow or move bound (:meth:`MPC._closed_form`).

Examples
--------
>>> import numpy as np
>>> move_expansion(4, 2).tolist()  # u_2 and u_3 repeat the last free move
[[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Sequence

import numpy as np

from workbench.control.linearize import LinearModel
from workbench.control.mpc_config import DEFAULT_MPC_PRESET, MPC_PRESETS, RESOLVE_MODES, MPCConfig, mpc_preset
from workbench.control.resolve import CompiledClarabel

__all__ = [
    "OK_STATUSES", "RESOLVE_MODES", "MPCConfig", "MPC_PRESETS", "DEFAULT_MPC_PRESET", "mpc_preset", "MPCResult",
    "move_expansion", "prediction_matrices", "prediction_matrices_many", "MPC"
]

#: CVXPY's statuses with a usable solution (``cp.OPTIMAL``, ``cp.OPTIMAL_INACCURATE``).
OK_STATUSES = ("optimal", "optimal_inaccurate")
@dataclass
class MPCResult:
    """One MPC decision.

    Attributes
    ----------
    u : float, the input to apply now [l/s].
    moves : (M,) the optimal free moves.
    y_pred : (P,) predicted outputs [°C].
    status : str, CVXPY status.
    ok : bool, the solver succeeded (else ``u`` is the held previous input).
    solve_time_s : float, wall time of the whole re-solve (parameter map + Clarabel + unpacking).
    solver_time_s : float, Clarabel's own solve time.
    slack_max : float, largest output-bound violation predicted [°C] (the optimal slack).
    closed_form : bool, solved in closed form, without the solver
        (:attr:`MPCConfig.unconstrained_first`).
    """

    u: float
    moves: np.ndarray
    y_pred: np.ndarray
    status: str
    ok: bool
    solve_time_s: float
    solver_time_s: float
    slack_max: float = 0.0
    info: dict = field(default_factory=dict)
    closed_form: bool = False


def move_expansion(p: int, m: int) -> np.ndarray:
    """E (P×M): u_i = U[min(i, M−1)] — the input sequence from the free moves."""
    e = np.zeros((p, m))
    e[np.arange(p), np.minimum(np.arange(p), m - 1)] = 1.0
    return e


def prediction_matrices(lin: LinearModel, x0: np.ndarray, p: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """F (P,) and G (P×M) of ŷ = F + G U (see the module docstring).

    The free response and the impulse response come from one pass over the powers of A:
    W_k = A^k [x0, c, B] (k = 0…P), projected by C, so that
    F_i = C A^i x0 + Σ_{l<i} C A^l c + e and G = T E, with T the lower-triangular Toeplitz
    matrix of the Markov parameters C A^k B and E the move expansion.
    """
    n = lin.A.shape[0]
    w = np.column_stack([np.asarray(x0, dtype=float).reshape(n), lin.c, np.asarray(lin.B).reshape(n)])
    y = np.empty((p + 1, 3))
    for k in range(p + 1):
        y[k] = lin.C @ w
        w = lin.A @ w
    F = y[1:, 0] + np.cumsum(y[:-1, 1]) + lin.e
    lag = np.arange(p)[:, None] - np.arange(p)[None, :]
    toeplitz = np.where(lag >= 0, y[np.maximum(lag, 0), 2], 0.0)
    return F, toeplitz @ move_expansion(p, m)


def prediction_matrices_many(lins: list[LinearModel], x0: np.ndarray, p: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`prediction_matrices` of B affine models at once: F (B, P) and G (B, P, M), from
    the states x0 (B, n); one pass over the powers of all the A's together.

    Examples
    --------
    >>> lin = LinearModel(A=np.array([[0.9]]), B=np.array([0.1]), c=np.array([0.0]), C=np.array([1.0]), e=0.0,
    ...                   Phi=np.array([[0.9]]), Gamma=np.array([[0.1]]))
    >>> F, G = prediction_matrices_many([lin, lin], np.array([[1.0], [2.0]]), 3, 1)
    >>> bool(np.allclose(F[1], prediction_matrices(lin, np.array([2.0]), 3, 1)[0]))
    True
    """
    A = np.stack([lin.A for lin in lins])
    C = np.stack([lin.C for lin in lins])
    w = np.stack([np.asarray(x0, dtype=float).reshape(len(lins), -1), np.stack([lin.c for lin in lins]),
                  np.stack([np.asarray(lin.B).reshape(-1) for lin in lins])], axis=-1)  # (B, n, 3)
    powers = np.empty((len(lins), p + 1, *w.shape[1:]))  # A^k w, k = 0..P
    powers[:, 0] = w
    for k in range(p):
        powers[:, k + 1] = A @ powers[:, k]
    y = np.einsum("bn,bknj->bkj", C, powers)
    e = np.array([lin.e for lin in lins])[:, None]
    F = y[:, 1:, 0] + np.cumsum(y[:, :-1, 1], axis=1) + e
    lag = np.arange(p)[:, None] - np.arange(p)[None, :]
    toeplitz = np.where(lag >= 0, y[:, np.maximum(lag, 0), 2], 0.0)
    return F, toeplitz @ move_expansion(p, m)


def _one_move_minimisers(G: np.ndarray, F: np.ndarray, ref: np.ndarray, u_prev: np.ndarray | float,
                         q: np.ndarray | float, s: np.ndarray | float, h_fixed: np.ndarray | float,
                         lo: np.ndarray | float, hi: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The one-move closed form of :meth:`MPC._closed_form`, for one problem (G, F, ref (P,))
    or B of them ((B, P), the scalars (B,)): the moves −g/H clipped to [lo, hi] and H.

    H and g are sums of elementwise products over the horizon (the last axis), which numpy
    sums in the same order for one problem as for each row of a batch: a case's decision is
    the same to the bit whichever batch it is solved in (an adaptive loop would carry a
    rounding difference forward and grow it)."""
    h = q * np.sum(G * G, axis=-1) + h_fixed
    g = q * np.sum(G * (F - ref), axis=-1) - s * u_prev
    with np.errstate(divide="ignore", invalid="ignore"):  # H ≤ 0 (or not finite) is refused by the caller
        return np.clip(-g / h, lo, hi), h


class _BuiltProblem(NamedTuple):
    """The CVXPY problem of one :class:`MPCConfig`, its variables and parameters (U, slack,
    F, G, reference, u_prev) and its compiled re-solver."""

    E: np.ndarray
    problem: Any
    variables: tuple
    compiled: CompiledClarabel | None


@functools.lru_cache(maxsize=32)
def _built_problem(c: MPCConfig) -> _BuiltProblem:
    """The problem of the settings ``c``, built and compiled once per process: MPCs of equal
    settings (one per job of a campaign) share it. It keeps nothing from one solve to the
    next (every solve sets every parameter), so sharing changes no result."""
    # CVXPY is imported here, with the first MPC: a command that builds none (train, say)
    # does not pay its import (about a second with scipy.sparse)
    import cvxpy as cp

    p, m = c.horizon_p, c.control_m
    E = move_expansion(p, m)
    U = cp.Variable(m, name="U")
    slack = cp.Variable(p, nonneg=True, name="slack")
    F = cp.Parameter(p, name="F")
    G = cp.Parameter((p, m), name="G")
    r = cp.Parameter(p, name="reference")
    u_prev = cp.Parameter(name="u_prev")
    y = F + G @ U
    du = cp.hstack([U[:1] - u_prev, cp.diff(U)]) if m > 1 else U - u_prev
    cost = c.q * cp.sum_squares(y - r) + c.s * cp.sum_squares(du)
    if c.r > 0:
        cost = cost + c.r * cp.sum_squares(E @ U)
    cost = cost + c.slack_linear * cp.sum(slack) + c.slack_quadratic * cp.sum_squares(slack)
    constraints = [
        U >= c.u_min_l_s, U <= c.u_max_l_s,
        du <= c.du_max_l_s, du >= -c.du_max_l_s,
        y <= c.y_max_c + slack, y >= c.y_min_c - slack,
    ]
    problem = cp.Problem(cp.Minimize(cost), constraints)
    if not problem.is_dpp():  # pragma: no cover - structural guarantee
        raise RuntimeError("the MPC problem is not DPP")
    compiled = None
    if c.resolve == "compiled":
        F.value, G.value, r.value, u_prev.value = np.zeros(p), np.zeros((p, m)), np.zeros(p), 0.0
        compiled = CompiledClarabel(problem, [F, G, r, u_prev], [U])
    return _BuiltProblem(E, problem, (U, slack, F, G, r, u_prev), compiled)


class MPC:
    """The DPP-compliant CVXPY problem of the module docstring, re-solved with Clarabel.

    MPCs of equal settings share one built problem (:func:`_built_problem`); each keeps its
    own count of failed solves. With ``unconstrained_first`` the problem is built with the
    first sample that needs the solver (CVXPY's import and canonicalisation, about a second
    once per process), so a run whose output bounds never bind builds none.
    """

    def __init__(self, config: MPCConfig | None = None) -> None:
        self.config = c = config or MPCConfig()
        self.E = move_expansion(c.horizon_p, c.control_m)
        self._built = None if c.unconstrained_first else _built_problem(c)
        self.failures = 0
        m = c.control_m
        #: Δu = D U − u(k−1) e₀: D is the first difference of the moves
        self._D = np.eye(m) - np.eye(m, k=-1)
        self._H_fixed = c.s * self._D.T @ self._D + c.r * self.E.T @ self.E

    @property
    def built(self) -> _BuiltProblem:
        """The CVXPY problem, its variables and parameters and its compiled re-solver."""
        if self._built is None:
            self._built = _built_problem(self.config)
        return self._built

    @property
    def problem(self) -> Any:
        """The CVXPY problem (``cvxpy.Problem``)."""
        return self.built.problem

    @property
    def U(self) -> Any:
        """The CVXPY variable of the free moves (M,)."""
        return self.built.variables[0]

    def solve(self, lin: LinearModel, x0: np.ndarray, reference_c: np.ndarray | float, u_prev_l_s: float) -> MPCResult:
        """Optimal input for state ``x0``, reference (scalar or (P,)) and the previous input."""
        c = self.config
        F, G = prediction_matrices(lin, x0, c.horizon_p, c.control_m)
        return self.solve_affine(F, G, reference_c, u_prev_l_s)

    def solve_affine(self, F: np.ndarray, G: np.ndarray, reference_c: np.ndarray | float,
                     u_prev_l_s: float) -> MPCResult:
        """Optimal input for the predictions ŷ = F + G·U of any predictor (F (P,), G (P×M))."""
        c = self.config
        p, m = c.horizon_p, c.control_m
        ref = np.broadcast_to(np.asarray(reference_c, dtype=float), (p,))
        u_prev = min(max(float(u_prev_l_s), c.u_min_l_s), c.u_max_l_s)
        if c.cooling_flow:
            # clip the sensitivities, not the prediction: ŷ at U = u(k−1)·1 stays F + G·U
            clipped = np.minimum(G, 0.0)
            F, G = F + (G - clipped) @ np.full(m, u_prev), clipped
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(G)) and np.all(np.isfinite(ref))):
            return self._hold(u_prev, F, G, "non-finite problem data")
        t0 = time.perf_counter()
        if c.unconstrained_first:
            free = self._closed_form(F, G, ref, u_prev)
            if free is not None:
                free.solve_time_s = time.perf_counter() - t0
                return free
        built = self.built
        if built.compiled is not None:
            sol = built.compiled.solve(F, G, ref, u_prev)
            status, u_value, solver_time = sol.status, sol.values["U"], sol.solver_time_s
        else:
            import cvxpy as cp  # loaded already: the problem was built with it

            U, _, F_par, G_par, r_par, u_prev_par = built.variables
            F_par.value, G_par.value, r_par.value, u_prev_par.value = F, G, np.array(ref), u_prev
            try:
                built.problem.solve(solver=cp.CLARABEL)
                status = built.problem.status
            except cp.error.SolverError as exc:
                status = f"solver error: {exc}"
            u_value = U.value
            stats = built.problem.solver_stats if status in OK_STATUSES else None
            solver_time = float(stats.solve_time or 0.0) if stats is not None else 0.0
        wall = time.perf_counter() - t0
        if status not in OK_STATUSES or u_value is None:
            result = self._hold(u_prev, F, G, str(status))
            result.solve_time_s = wall
            return result
        moves = np.clip(np.asarray(u_value, dtype=float).reshape(m), c.u_min_l_s, c.u_max_l_s)
        y_pred = F + G @ moves
        # the optimal slack is the predicted bound violation (it is penalised, so no larger)
        slack = np.maximum(0.0, np.maximum(y_pred - c.y_max_c, c.y_min_c - y_pred))
        return MPCResult(
            u=float(moves[0]), moves=moves, y_pred=y_pred, status=str(status), ok=True,
            solve_time_s=wall, solver_time_s=solver_time, slack_max=float(slack.max()),
        )

    @staticmethod
    def solve_affine_many(mpcs: Sequence["MPC"], F: np.ndarray, G: np.ndarray,
                          references_c: Sequence[np.ndarray | float], u_prev_l_s: Sequence[float]) -> list[MPCResult]:
        """:meth:`solve_affine` of B MPCs of one horizon P (F (B, P), G (B, P, M)).

        Where every MPC has one move and ``unconstrained_first``, the closed form of
        :meth:`_closed_form` is taken for all B at once (each with its own weights and
        bounds); an MPC whose closed form is refused there, or whose problem is not finite,
        runs its own :meth:`solve_affine`. The decisions are those of ``solve_affine`` one by
        one: the sums over the horizon run in the same order. A closed-form result's solve
        time is its share of the batch's.
        """
        configs = [mpc.config for mpc in mpcs]
        if len(mpcs) < 2 or not all(c.unconstrained_first and c.control_m == 1 for c in configs):
            return [mpc.solve_affine(f, g, r, u) for mpc, f, g, r, u in zip(mpcs, F, G, references_c, u_prev_l_s)]
        t0 = time.perf_counter()
        p = F.shape[1]

        def column(name: str) -> np.ndarray:
            return np.array([getattr(c, name) for c in configs], dtype=float)

        u_min, u_max, du_max = column("u_min_l_s"), column("u_max_l_s"), column("du_max_l_s")
        u_prev = np.minimum(np.maximum(np.asarray(u_prev_l_s, dtype=float), u_min), u_max)
        ref = np.stack([np.broadcast_to(np.asarray(r, dtype=float), (p,)) for r in references_c])
        g_col = G[:, :, 0]
        # as in solve_affine: where cooling_flow, the sensitivities clipped, ŷ at u(k−1) kept
        clipped = np.where(column("cooling_flow").astype(bool)[:, None], np.minimum(g_col, 0.0), g_col)
        f_col = F + (g_col - clipped) * u_prev[:, None]
        moves, H = _one_move_minimisers(clipped, f_col, ref, u_prev, column("q"), column("s"),
                                        np.array([mpc._H_fixed[0, 0] for mpc in mpcs]),
                                        np.maximum(u_min, u_prev - du_max), np.minimum(u_max, u_prev + du_max))
        y_pred = f_col + clipped * moves[:, None]
        finite = np.isfinite(f_col).all(1) & np.isfinite(clipped).all(1) & np.isfinite(ref).all(1)
        accepted = finite & (H > 0) & (y_pred.min(1) >= column("y_min_c")) & (y_pred.max(1) <= column("y_max_c"))
        share = (time.perf_counter() - t0) / len(mpcs)
        return [MPCResult(u=float(moves[i]), moves=moves[i:i + 1].copy(), y_pred=y_pred[i], status="optimal", ok=True,
                          solve_time_s=share, solver_time_s=0.0, closed_form=True) if accepted[i]
                else mpcs[i].solve_affine(F[i], G[i], references_c[i], u_prev_l_s[i]) for i in range(len(mpcs))]

    def _closed_form(self, F: np.ndarray, G: np.ndarray, ref: np.ndarray, u_prev: float) -> MPCResult | None:
        """The optimum without the solver where no output bound binds, else None.

        With the slack at zero the cost is Q‖F + G U − r‖² + S‖D U − u(k−1) e₀‖² + R‖E U‖²,
        of gradient 2 (H U + g), H = Q GᵀG + S DᵀD + R EᵀE, g = Q Gᵀ(F − r) − S u(k−1) e₀.
        One move (M = 1): a convex quadratic in one variable, whose minimum on the interval
        the flow and move bounds leave is −g/H clipped to it. More moves: the minimiser of
        H U = −g, if it meets the flow and move bounds. Either is the problem's optimum if the
        predicted outputs then meet their bounds (no slack is needed, and no other choice of U
        costs less).
        """
        c = self.config
        if c.control_m == 1:
            lo, hi = max(c.u_min_l_s, u_prev - c.du_max_l_s), min(c.u_max_l_s, u_prev + c.du_max_l_s)
            move, h = _one_move_minimisers(G[:, 0], F, ref, u_prev, c.q, c.s, self._H_fixed[0, 0], lo, hi)
            if not h > 0:
                return None
            moves = np.array([move])
        else:
            H = c.q * G.T @ G + self._H_fixed
            g = c.q * G.T @ (F - ref)
            g[0] -= c.s * u_prev
            try:
                moves = np.linalg.solve(H, -g)
            except np.linalg.LinAlgError:
                return None
            du = self._D @ moves
            du[0] -= u_prev
            if not (np.all(np.isfinite(moves)) and moves.min() >= c.u_min_l_s and moves.max() <= c.u_max_l_s
                    and np.abs(du).max() <= c.du_max_l_s):
                return None
        y_pred = F + G @ moves
        if not (y_pred.min() >= c.y_min_c and y_pred.max() <= c.y_max_c):
            return None
        return MPCResult(u=float(moves[0]), moves=moves, y_pred=y_pred, status="optimal", ok=True,
                         solve_time_s=0.0, solver_time_s=0.0, closed_form=True)

    def _hold(self, u_prev: float, F: np.ndarray, G: np.ndarray, status: str) -> MPCResult:
        self.failures += 1
        moves = np.full(self.config.control_m, u_prev)
        return MPCResult(u=u_prev, moves=moves, y_pred=F + G @ moves, status=status, ok=False,
                         solve_time_s=0.0, solver_time_s=0.0)
