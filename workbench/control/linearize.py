"""Local affine model of the adapted NSSNN for the MPC (paper eq. 1).

At the current estimate (x0, u0) the model x(k+1) = f(x, u), y = W_C x is replaced by

    x(k+1) = Φ x(k) + Γ u(k) + η,      y(k) = Ξ x(k) + ξ

with Φ = ∂f/∂x = W_A + W_D diag(1 − tanh²(z)) W_E and Γ = ∂f/∂u = W_B [+ W_D diag(1 −
tanh²(z)) W_F with the input inside the tanh], z = W_E x0 [+ W_F u0], and
η = f(x0, u0) − Φ x0 − Γ u0, so the affine model is exact at the linearisation point.

The MPC decides one input (the flow, :attr:`LinearModel` ``B``) in *physical* units; the
other model inputs (measured disturbances) are held at their current values and folded
into the offset. Physical scaling is absorbed: B = Γ[:, j]/σ_u[j], Ξ = σ_y·W_C, ξ = μ_y.
Inputs that are functions of the flow (irradiance/flow, a physics feature) enter B by the
chain rule. A volume-step model (``NSSNNConfig.volume_input``) has its own Φ and Γ
(:func:`jacobians`).

Examples
--------
>>> import torch
>>> from workbench.model.nssnn import NSSNN, NSSNNConfig
>>> model = NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64, seed=0)
>>> lin = linearize(model, torch.zeros(2, dtype=torch.float64), torch.zeros(1, dtype=torch.float64))
>>> lin.A.shape, lin.B.shape
((2, 2), (2,))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from workbench.model.nssnn import NSSNN, NSSNNConfig, volume_fraction, weight_matrix

__all__ = ["LinearModel", "jacobians", "linearize", "linearize_many"]


@dataclass(frozen=True)
class LinearModel:
    """x⁺ = A x + B u + c,  y = C x + e, with u the manipulated input in physical units.

    Attributes
    ----------
    A : (n, n) Φ.
    B : (n,) Γ column of the manipulated input, per physical unit of it.
    c : (n,) offset: η plus the held disturbances' and the input scaling's contributions.
    C : (n,) Ξ = σ_y·W_C (single output), physical output per state unit.
    e : float, output offset μ_y.
    Phi, Gamma : Φ and Γ of the scaled model (all inputs), for reference.
    """

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    C: np.ndarray
    e: float
    Phi: np.ndarray
    Gamma: np.ndarray


def jacobians(model: NSSNN, x0: torch.Tensor, u0_scaled: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Φ = ∂f/∂x and Γ = ∂f/∂u (scaled units) in closed form at (x0, u0).

    For a volume step x⁺ = x + s(u)(f(x, u) − x) (``NSSNNConfig.volume_input`` j):
    Φ = (1 − s)I + sΦ_f and Γ = sΓ_f + (f − x) ∂s/∂u, with ∂s/∂u_j = c1 (``volume_scale``)
    inside the clamp 0 < s < 1 and 0 outside it.
    """
    phi, gamma, _ = _jacobians_and_step(model, x0, u0_scaled)
    return phi, gamma


