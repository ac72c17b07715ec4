"""Constrained MPC of the paper (eqs. 2–5), posed once in CVXPY and re-solved by Clarabel.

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
from typing import Any, NamedTuple

import numpy as np

from workbench.control.linearize import LinearModel
from workbench.control.resolve import CompiledClarabel
from workbench.errors import ConfigError
from workbench.validation import require_finite, require_positive

__all__ = [
    "OK_STATUSES", "RESOLVE_MODES", "MPCConfig", "MPC_PRESETS", "DEFAULT_MPC_PRESET", "mpc_preset", "MPCResult",
    "move_expansion", "prediction_matrices", "prediction_matrices_many", "MPC"
]

#: CVXPY's statuses with a usable solution (``cp.OPTIMAL``, ``cp.OPTIMAL_INACCURATE``).
OK_STATUSES = ("optimal", "optimal_inaccurate")
#: How each sample's problem is re-solved: CVXPY's compiled map + Clarabel, or problem.solve.
RESOLVE_MODES = ("compiled", "cvxpy")


@dataclass(frozen=True)
class MPCConfig:
    """Horizons, weights and bounds (defaults: the paper's field tests, Ts = 15 s, P = 10, M = 1).

    Attributes
    ----------
    horizon_p : int
        Prediction horizon P [samples].
    control_m : int
        Control horizon M [samples], 1 ≤ M ≤ P.
    q : float
        Output error weight Q [1/°C²].
    r : float
        Input weight R [1/(l/s)²] on the flow itself (the paper's ‖u‖²_R).
    s : float
        Move weight S [1/(l/s)²].
    u_min_l_s, u_max_l_s : float
        Flow per loop bounds [l/s] (0.2–1.2 at ACUREX).
    du_max_l_s : float
        Largest move per sample [l/s].
    y_min_c, y_max_c : float
        Soft outlet temperature bounds [°C]; y_max below the oil's 305 °C limit.
    slack_linear, slack_quadratic : float
        Penalties ρ₁ [1/°C] and ρ₂ [1/°C²] of the output-bound slack.
    resolve : str
        ``"compiled"`` (CVXPY's compiled parameter map, then Clarabel directly; default) or
        ``"cvxpy"`` (``problem.solve`` every sample); the same solution either way.
    reference_preview : bool
        Track the known future set points r(k+1), …, r(k+P) over the horizon, so the
        controller moves before a scheduled step (off by default: the paper's controller
        held r(k) over the horizon). Used by the neural MPC controllers.
    cooling_flow : bool
        Clip the predicted response of the outlet to each move at zero from above
        (G ≤ 0, the prediction at the current input unchanged): more flow does not heat the
        outlet. That is the energy balance's steady-state sign; in a transient, more flow can
        bring a hotter slug of oil out sooner, which the clip ignores. It guards against a
        learned model whose sign is unreliable far from its training data (a field cooled by
        a cloud), on which the MPC pumps harder the colder the outlet is. Off by default (the
        paper's MPC uses the model as it is).
    """

    horizon_p: int = 10
    control_m: int = 1
    q: float = 1.0
    r: float = 0.0
    s: float = 20.0
    u_min_l_s: float = 0.2
    u_max_l_s: float = 1.2
    du_max_l_s: float = 0.15
    y_min_c: float = 0.0
    y_max_c: float = 298.0
    slack_linear: float = 1e4
    slack_quadratic: float = 1e3
    resolve: str = "compiled"
    reference_preview: bool = False
    cooling_flow: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon_p, int) and self.horizon_p >= 1):
            raise ConfigError(f"MPCConfig.horizon_p must be a positive integer, got {self.horizon_p!r}")
        if not (isinstance(self.control_m, int) and 1 <= self.control_m <= self.horizon_p):
            raise ConfigError(f"MPCConfig.control_m must be in 1..horizon_p={self.horizon_p}, got {self.control_m!r}")
        require_positive(self, "q", "r", "s", "slack_linear", "slack_quadratic", "du_max_l_s", allow_zero=True)
        require_finite(self, "u_min_l_s", "u_max_l_s")
        if not self.u_min_l_s < self.u_max_l_s:
            raise ConfigError(f"MPCConfig.u_min_l_s ({self.u_min_l_s}) must be below u_max_l_s ({self.u_max_l_s})")
        for name in ("reference_preview", "cooling_flow"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"MPCConfig.{name} must be true or false, got {getattr(self, name)!r}")
        if self.resolve not in RESOLVE_MODES:
            raise ConfigError(f"MPCConfig.resolve must be one of {list(RESOLVE_MODES)}, got {self.resolve!r}")
        if not self.y_min_c < self.y_max_c:
            raise ConfigError(f"MPCConfig.y_min_c ({self.y_min_c}) must be below y_max_c ({self.y_max_c})")


#: MPC settings by name. ``paper``: the field tests' (P = 10, M = 1, r(k) held over the
#: horizon, the model's flow response as it is). ``tuned``: the neural controllers' default —
#: a horizon of 15 samples (3.75 min), the known set-point schedule over it (which the
#: exact-model bound has too), the cooling-flow clip and a largest move of 0.30 l/s per loop,
#: the most the pump slews in one sample (0.2 l/s² × 15 s over 10 loops); docs/control.md has
#: the measurements behind each.
MPC_PRESETS: dict[str, MPCConfig] = {
    "paper": MPCConfig(),
    "tuned": MPCConfig(horizon_p=15, control_m=1, reference_preview=True, cooling_flow=True, du_max_l_s=0.30),
}
#: The preset the neural MPC controllers start from.
DEFAULT_MPC_PRESET = "tuned"


def mpc_preset(name: str) -> MPCConfig:
    """The MPC settings of a preset (:data:`MPC_PRESETS`).

    Examples
    --------
    >>> mpc_preset("paper").horizon_p, mpc_preset("tuned").reference_preview
    (10, True)
    >>> mpc_preset("fast")
    Traceback (most recent call last):
    ...
    workbench.errors.ConfigError: unknown MPC preset 'fast'; available: ['paper', 'tuned']
    """
    if name not in MPC_PRESETS:
        raise ConfigError(f"unknown MPC preset {name!r}; available: {sorted(MPC_PRESETS)}")
    return MPC_PRESETS[name]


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
    y = np.empty((len(lins), p + 1, 3))
    for k in range(p + 1):
        y[:, k] = np.einsum("bn,bnj->bj", C, w)
        w = A @ w
    e = np.array([lin.e for lin in lins])[:, None]
    F = y[:, 1:, 0] + np.cumsum(y[:, :-1, 1], axis=1) + e
    lag = np.arange(p)[:, None] - np.arange(p)[None, :]
    toeplitz = np.where(lag >= 0, y[:, np.maximum(lag, 0), 2], 0.0)
    return F, toeplitz @ move_expansion(p, m)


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
    own count of failed solves.
    """

    def __init__(self, config: MPCConfig | None = None) -> None:
        self.config = c = config or MPCConfig()
        built = _built_problem(c)
        self.E, self.problem, self.compiled = built.E, built.problem, built.compiled
        self.U, self.slack, self.F, self.G, self.r, self.u_prev = built.variables
        self.failures = 0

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
        if self.compiled is not None:
            sol = self.compiled.solve(F, G, ref, u_prev)
            status, u_value, solver_time = sol.status, sol.values["U"], sol.solver_time_s
        else:
            import cvxpy as cp  # loaded already: the problem was built with it

            self.F.value, self.G.value, self.r.value, self.u_prev.value = F, G, np.array(ref), u_prev
            try:
                self.problem.solve(solver=cp.CLARABEL)
                status = self.problem.status
            except cp.error.SolverError as exc:
                status = f"solver error: {exc}"
            u_value = self.U.value
            stats = self.problem.solver_stats if status in OK_STATUSES else None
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

    def _hold(self, u_prev: float, F: np.ndarray, G: np.ndarray, status: str) -> MPCResult:
        self.failures += 1
        moves = np.full(self.config.control_m, u_prev)
        return MPCResult(u=u_prev, moves=moves, y_pred=F + G @ moves, status=status, ok=False,
                         solve_time_s=0.0, solver_time_s=0.0)
