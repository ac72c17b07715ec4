"""Settings of the constrained MPC (:mod:`workbench.control.mpc`): horizons, weights, bounds
and how each sample's problem is solved, and the named presets.

Examples
--------
>>> MPCConfig().horizon_p, mpc_preset("tuned").horizon_p
(10, 15)
"""

from __future__ import annotations

from dataclasses import dataclass

from workbench.errors import ConfigError
from workbench.validation import require_finite, require_positive

__all__ = ["RESOLVE_MODES", "MPCConfig", "MPC_PRESETS", "DEFAULT_MPC_PRESET", "mpc_preset"]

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
    unconstrained_first : bool
        Before calling the solver, solve the problem in closed form with the slack at zero:
        with one move (M = 1) the cost's minimiser clipped to the flow and move bounds, with
        more the minimiser of a linear solve in the M moves if it meets them. Where the
        predicted outputs then meet their bounds, that is the optimum (the problem is convex;
        Clarabel's to its tolerance, about 1e-8 relative), and the solver runs only where an
        output bound binds, or, with M > 1, a flow or move bound (default on; off: Clarabel
        every sample).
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
    unconstrained_first: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon_p, int) and self.horizon_p >= 1):
            raise ConfigError(f"MPCConfig.horizon_p must be a positive integer, got {self.horizon_p!r}")
        if not (isinstance(self.control_m, int) and 1 <= self.control_m <= self.horizon_p):
            raise ConfigError(f"MPCConfig.control_m must be in 1..horizon_p={self.horizon_p}, got {self.control_m!r}")
        require_positive(self, "q", "r", "s", "slack_linear", "slack_quadratic", "du_max_l_s", allow_zero=True)
        require_finite(self, "u_min_l_s", "u_max_l_s")
        if not self.u_min_l_s < self.u_max_l_s:
            raise ConfigError(f"MPCConfig.u_min_l_s ({self.u_min_l_s}) must be below u_max_l_s ({self.u_max_l_s})")
        for name in ("reference_preview", "cooling_flow", "unconstrained_first"):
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
