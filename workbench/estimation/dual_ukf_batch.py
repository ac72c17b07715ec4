"""The dual UKF of many runs at once: :meth:`DualUKF.step <workbench.estimation.dual_ukf.DualUKF.step>` batched over filters.

A campaign steps one adaptive controller per field of a batched plant. One filter's sample
is a few dozen tensor operations on a hyperstate of two and a few dozen weights, and the
interpreter's overhead is nearly all its cost; :func:`step_many` stacks the states,
covariances and weight sigma points of B filters and runs each operation once for all of
them, then hands every filter back its own state. It is the same arithmetic as the filter's
own ``step`` (paper eqs. 8–11, in the order that method documents), case by case: the
batched products and factorisations give each case what they give it alone (on the
workbench's CPU build, bit for bit; the tests hold them to 1e-9), so a filter's estimates
do not depend on the batch it is stepped in.

It reads and writes the filters' own state (their private attributes): it is the batched
form of their ``step``, kept beside it in this package.
"""

from __future__ import annotations

import torch
from torch import Tensor

from workbench.errors import ConfigError, DataError
from workbench.estimation.dual_ukf import DualEstimate, DualUKF
from workbench.estimation.dual_ukf_config import OPTICS_FACTOR_BOUNDS
from workbench.estimation.sigma_points import cross_covariance, symmetrize, unscented_transform
from workbench.model.nssnn import output_flat, step_flat
from workbench.model.stability import project_flat

__all__ = ["step_many"]


def _require_alike(filters: list[DualUKF]) -> None:
    """The filters of one batched step share their settings, model layout and scaling."""
    key = filters[0].batch_key
    for i, f in enumerate(filters[1:], start=1):
        if f.batch_key != key:
            raise ConfigError(f"step_many: filter {i} differs from filter 0 in its settings, model layout or "
                              "scaling; only filters of one checkpoint and one DualUKFConfig step together")


@torch.inference_mode()
def step_many(filters: list[DualUKF], y: Tensor, u: Tensor) -> list[DualEstimate]:
    """:meth:`DualUKF.step` of B filters at once: the same estimates, one batched sample.

    Every tensor operation of the sample acts on all B filters (their states, covariances
    and weight sigma points stacked), so its cost is paid once per sample instead of once
    per filter; each filter's state afterwards is the one its own ``step`` would leave,
    and does not depend on the others. Each filter keeps its own freezing, settling, counters and jitter repairs. The
    filters must share their :class:`DualUKFConfig`, model layout and scaling (one
    checkpoint).

    Parameters
    ----------
    filters : list of DualUKF
        Initialised filters (:meth:`DualUKF.initialise`).
    y : (B, Ny) measurements y(k), physical units (NaN: missing, no update).
    u : (B, Nu) inputs u(k−1), physical units.

    Examples
    --------
    >>> from workbench.model.nssnn import NSSNN, NSSNNConfig
    >>> from workbench.estimation.dual_ukf import preset
    >>> fs = [DualUKF(NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64, seed=0), preset("paper-5.1")) for _ in range(2)]
    >>> for f in fs:
    ...     f.initialise(torch.tensor([250.0]))
    >>> est = step_many(fs, torch.tensor([[250.5], [float("nan")]]), torch.tensor([[0.6], [0.6]]))
    >>> [e.skipped for e in est], [e.adapting for e in est]
    ([False, True], [True, False])
    """
    if not filters:
        raise ValueError("step_many needs at least one filter")
    _require_alike(filters)
    first = filters[0]
    m, c = first.model, first.config
    mc = m.config
    dtype = m.theta.dtype
    b = len(filters)
    u_phys = torch.as_tensor(u, dtype=dtype).reshape(b, -1)
    u_s = _scaled_inputs(filters, u_phys)
    y_phys = torch.as_tensor(y, dtype=dtype).reshape(b, -1)
    y_s = m.scale_y(y_phys)
    missing = torch.isnan(y_s).any(dim=1)
    theta_prev = torch.stack([f._theta for f in filters])
    x_prev = torch.stack([f.xf.x for f in filters])

    # state filter, time update (UnscentedKalmanFilter.predict of each)
    xpts = first.xf.points
    sigmas = xpts.sigma_points_batch(x_prev, torch.stack([f.xf.P for f in filters]), [f.xf.points.sqrt for f in filters])
    sigmas_f = step_flat(sigmas, u_s.unsqueeze(-2), theta_prev.unsqueeze(-2), mc)
    x_prior, P_prior = unscented_transform(sigmas_f, xpts.Wm, xpts.Wc, torch.stack([f.xf.Q for f in filters]))
    sigmas_f = xpts.sigma_points_batch(x_prior, P_prior, [f.xf.points.sqrt for f in filters])
    y_pred_s = output_flat(x_prior, theta_prev, mc)

    settling = torch.tensor([f._since_initialise < c.settle_samples for f in filters])
    frozen = torch.tensor([f.frozen or f.held for f in filters])
    adapting = ~frozen & ~missing & ~settling
    for f in filters:
        f._since_initialise += 1
    theta_new = _adapt(filters, adapting, y_s, x_prev, u_phys, u_s, theta_prev)

    # state filter, measurement update with the weights of k−1 (UnscentedKalmanFilter.update)
    sigmas_h = output_flat(sigmas_f, theta_prev.unsqueeze(-2), mc)
    zp, S = unscented_transform(sigmas_h, xpts.Wm, xpts.Wc, torch.stack([f.xf.R for f in filters]))
    Pxz = cross_covariance(sigmas_f, x_prior, sigmas_h, zp, xpts.Wc)
    innov = y_s - zp
    K, nis = _gain(Pxz, S, innov)
    gated = ~missing & (nis > c.gate)
    rejected = gated & torch.tensor([f.xf.reject_gated for f in filters])  # each state filter's own flag
    use = ~missing & ~rejected
    x_post = torch.where(use[:, None], x_prior + (K @ innov.unsqueeze(-1)).squeeze(-1), x_prior)
    P_post = torch.where(use[:, None, None], symmetrize(P_prior - K @ S @ K.transpose(-1, -2)), P_prior)
    y_filt = m.unscale_y(output_flat(x_post, theta_new, mc))
    y_pred = m.unscale_y(y_pred_s)
    innovation = m.y_std * innov

    return _hand_back(filters, sigmas_f, x_prior, P_prior, x_post, P_post, S, K, innov, nis, gated, missing,
                      y_pred, y_filt, innovation, adapting)


