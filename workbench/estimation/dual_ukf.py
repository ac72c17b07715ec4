"""Dual unscented Kalman filter: online weights and hyperstate of the NSSNN (paper eqs. 8–11).

Two filters share each sample k (Wan & van der Merwe's dual estimation, as the paper uses it):

* **weight filter** — state θ, random walk θ(k) = θ(k−1) with forgetting
  P_ww ← P_ww/μ; measurement y(k) = W_C(θ) f(x̂(k−1), u(k−1), θ), all 2P+1 weight sigma
  points evaluated in one batched call of the model's functional form; after its update
  the stability projection is applied to θ̂ (:meth:`DualUKF._keep_stable`);
* **state filter** — state x, x(k) = f(x(k−1), u(k−1), θ̂(k−1)) + q,  y(k) = W_C x(k) + r.

Order per sample: time updates of both, then the weight measurement update, then the state
measurement update (the state filter uses the weights of k−1, so its innovation is the
model's honest one-step prediction error). All in the model's scaled units; R is given in
the output's physical unit squared. ``freeze()`` stops the weight filter (a fault must not be
learned into the model); the state filter keeps running. ``DualUKFConfig.settle_samples``
holds the weights the same way for the first samples after ``initialise()``, while the
state estimate settles from its start.

Examples
--------
>>> import torch
>>> from workbench.model.nssnn import NSSNN, NSSNNConfig
>>> f = DualUKF(NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64, seed=0), preset("paper-5.1", p_ww0=1e-6))
>>> f.initialise(torch.tensor([250.0]))
>>> est = f.step(torch.tensor([250.5]), torch.tensor([0.6]))
>>> est.y_pred.shape, est.adapting
(torch.Size([1]), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch
from torch import Tensor

from workbench.estimation.sigma_points import MerweScaledSigmaPoints
from workbench.estimation.ukf import UnscentedKalmanFilter
from workbench.model.nssnn import NSSNN, output_flat, step_flat
from workbench.model.stability import Bound, project_flat
from workbench.errors import ConfigError, DataError
from workbench.validation import require_finite, require_positive, require_range

__all__ = ["ADAPTED_WEIGHTS", "PRESETS", "DualUKFConfig", "preset", "DualEstimate", "DualUKF"]

#: The weight matrices each ``DualUKFConfig.adapted`` choice adapts (None: all).
ADAPTED_WEIGHTS: dict[str, tuple[str, ...] | None] = {"all": None, "input-output": ("W_B", "W_C")}


@dataclass(frozen=True)
class DualUKFConfig:
    """Settings of the dual filter (defaults: the paper's experiment 5.1).

    Attributes
    ----------
    p_xx0 : float
        Initial state covariance, Pxx(0) = p_xx0·I (scaled units). Paper: 1.
    p_ww0 : float
        Initial weight covariance, Pww(0) = p_ww0·I. Paper 5.1: 5e-3; 5.2: 2e-3.
    mu : float
        Forgetting factor of the weight filter, P_ww ← P_ww/μ. Paper 5.1: 0.9986; 5.2: 0.9987.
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
    adapted : {'all', 'input-output'}
        Which weights the weight filter adapts: all of them (the paper's), or only the input
        and output matrices W_B and W_C — the model's gains from the inputs (sun, flow,
        inlet) and to the outlet, which a drifted plant changes (optics, heat loss), while
        its dynamics (W_A, W_D, W_E) stay the offline ones and stable without projection.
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
        if self.adapted not in ADAPTED_WEIGHTS:
            raise ConfigError(f"DualUKFConfig.adapted must be one of {list(ADAPTED_WEIGHTS)}, got {self.adapted!r}")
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


def preset(name: str, **overrides: float | int | None) -> DualUKFConfig:
    """A preset by name ('replay', 'paper-5.1', 'paper-5.2') with optional field overrides."""
    if name not in PRESETS:
        raise ConfigError(f"unknown dual-UKF preset {name!r}; available: {sorted(PRESETS)}")
    return replace(PRESETS[name], **{k: v for k, v in overrides.items() if v is not None})


@dataclass
class DualEstimate:
    """What the dual filter knows after sample k.

    Attributes
    ----------
    x : (Nn,) filtered hyperstate x̂(k|k), scaled.
    y_pred : (Ny,) one-step prediction ŷ(k|k−1), physical units.
    y_filt : (Ny,) filtered output W_C x̂(k|k), physical units.
    innovation : (Ny,) y(k) − ŷ(k|k−1), physical units (NaN when the sample was skipped).
    nis : float, normalised innovation squared of the state filter.
    gated : bool, nis above the gate.
    skipped : bool, the measurement was missing (NaN): no update.
    adapting : bool, the weight filter ran this sample.
    """

    x: Tensor
    y_pred: Tensor
    y_filt: Tensor
    innovation: Tensor
    nis: float
    gated: bool
    skipped: bool
    adapting: bool


class DualUKF:
    """``step(y, u) -> DualEstimate`` once per sample; ``u`` is the input applied since the last sample.

    Parameters
    ----------
    model : NSSNN
        The model to adapt; its weights are updated in place (a copy is not made).
    config : DualUKFConfig
    """

    def __init__(self, model: NSSNN, config: DualUKFConfig | None = None) -> None:
        self.model = model
        self.config = config or DualUKFConfig()
        c = self.config
        mc = model.config
        dtype = model.theta.dtype
        self.frozen = False
        self.steps = 0
        self.projections = 0
        self._since_initialise = 1  # samples seen since initialise(), the initialising one included
        scaling = torch.cat([model.u_mean, model.u_std, model.y_mean, model.y_std]).tolist()
        self._batch_key = (c, mc, dtype, tuple(scaling))
        y_var = (model.y_std.detach() ** 2)
        R = torch.diag(torch.full((mc.n_outputs,), c.r_output, dtype=dtype) / y_var)

        # Weight filter: random walk over the adapted weights θ[idx], forgetting applied to P
        # in predict(); the other weights stay at their values in self._theta.
        self._theta = model.flat_weights().detach().clone()
        self._idx = _adapted_indices(mc, c.adapted)
        n_adapted = int(self._idx.numel())
        #: every weight adapted, in the layout's order: the filter's state is the flat vector itself
        self._adapts_all = n_adapted == mc.n_weights
        self.wf = UnscentedKalmanFilter(
            n_adapted, mc.n_outputs, fx=lambda s: s, hx=self._h_weights,
            points=MerweScaledSigmaPoints(n_adapted, c.alpha, c.beta, c.kappa, dtype=dtype), gate=c.gate, dtype=dtype,
        )
        self.wf.x = self._theta[self._idx].clone()
        self.wf.P = c.p_ww0 * torch.eye(n_adapted, dtype=dtype)
        self.wf.Q = torch.zeros(n_adapted, n_adapted, dtype=dtype)
        self.wf.R = R.clone()

        self.xf = UnscentedKalmanFilter(
            mc.n_states, mc.n_outputs, fx=self._f_state, hx=self._h_state,
            points=MerweScaledSigmaPoints(mc.n_states, c.alpha, c.beta, c.kappa, dtype=dtype), gate=c.gate, dtype=dtype,
            reject_gated=c.reject_gated,
        )
        self.xf.P = c.p_xx0 * torch.eye(mc.n_states, dtype=dtype)
        self.xf.Q = c.q_x * torch.eye(mc.n_states, dtype=dtype)
        self.xf.R = R.clone()

    # Model maps (scaled units) -----------------------------------------------------------------
    def _full(self, adapted: Tensor) -> Tensor:
        """All weights (..., n_weights) with the adapted ones (..., n_adapted) in place."""
        if self._adapts_all:
            return adapted
        full = self._theta.expand(*adapted.shape[:-1], -1).clone()
        full[..., self._idx] = adapted
        return full

    def _h_weights(self, thetas: Tensor, x: Tensor, u: Tensor) -> Tensor:
        full = self._full(thetas)
        return output_flat(step_flat(x, u, full, self.model.config), full, self.model.config)

    def _f_state(self, sigmas: Tensor, u: Tensor, theta: Tensor) -> Tensor:
        return step_flat(sigmas, u, theta, self.model.config)

    def _h_state(self, sigmas: Tensor, theta: Tensor) -> Tensor:
        return output_flat(sigmas, theta, self.model.config)

    # Control of adaptation --------------------------------------------------------------------
    def freeze(self) -> None:
        """Stop weight adaptation (the state filter keeps running)."""
        self.frozen = True

    def unfreeze(self) -> None:
        """Resume the weight filter."""
        self.frozen = False

    @property
    def theta(self) -> Tensor:
        """Current weight estimate θ̂ (flat, all weights)."""
        return self._theta

    def reset_weights(self, theta: Tensor) -> None:
        """Restart the weight filter from ``theta`` with its initial covariance Pww(0)
        (e.g. the offline weights, when adaptation has led the model astray)."""
        self._theta = theta.detach().clone().to(self.wf.x.dtype)
        self.wf.x = self._theta[self._idx].clone()
        self.wf.P = self.config.p_ww0 * torch.eye(self.wf.x.numel(), dtype=self.wf.x.dtype)
        with torch.no_grad():
            self.model.theta.copy_(self._theta)

    @property
    def jitter_repairs(self) -> int:
        return self.wf.jitter_repairs + self.xf.jitter_repairs

    @property
    def batch_key(self) -> tuple:
        """What filters stepped together by :func:`~workbench.estimation.dual_ukf_batch.step_many`
        must share: the settings, the model's layout, dtype and scaling (equal keys: one
        checkpoint, one DualUKFConfig). The scaling is read once, at construction: the filter
        works in the units of the model it was given."""
        return self._batch_key

    @property
    def skipped(self) -> int:
        return self.xf.skipped_updates

    def initialise(self, y: Tensor) -> None:
        """Set x̂ so that W_C x̂ = y (least norm), from a first measurement (physical units)."""
        m = self.model
        ys = m.scale_y(torch.as_tensor(y, dtype=m.theta.dtype).reshape(-1))
        self.xf.x = (torch.linalg.pinv(m.W_C.detach()) @ ys).reshape(-1)
        self._since_initialise = 1

    def _forget(self, P: Tensor) -> Tensor:
        """P/μ with its eigenvalues capped at p_ww_max."""
        P = P / self.config.mu
        cap = self.config.p_ww0 if self.config.p_ww_max is None else self.config.p_ww_max
        evals, evecs = torch.linalg.eigh(P)
        if float(evals.max()) <= cap:
            return P
        return (evecs * evals.clamp(max=cap)) @ evecs.transpose(0, 1)

    def _keep_stable(self, theta_post: Tensor) -> Tensor:
        """Project the updated weights onto {bound ≤ 1 − margin}, counted in ``projections``.

        The projection of :func:`workbench.model.stability.project_flat`: W_A and W_D scaled by
        (1 − margin)/bound. (Shortening the update instead, to stay inside along its direction,
        stops adaptation altogether for a model trained onto the boundary, as the shipped ones
        are: any step that raises the bound is cut to nothing.)
        """
        projected = project_flat(theta_post, self.model.config, self.config.bound, self.config.margin)
        self.projections += int(not torch.equal(projected, theta_post))
        return projected

    # One sample ------------------------------------------------------------------------------
    @torch.inference_mode()
    def step(self, y: Tensor, u: Tensor) -> DualEstimate:
        """Filter the measurement y(k) (physical, (Ny,)) given the input u(k−1) (physical, (Nu,)).

        Runs in inference mode (no autograd bookkeeping on its many small tensors): the
        estimates it returns and keeps are not for differentiation.
        """
        m = self.model
        dtype = m.theta.dtype
        u_s = m.scale_u(torch.as_tensor(u, dtype=dtype).reshape(-1))
        if not torch.isfinite(u_s).all():
            raise DataError(f"DualUKF.step: input u must be finite, got {torch.as_tensor(u).tolist()}")
        y_phys = torch.as_tensor(y, dtype=dtype).reshape(-1)
        y_s = m.scale_y(y_phys)
        theta_prev = self._theta.clone()
        x_prev = self.xf.x.clone()
        missing = bool(torch.isnan(y_s).any())

        # time updates
        self.xf.predict(u=u_s, theta=theta_prev)
        y_pred_s = output_flat(self.xf.x, theta_prev, m.config)
        settling = self._since_initialise < self.config.settle_samples
        self._since_initialise += 1
        adapting = not self.frozen and not missing and not settling
        if adapting:
            self.wf.P = self._forget(self.wf.P)
            self.wf.update(y_s, redraw=True, x=x_prev, u=u_s)
            self._theta = self._keep_stable(self._full(self.wf.x))
            self.wf.x = self._theta[self._idx].clone()
            m.theta.data.copy_(self._theta)
        # state measurement update with the weights of k−1
        updated = self.xf.update(y_s, theta=theta_prev)
        self.steps += 1
        rejected = not updated and not missing
        innovation = m.y_std * self.xf.y if (updated or rejected) else torch.full_like(y_phys, float("nan"))
        return DualEstimate(
            x=self.xf.x.clone(),
            y_pred=m.unscale_y(y_pred_s).detach(),
            y_filt=m.unscale_y(output_flat(self.xf.x, self._theta, m.config)).detach(),
            innovation=innovation.detach(),
            nis=self.xf.nis if (updated or rejected) else float("nan"),
            gated=bool((updated or rejected) and self.xf.last_gated),
            skipped=missing,
            adapting=adapting,
        )

    def predict_outputs(self, u_future: Tensor) -> Tensor:
        """Outputs (H, Ny), physical, of a free run from x̂(k|k) over inputs u(k..k+H−1) (physical)."""
        m = self.model
        u_s = m.scale_u(torch.as_tensor(u_future, dtype=m.theta.dtype))
        x = self.xf.x
        out = []
        with torch.no_grad():
            for k in range(u_s.shape[0]):
                x = step_flat(x, u_s[k], self._theta, m.config)
                out.append(output_flat(x, self._theta, m.config))
        return m.unscale_y(torch.stack(out))


def _adapted_indices(config, adapted: str) -> Tensor:
    """Positions in the flat weight vector of the matrices ``adapted`` names."""
    names = ADAPTED_WEIGHTS[adapted]
    idx, i = [], 0
    for name, (r, c) in config.shapes().items():
        if names is None or name in names:
            idx.extend(range(i, i + r * c))
        i += r * c
    return torch.tensor(idx, dtype=torch.long)
