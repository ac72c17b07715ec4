"""Settings of the dual unscented Kalman filter (:mod:`workbench.estimation.dual_ukf`) and their presets.

The parameter filter of the dual UKF estimates either weights of the NSSNN (the paper's
dual estimation, ``adapted = "all"`` or ``"input-output"``) or one physical parameter of the
plant, the optical efficiency factor η (``adapted = "optics"``): the factor by which the
field turns the measured irradiance into heat, relative to the field the model was trained
on. η multiplies the model's irradiance-proportional inputs in physical units, so the model
keeps its offline weights and their stability, and η's sign cannot turn the model's flow
response around. Dirty mirrors, a defocused collector and a drifted pyranometer all show as
η < 1.

Examples
--------
>>> preset("replay").r_output
1.0
>>> DualUKFConfig(adapted="optics", p_ww0=3e-4).adapted
'optics'
>>> DualUKFConfig(adapted="sun")
Traceback (most recent call last):
...
workbench.errors.ConfigError: DualUKFConfig.adapted must be one of ['all', 'input-output', 'optics'], got 'sun'
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from workbench.errors import ConfigError
from workbench.model.stability import Bound
from workbench.validation import require_finite, require_positive, require_range

__all__ = ["ADAPTED_WEIGHTS", "ADAPTED_CHOICES", "OPTICS_FACTOR_BOUNDS", "PRESETS", "DualUKFConfig", "preset"]

#: The weight matrices each ``DualUKFConfig.adapted`` choice adapts (None: all).
ADAPTED_WEIGHTS: dict[str, tuple[str, ...] | None] = {"all": None, "input-output": ("W_B", "W_C")}
#: Every ``DualUKFConfig.adapted`` choice: the weight choices and ``optics`` (the factor η).
ADAPTED_CHOICES: tuple[str, ...] = (*ADAPTED_WEIGHTS, "optics")
#: The range the optical efficiency factor η is held in [-]: a field that turns more than
#: 1.5 times or less than a fifth of the model's field's heat out of the same sun is not a
#: drifted field but a wrong model or a failed sensor, which η must not absorb.
OPTICS_FACTOR_BOUNDS: tuple[float, float] = (0.2, 1.5)


@dataclass(frozen=True)
class DualUKFConfig:
    """Settings of the dual filter (defaults: the paper's experiment 5.1).

    Attributes
    ----------
    p_xx0 : float
        Initial state covariance, Pxx(0) = p_xx0·I (scaled units). Paper: 1.
    p_ww0 : float
        Initial covariance of the parameter filter, Pww(0) = p_ww0·I: of the weights (scaled
        units; paper 5.1: 5e-3, 5.2: 2e-3), or of η [-²] with ``adapted = "optics"``.
    mu : float
        Forgetting factor of the parameter filter, P_ww ← P_ww/μ. Paper 5.1: 0.9986; 5.2: 0.9987.
    p_ww_max : float or None
        Cap on the eigenvalues of P_ww after forgetting (None = p_ww0). Forgetting inflates
        P_ww without limit along directions the data do not excite (e.g. the NSSNN's
        change-of-coordinates ambiguity), which lets the weights wander; the cap (a standard
        safeguard of forgetting-factor estimators) keeps P_ww within its initial size.
    q_x : float
        State process-noise variance (scaled units).
    r_output : float
        Output measurement-noise variance in the output's unit squared (e.g. °C²).
    alpha, beta, kappa : float
        Van der Merwe sigma-point parameters of both filters.
    gate : float
        Normalised innovation squared above which a sample is flagged (χ²₁ 99.9 %: 10.83).
    reject_gated : bool
        Skip the state update of a flagged sample (robust filtering; off by default).
    settle_samples : int
        Weights held for the first ``settle_samples`` samples after :meth:`DualUKF.initialise`
        (the initialising one included) while the state filter settles from P_xx(0)
        (0 = adapt from the first sample, as eqs. 8–11 read). Until the state estimate has
        settled, the innovations are mostly its initial error; a weight filter that adapts on
        them learns that error instead of the plant's.
    adapted : {'all', 'input-output', 'optics'}
        What the parameter filter estimates: all the weights (the paper's); only the input
        and output matrices W_B and W_C — the model's gains from the inputs (sun, flow,
        inlet) and to the outlet, while its dynamics (W_A, W_D, W_E) stay the offline ones
        and stable without projection; or, with ``optics``, none of the weights but the
        optical efficiency factor η (module docstring), held in :data:`OPTICS_FACTOR_BOUNDS`.
    bound : {'paper', 'strict'}
        Stability bound enforced on the weights after each update.
    margin : float
        Projection target 1 − margin.
    """

    p_xx0: float = 1.0
    p_ww0: float = 5e-3
    mu: float = 0.9986
    p_ww_max: float | None = None
    q_x: float = 1e-4
    r_output: float = 0.25
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    gate: float = 10.83
    reject_gated: bool = False
    settle_samples: int = 0
    adapted: str = "all"
    bound: Bound = "paper"
    margin: float = 0.01

    def __post_init__(self) -> None:
        require_positive(self, "p_xx0", "p_ww0", "q_x", "r_output", "gate")
        if self.p_ww_max is not None and not (math.isfinite(self.p_ww_max) and self.p_ww_max > 0):
            raise ConfigError(f"DualUKFConfig.p_ww_max must be positive, got {self.p_ww_max!r}")
        if not 0 < self.mu <= 1:
            raise ConfigError(f"DualUKFConfig.mu must be in (0, 1], got {self.mu!r}")
        if not isinstance(self.settle_samples, int) or self.settle_samples < 0:
            raise ConfigError(f"DualUKFConfig.settle_samples must be an integer >= 0, got {self.settle_samples!r}")
        require_range(self, "alpha", 0.0, 1.0, low_open=True)
        require_positive(self, "beta", allow_zero=True)
        require_finite(self, "kappa")
        require_range(self, "margin", 0.0, 1.0, high_open=True)
        if self.adapted not in ADAPTED_CHOICES:
            raise ConfigError(f"DualUKFConfig.adapted must be one of {list(ADAPTED_CHOICES)}, got {self.adapted!r}")
        if self.bound not in ("paper", "strict"):
            raise ConfigError(f"DualUKFConfig.bound must be 'paper' or 'strict', got {self.bound!r}")
        if not isinstance(self.reject_gated, bool):
            raise ConfigError(f"DualUKFConfig.reject_gated must be true or false, got {self.reject_gated!r}")


#: Filter settings by name: the paper's two experiments, and ``replay``, the settings of a
#: replay of logged data (``workbench adapt``): a weight covariance small enough for the
#: workbench's unit-variance scaling (the paper's 5e-3 makes the replayed prediction worse
#: than the frozen model's), an output noise of 1 °C² and a state process noise of 1e-2, which
#: let the state filter follow a real loop's unmodelled moves so that the weights learn only
#: what persists (docs/model.md has the measurements behind them).
PRESETS: dict[str, DualUKFConfig] = {
    "replay": DualUKFConfig(p_xx0=1.0, p_ww0=1e-7, mu=0.9986, r_output=1.0, q_x=1e-2),
    "paper-5.1": DualUKFConfig(p_xx0=1.0, p_ww0=5e-3, mu=0.9986),
    "paper-5.2": DualUKFConfig(p_xx0=1.0, p_ww0=2e-3, mu=0.9987),
}


def preset(name: str, **overrides: float | int | str | None) -> DualUKFConfig:
    """A preset by name ('replay', 'paper-5.1', 'paper-5.2') with optional field overrides."""
    if name not in PRESETS:
        raise ConfigError(f"unknown dual-UKF preset {name!r}; available: {sorted(PRESETS)}")
    return replace(PRESETS[name], **{k: v for k, v in overrides.items() if v is not None})