def _adapt(filters: list[DualUKF], adapting: Tensor, y_s: Tensor, x_prev: Tensor, u_phys: Tensor, u_s: Tensor,
           theta_prev: Tensor) -> Tensor:
    """The parameter filters' updates of the filters that adapt this sample; every filter's
    weights (B, n_weights) afterwards (those of k−1 where η moves instead, or none adapts)."""
    if not bool(adapting.any()):
        return theta_prev
    rows = torch.nonzero(adapting).flatten()
    group = [filters[i] for i in rows.tolist()]
    if filters[0].adapts_optics:  # the weights stay; η moves
        _update_optics_many(group, y_s[rows], x_prev[rows], u_phys[rows], theta_prev[rows])
        return theta_prev
    theta_new = theta_prev.clone()
    theta_new[rows] = _update_weights_many(group, y_s[rows], x_prev[rows], u_s[rows], theta_prev[rows])
    return theta_new


def _scaled_inputs(filters: list[DualUKF], u_phys: Tensor) -> Tensor:
    """The physical inputs (B, Nu), times each filter's g(η̂) when it estimates the optical
    factor, in the model's scaled units; a clear error if one is not finite."""
    f = filters[0]
    u_s = f.model.scale_u(u_phys * torch.stack([g.input_gains for g in filters]) if f.adapts_optics else u_phys)
    finite = torch.isfinite(u_s).all(dim=1)
    if not bool(finite.all()):
        bad = int(torch.nonzero(~finite)[0, 0])
        raise DataError(f"DualUKF.step: input u must be finite, got {u_phys[bad].tolist()} "
                        f"(filter {bad} of the batch)")
    return u_s


def _gain(Pxz: Tensor, S: Tensor, innov: Tensor) -> tuple[Tensor, Tensor]:
    """Kalman gains Pxz S⁻¹ (B, n, Ny) and normalised innovations squared (B,), as
    :meth:`UnscentedKalmanFilter.update <workbench.estimation.ukf.UnscentedKalmanFilter.update>`
    forms them (a division for a scalar output)."""
    if S.shape[-1] == 1:
        return Pxz / S, innov[:, 0] * innov[:, 0] / S[:, 0, 0]
    K = torch.linalg.solve(S, Pxz.transpose(-1, -2)).transpose(-1, -2)
    return K, (innov * torch.linalg.solve(S, innov.unsqueeze(-1)).squeeze(-1)).sum(-1)