def _jacobians_and_step(model: NSSNN, x0: torch.Tensor,
                        u0_scaled: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Φ, Γ (:func:`jacobians`) and f(x0, u0), from one unpacking of the weights."""
    w = {k: v.detach() for k, v in model.weights().items()}
    z = w["W_E"] @ x0
    if model.config.input_in_tanh:
        z = z + w["W_F"] @ u0_scaled
    h = torch.tanh(z)
    slope = 1.0 - h**2
    phi = w["W_A"] + (w["W_D"] * slope) @ w["W_E"]
    gamma = w["W_B"].clone()
    if model.config.input_in_tanh:
        gamma = gamma + (w["W_D"] * slope) @ w["W_F"]
    f0 = w["W_D"] @ h + w["W_A"] @ x0 + w["W_B"] @ u0_scaled  # eq. (7)'s f
    j = model.config.volume_input
    if j is None:
        return phi, gamma, f0
    s = volume_fraction(u0_scaled, model.config)
    step = x0 + s * (f0 - x0)
    s = float(s)
    phi = (1.0 - s) * torch.eye(len(x0), dtype=phi.dtype) + s * phi
    gamma = s * gamma
    if 0.0 < s < 1.0:
        gamma[:, j] += model.config.volume_scale[1] * (f0 - x0)
    return phi, gamma, step


@torch.inference_mode()
def linearize(
    model: NSSNN,
    x0: torch.Tensor,
    u0_phys: torch.Tensor,
    manipulated: int = 0,
    flow_gradient: np.ndarray | None = None,
    flow: float | None = None,
) -> LinearModel:
    """The affine model around the scaled state ``x0`` and the physical inputs ``u0_phys``.

    Parameters
    ----------
    model : NSSNN (one output).
    x0 : (n,) scaled hyperstate estimate.
    u0_phys : (Nu,) current physical inputs (flow and held disturbances).
    manipulated : int
        Index of the manipulated input among the model's inputs (when it enters plainly).
    flow_gradient, flow : (Nu,) array and float, optional
        When inputs are functions of the flow (e.g. irradiance/flow): ∂inputs/∂flow at the
        current flow ``flow``. Then B = Γ·diag(1/σ_u)·∂inputs/∂flow (chain rule).
    """
    if model.config.n_outputs != 1:
        raise ValueError(f"the MPC needs a single-output model, got {model.config.n_outputs} outputs")
    x0 = torch.as_tensor(x0, dtype=torch.float64).reshape(-1)
    u0 = torch.as_tensor(u0_phys, dtype=torch.float64).reshape(-1)
    u0_s = model.scale_u(u0).detach()
    phi, gamma, f0 = _jacobians_and_step(model, x0, u0_s)  # in inference mode: no autograd bookkeeping
    if flow_gradient is None:
        grad = torch.zeros_like(u0)
        grad[manipulated] = 1.0
        flow = float(u0[manipulated])
    else:
        grad = torch.as_tensor(flow_gradient, dtype=torch.float64)
        if flow is None:
            raise ValueError("linearize: flow is needed with flow_gradient")
    B = gamma @ (grad / model.u_std.detach())
    c = f0 - phi @ x0 - B * flow
    C = float(model.y_std[0]) * weight_matrix(model.theta.detach(), model.config, "W_C")[0]
    return LinearModel(
        A=phi.numpy().copy(), B=B.numpy().copy(), c=c.numpy().copy(), C=C.numpy().copy(),
        e=float(model.y_mean[0]), Phi=phi.numpy().copy(), Gamma=gamma.numpy().copy(),
    )


@torch.inference_mode()
def linearize_many(models: list[NSSNN], x0: torch.Tensor, u0_phys: np.ndarray, flow_gradient: np.ndarray,
                   flow: np.ndarray) -> list[LinearModel]:
    """:func:`linearize` of B models of one layout and scaling (each with its own weights) at
    once, with the flow entering through ``flow_gradient``: every operation acts on all B.

    Parameters
    ----------
    models : list of NSSNN
        One output each; one checkpoint's layout and scaling (their weights may differ).
    x0 : (B, n) scaled hyperstates.
    u0_phys : (B, Nu) physical inputs.
    flow_gradient : (B, Nu) ∂inputs/∂flow at ``flow`` (see :func:`linearize`).
    flow : (B,) current flows.

    Examples
    --------
    >>> from workbench.model.nssnn import NSSNN, NSSNNConfig
    >>> ms = [NSSNN(NSSNNConfig(n_inputs=2), dtype=torch.float64, seed=s) for s in (0, 1)]
    >>> x0, u0, grad = torch.zeros(2, 2, dtype=torch.float64), np.full((2, 2), 0.5), np.array([[1.0, 0.0]] * 2)
    >>> both = linearize_many(ms, x0, u0, grad, np.full(2, 0.5))
    >>> one = linearize(ms[1], x0[1], torch.as_tensor(u0[1]), flow_gradient=grad[1], flow=0.5)
    >>> bool(np.allclose(both[1].B, one.B, rtol=0, atol=1e-12))
    True
    """
    m0 = models[0]
    if m0.config.n_outputs != 1:
        raise ValueError(f"the MPC needs a single-output model, got {m0.config.n_outputs} outputs")
    theta = torch.stack([m.theta.detach() for m in models])
    u_std = m0.u_std.detach()
    u0_s = (torch.as_tensor(u0_phys, dtype=torch.float64) - m0.u_mean.detach()) / u_std
    x0 = torch.as_tensor(x0, dtype=torch.float64)
    phi, gamma, f0 = _jacobians_and_step_many(theta, x0, u0_s, m0.config)
    B = (gamma @ (torch.as_tensor(flow_gradient, dtype=torch.float64) / u_std).unsqueeze(-1)).squeeze(-1)
    c = f0 - (phi @ x0.unsqueeze(-1)).squeeze(-1) - B * torch.as_tensor(flow, dtype=torch.float64).unsqueeze(-1)
    C = float(m0.y_std[0]) * weight_matrix(theta, m0.config, "W_C")[:, 0]
    e = float(m0.y_mean[0])
    phi_np, gamma_np, B_np, c_np, C_np = (t.numpy() for t in (phi, gamma, B, c, C))
    return [LinearModel(A=phi_np[i].copy(), B=B_np[i].copy(), c=c_np[i].copy(), C=C_np[i].copy(), e=e,
                        Phi=phi_np[i].copy(), Gamma=gamma_np[i].copy()) for i in range(len(models))]


def _jacobians_and_step_many(theta: torch.Tensor, x0: torch.Tensor, u0_s: torch.Tensor,
                             config: NSSNNConfig) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`_jacobians_and_step` of B cases: weights (B, n_weights), states (B, n), scaled
    inputs (B, Nu); Φ (B, n, n), Γ (B, n, Nu), f (B, n)."""
    w = {name: weight_matrix(theta, config, name) for name in config.shapes()}
    z = (w["W_E"] @ x0.unsqueeze(-1)).squeeze(-1)
    if config.input_in_tanh:
        z = z + (w["W_F"] @ u0_s.unsqueeze(-1)).squeeze(-1)
    h = torch.tanh(z)
    wd_slope = w["W_D"] * (1.0 - h**2).unsqueeze(-2)
    phi = w["W_A"] + wd_slope @ w["W_E"]
    gamma = w["W_B"].clone()
    if config.input_in_tanh:
        gamma = gamma + wd_slope @ w["W_F"]
    f0 = ((w["W_D"] @ h.unsqueeze(-1)) + (w["W_A"] @ x0.unsqueeze(-1)) + (w["W_B"] @ u0_s.unsqueeze(-1))).squeeze(-1)
    j = config.volume_input
    if j is None:
        return phi, gamma, f0
    s = volume_fraction(u0_s, config)  # (B, 1)
    step = x0 + s * (f0 - x0)
    n = x0.shape[-1]
    phi = (1.0 - s).unsqueeze(-1) * torch.eye(n, dtype=phi.dtype) + s.unsqueeze(-1) * phi
    gamma = s.unsqueeze(-1) * gamma
    inside = ((s > 0.0) & (s < 1.0)).to(gamma.dtype)  # ∂s/∂u_j = c1 inside the clamp, 0 outside
    gamma[..., j] += inside * config.volume_scale[1] * (f0 - x0)
    return phi, gamma, step
