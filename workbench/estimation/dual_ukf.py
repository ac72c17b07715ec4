"""Dual unscented Kalman filter: online weights and hyperstate of the NSSNN (paper eqs. 8–11).

Two filters share each sample k (Wan & van der Merwe's dual estimation, as the paper uses it):

* **weight filter** — state θ, random walk θ(k) = θ(k−1) with forgetting
  P_ww ← P_ww/μ; measurement y(k) = W_C(θ) f(x̂(k−1), u(k−1), θ), all 2P+1 weight sigma
  points evaluated in one batched call of the model's functional form; after its update
  the stability projection is applied to θ̂ (:meth:`DualUKF._keep_stable`);
* **state filter** — state x, x(k) = f(x(k−1), u(k−1), θ̂(k−1)) + q,  y(k) = W_C x(k) + r.

With ``DualUKFConfig.adapted = "optics"`` the weight filter's state is instead the optical
efficiency factor η (:mod:`workbench.estimation.dual_ukf_config`), a random walk with the
same forgetting, measured through y(k) = W_C f(x̂(k−1), g(η) ⊙ u(k−1), θ) with g(η) equal to
η on the model's irradiance-proportional inputs (``sun_inputs``) and 1 elsewhere, in
physical units before the model's scaling; the weights stay the offline ones, and the state
filter sees the inputs g(η̂(k−1)) ⊙ u(k−1).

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

from dataclasses import dataclass
from typing import Sequence

import torch
from torch import Tensor

from workbench.errors import ConfigError, DataError
from workbench.estimation.dual_ukf_config import (ADAPTED_WEIGHTS, OPTICS_FACTOR_BOUNDS, PRESETS, DualUKFConfig,
                                                  preset)
from workbench.estimation.sigma_points import MerweScaledSigmaPoints
from workbench.estimation.ukf import UnscentedKalmanFilter
from workbench.model.nssnn import NSSNN, output_flat, step_flat
from workbench.model.stability import project_flat

__all__ = ["ADAPTED_WEIGHTS", "PRESETS", "DualUKFConfig", "preset", "DualEstimate", "DualUKF"]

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
    sun_inputs : sequence of int
        Positions of the model's inputs proportional to the irradiance (the irradiance
        itself, irradiance over flow, ...): the inputs η multiplies; needed with
        ``adapted = "optics"`` only.
    """

    def __init__(self, model: NSSNN, config: DualUKFConfig | None = None, sun_inputs: Sequence[int] = ()) -> None:
        self.model = model
        self.config = config or DualUKFConfig()
        c = self.config
        mc = model.config
        dtype = model.theta.dtype
        self.frozen = False
        #: adaptation paused by the caller for the next samples while True (e.g. while the
        #: inlet is in transient), independently of freeze(), which the supervisor owns
        self.held = False
        self.steps = 0
        self.projections = 0
        self._since_initialise = 1  # samples seen since initialise(), the initialising one included
        self.sun_inputs = _checked_sun_inputs(sun_inputs, mc.n_inputs, c.adapted)
        #: the parameter filter estimates the optical factor η, not weights
        self.adapts_optics = c.adapted == "optics"
        scaling = torch.cat([model.u_mean, model.u_std, model.y_mean, model.y_std]).tolist()
        self._batch_key = (c, mc, dtype, tuple(scaling), self.sun_inputs)
        y_var = (model.y_std.detach() ** 2)
        R = torch.diag(torch.full((mc.n_outputs,), c.r_output, dtype=dtype) / y_var)

        # Parameter filter: random walk over the adapted weights θ[idx] (the other weights stay
        # at their values in self._theta), or over η; forgetting applied to P before each update.
        self._theta = model.flat_weights().detach().clone()
        self._theta_start = self._theta.clone()
        self._idx = _adapted_indices(mc, c.adapted)
        n_adapted = 1 if self.adapts_optics else int(self._idx.numel())
        #: every weight adapted, in the layout's order: the filter's state is the flat vector itself
        self._adapts_all = n_adapted == mc.n_weights
        self.wf = UnscentedKalmanFilter(
            n_adapted, mc.n_outputs, fx=lambda s: s, hx=self._h_optics if self.adapts_optics else self._h_weights,
            points=MerweScaledSigmaPoints(n_adapted, c.alpha, c.beta, c.kappa, dtype=dtype), gate=c.gate, dtype=dtype,
        )
        self.wf.x = self._parameters_start()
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

    def _gains(self, eta: Tensor) -> Tensor:
        """g(η) (..., Nu): η (..., 1) on the irradiance-proportional inputs, 1 elsewhere."""
        g = torch.ones(*eta.shape[:-1], self.model.config.n_inputs, dtype=eta.dtype)
        g[..., list(self.sun_inputs)] = eta[..., :1]
        return g

    def _h_optics(self, etas: Tensor, x: Tensor, u: Tensor) -> Tensor:
        """Outputs (N, Ny) of one step from x for η's sigma points (N, 1); ``u`` physical."""
        u_s = self.model.scale_u(u * self._gains(etas))
        return output_flat(step_flat(x, u_s, self._theta, self.model.config), self._theta, self.model.config)

    @property
    def input_gains(self) -> Tensor:
        """g(η̂) (Nu,): the factors the model's physical inputs are multiplied by before the
        model sees them (ones unless ``adapted = "optics"``)."""
        if not self.adapts_optics:
            return torch.ones(self.model.config.n_inputs, dtype=self.wf.x.dtype)
        return self._gains(self.wf.x)

    @property
    def optics_factor(self) -> float:
        """η̂ [-], the estimated optical efficiency factor (1 unless ``adapted = "optics"``)."""
        return float(self.wf.x[0]) if self.adapts_optics else 1.0

    def _parameters_start(self) -> Tensor:
        """The parameter filter's start: the offline adapted weights, or η = 1."""
        if self.adapts_optics:
            return torch.ones(1, dtype=self._theta.dtype)
        return self._theta_start[self._idx].clone()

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
        if self.adapts_optics:
            raise ValueError("DualUKF.reset_weights: this filter estimates the optical factor, not weights; "
                             "use reset_parameters")
        self._theta = theta.detach().clone().to(self.wf.x.dtype)
        self.wf.x = self._theta[self._idx].clone()
        self.wf.P = self.config.p_ww0 * torch.eye(self.wf.x.numel(), dtype=self.wf.x.dtype)
        with torch.no_grad():
            self.model.theta.copy_(self._theta)

    def reset_parameters(self, keep: float = 0.0) -> None:
        """Restart the parameter filter part of the way back to its start (the weights the
        filter was built with, or η = 1), keeping the share ``keep`` of what it has learnt
        since, with its initial covariance Pww(0)."""
        start = self._parameters_start()
        learnt = self.wf.x - start
        if self.adapts_optics:
            self.wf.x = start + keep * learnt
            self.wf.P = self.config.p_ww0 * torch.eye(1, dtype=self.wf.x.dtype)
            return
        self.reset_weights(self._full(start + keep * learnt))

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
        u_phys = torch.as_tensor(u, dtype=dtype).reshape(-1)
        u_s = m.scale_u(u_phys * self.input_gains if self.adapts_optics else u_phys)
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
        adapting = not self.frozen and not self.held and not missing and not settling
        if adapting:
            self.wf.P = self._forget(self.wf.P)
            if self.adapts_optics:
                self.wf.update(y_s, redraw=True, x=x_prev, u=u_phys)
                self.wf.x = self.wf.x.clamp(*OPTICS_FACTOR_BOUNDS)
            else:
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
        """Outputs (H, Ny), physical, of a free run from x̂(k|k) over inputs u(k..k+H−1)
        (physical; times g(η̂) where the filter estimates the optical factor)."""
        m = self.model
        u_s = m.scale_u(torch.as_tensor(u_future, dtype=m.theta.dtype) * self.input_gains)
        x = self.xf.x
        out = []
        with torch.no_grad():
            for k in range(u_s.shape[0]):
                x = step_flat(x, u_s[k], self._theta, m.config)
                out.append(output_flat(x, self._theta, m.config))
        return m.unscale_y(torch.stack(out))


def _checked_sun_inputs(sun_inputs: Sequence[int], n_inputs: int, adapted: str) -> tuple[int, ...]:
    """The irradiance-proportional input positions, checked (needed for ``optics``)."""
    out = tuple(int(i) for i in sun_inputs)
    if any(not 0 <= i < n_inputs for i in out) or len(set(out)) != len(out):
        raise ConfigError(f"DualUKF: sun_inputs must be distinct input positions in 0..{n_inputs - 1}, got {list(out)}")
    if adapted == "optics" and not out:
        raise ConfigError("DualUKF: adapted = 'optics' needs the positions of the model's irradiance-proportional "
                          "inputs (sun_inputs); the model has none named")
    return out


def _adapted_indices(config, adapted: str) -> Tensor:
    """Positions in the flat weight vector of the matrices ``adapted`` names (none for ``optics``)."""
    if adapted not in ADAPTED_WEIGHTS:
        return torch.zeros(0, dtype=torch.long)
    names = ADAPTED_WEIGHTS[adapted]
    idx, i = [], 0
    for name, (r, c) in config.shapes().items():
        if names is None or name in names:
            idx.extend(range(i, i + r * c))
        i += r * c
    return torch.tensor(idx, dtype=torch.long)