def _hand_back(filters: list[DualUKF], sigmas_f: Tensor, x_prior: Tensor, P_prior: Tensor, x_post: Tensor,
               P_post: Tensor, S: Tensor, K: Tensor, innov: Tensor, nis: Tensor, gated: Tensor, missing: Tensor,
               y_pred: Tensor, y_filt: Tensor, innovation: Tensor, adapting: Tensor) -> list[DualEstimate]:
    """Each case of the batch back into its filter's state filter, as its own ``step``
    leaves it, and the estimates.

    Every batch tensor is split into its cases once (``unbind``: one call for all the
    views) and copied once where the filter keeps a copy, instead of once per filter.
    """
    sigmas_i, x_prior_i, P_prior_i = sigmas_f.unbind(0), x_prior.clone().unbind(0), P_prior.clone().unbind(0)
    x_i, P_i = x_post.unbind(0), P_post.unbind(0)
    x_post_i, P_post_i, x_est_i = x_post.clone().unbind(0), P_post.clone().unbind(0), x_post.clone().unbind(0)
    S_i, K_i, innov_i = S.unbind(0), K.unbind(0), innov.unbind(0)
    y_pred_i, y_filt_i, innovation_i = y_pred.unbind(0), y_filt.unbind(0), innovation.unbind(0)
    nan = torch.full_like(y_pred[0], float("nan"))
    estimates = []
    for i, (f, skipped, nis_i, gated_i, adapting_i) in enumerate(zip(filters, missing.tolist(), nis.tolist(),
                                                                    gated.tolist(), adapting.tolist())):
        xf = f.xf
        xf.sigmas_f = sigmas_i[i]
        xf.x_prior, xf.P_prior = x_prior_i[i], P_prior_i[i]
        xf.last_skipped = skipped
        if skipped:
            xf.skipped_updates += 1
        else:
            xf.S, xf.K, xf.y = S_i[i], K_i[i], innov_i[i]
            xf.nis = nis_i
            xf.last_gated = gated_i
            xf.gated += int(gated_i)
        xf.x, xf.P = x_i[i], P_i[i]
        xf.x_post, xf.P_post = x_post_i[i], P_post_i[i]
        f.steps += 1
        estimates.append(DualEstimate(
            x=x_est_i[i], y_pred=y_pred_i[i], y_filt=y_filt_i[i],
            innovation=innovation_i[i] if not skipped else nan.clone(),
            nis=xf.nis if not skipped else float("nan"), gated=bool(not skipped and xf.last_gated),
            skipped=skipped, adapting=adapting_i,
        ))
    return estimates


def _update_weights_many(filters: list[DualUKF], y_s: Tensor, x_prev: Tensor, u_s: Tensor,
                         theta_prev: Tensor) -> Tensor:
    """The weight filters' forgetting, measurement update and projection of
    :meth:`DualUKF.step`, for the A filters that adapt this sample (their measurements,
    states, inputs and weights (A, ·)); their new weights (A, n_weights), written back."""
    first = filters[0]
    c, mc = first.config, first.model.config
    wpts = first.wf.points
    P = _forgotten(filters)
    wx = torch.stack([f.wf.x for f in filters])
    sig = wpts.sigma_points_batch(wx, P, [f.wf.points.sqrt for f in filters])
    full = first._full(sig) if first._adapts_all else _full_many(theta_prev, first._idx, sig)
    sigmas_h = output_flat(step_flat(x_prev.unsqueeze(-2), u_s.unsqueeze(-2), full, mc), full, mc)
    wx_post = _parameter_update(filters, P, wx, sig, sigmas_h, y_s)
    theta = wx_post if first._adapts_all else _full_many(theta_prev, first._idx, wx_post.unsqueeze(-2)).squeeze(-2)
    projected = project_flat(theta, mc, c.bound, c.margin)
    changed = (projected != theta).any(dim=-1).tolist()
    thetas, adapted = projected.clone().unbind(0), projected[:, first._idx].unbind(0)
    for f, changed_i, theta_i, adapted_i in zip(filters, changed, thetas, adapted):
        f.projections += int(changed_i)
        f._theta = theta_i
        f.wf.x = adapted_i
        f.model.theta.data.copy_(theta_i)
    return projected


def _update_optics_many(filters: list[DualUKF], y_s: Tensor, x_prev: Tensor, u_phys: Tensor,
                        theta_prev: Tensor) -> None:
    """The η filters' forgetting and measurement update of :meth:`DualUKF.step` for the A
    filters that adapt this sample (their measurements, states, physical inputs and
    weights (A, ·)), η held in its bounds and written back."""
    first = filters[0]
    mc = first.model.config
    P = _forgotten(filters)
    wx = torch.stack([f.wf.x for f in filters])
    sig = first.wf.points.sigma_points_batch(wx, P, [f.wf.points.sqrt for f in filters])  # (A, 3, 1)
    u_s = first.model.scale_u(u_phys.unsqueeze(-2) * first._gains(sig))
    theta = theta_prev.unsqueeze(-2)
    sigmas_h = output_flat(step_flat(x_prev.unsqueeze(-2), u_s, theta, mc), theta, mc)
    eta = _parameter_update(filters, P, wx, sig, sigmas_h, y_s).clamp(*OPTICS_FACTOR_BOUNDS)
    for f, eta_i in zip(filters, eta.clone().unbind(0)):
        f.wf.x = eta_i


def _forgotten(filters: list[DualUKF]) -> Tensor:
    """The parameter filters' covariances (A, n, n) after forgetting, P/μ with its
    eigenvalues capped (:meth:`DualUKF._forget`, batched)."""
    c = filters[0].config
    P = torch.stack([f.wf.P for f in filters]) / c.mu
    cap = c.p_ww0 if c.p_ww_max is None else c.p_ww_max
    evals, evecs = torch.linalg.eigh(P)
    over = evals.amax(dim=-1) > cap
    if bool(over.any()):
        P = torch.where(over[:, None, None], (evecs * evals.clamp(max=cap).unsqueeze(-2)) @ evecs.transpose(-1, -2), P)
    return P


def _parameter_update(filters: list[DualUKF], P: Tensor, wx: Tensor, sig: Tensor, sigmas_h: Tensor,
                      y_s: Tensor) -> Tensor:
    """The parameter filters' measurement update
    (:meth:`UnscentedKalmanFilter.update <workbench.estimation.ukf.UnscentedKalmanFilter.update>`)
    from their sigma points ``sig`` and outputs ``sigmas_h``, written into each filter; the
    posterior means (A, n)."""
    wpts = filters[0].wf.points
    zp, S = unscented_transform(sigmas_h, wpts.Wm, wpts.Wc, torch.stack([f.wf.R for f in filters]))
    Pxz = cross_covariance(sig, wx, sigmas_h, zp, wpts.Wc)
    innov = y_s - zp
    K, nis = _gain(Pxz, S, innov)
    wx_post = wx + (K @ innov.unsqueeze(-1)).squeeze(-1)
    P_post = symmetrize(P - K @ S @ K.transpose(-1, -2))
    cases = zip(filters, sig.unbind(0), S.unbind(0), K.unbind(0), innov.unbind(0), nis.tolist(), P_post.unbind(0),
                wx_post.clone().unbind(0), P_post.clone().unbind(0))
    for f, sig_i, S_i, K_i, innov_i, nis_i, P_i, x_post_i, P_post_i in cases:
        wf = f.wf
        wf.sigmas_f = sig_i
        wf.S, wf.K, wf.y = S_i, K_i, innov_i
        wf.nis = nis_i
        wf.last_skipped = False
        wf.last_gated = wf.nis > wf.gate
        wf.gated += int(wf.last_gated)
        wf.P = P_i
        wf.x_post, wf.P_post = x_post_i, P_post_i
    return wx_post


def _full_many(theta: Tensor, idx: Tensor, adapted: Tensor) -> Tensor:
    """All weights (B, N, n_weights): each case's ``theta`` (B, n_weights) with its adapted
    ones (B, N, n_adapted) in place (:meth:`DualUKF._full`, batched)."""
    full = theta.unsqueeze(-2).expand(-1, adapted.shape[-2], -1).clone()
    full[..., idx] = adapted
    return full

