"""The free run of eq. (7) over many windows at once, with its backprop-through-time by hand.

Training and evaluation run the model free over windows of hundreds of samples with a
hyperstate of two or three: each step is a handful of tiny matrix products, and autograd's
bookkeeping of them (a graph node per operation and sample) costs far more than the
arithmetic. :class:`FreeRun` computes the same free run with the input terms of all samples
formed at once before the recursion, and its gradient by the adjoint recursion of the
model written out (one backward sweep over the samples, the weight gradients summed over
all samples and windows by one matrix product each afterwards).

Forward, per sample k (row vectors, batch of windows B)::

    h_k  = tanh(x_k W_Eᵀ + u_k W_Fᵀ)
    f_k  = u_k W_Bᵀ + x_k W_Aᵀ + h_k W_Dᵀ
    x_k+1 = x_k + s_k (f_k − x_k)            (s_k = 1 without the volume step)
    y_k  = x_k W_Cᵀ

Backward, with g_k = ∂L/∂x_k and g_T = 0::

    gf_k   = s_k g_k+1                      gpre_k = (gf_k W_D) ⊙ (1 − h_k²)
    g_k    = (∂L/∂y_k) W_C + (1 − s_k) g_k+1 + gf_k W_A + gpre_k W_E
    ∂L/∂W_A = Σ gf_kᵀ x_k,  ∂L/∂W_B = Σ gf_kᵀ u_k,  ∂L/∂W_D = Σ gf_kᵀ h_k,
    ∂L/∂W_E = Σ gpre_kᵀ x_k, ∂L/∂W_F = Σ gpre_kᵀ u_k, ∂L/∂W_C = Σ (∂L/∂y_k)ᵀ x_k.

The inputs are data: no gradient flows to them.

Examples
--------
>>> import torch
>>> w = {"W_A": 0.5 * torch.eye(1, dtype=torch.float64), "W_B": torch.ones(1, 1, dtype=torch.float64),
...      "W_C": torch.ones(1, 1, dtype=torch.float64), "W_D": torch.zeros(1, 1, dtype=torch.float64),
...      "W_E": torch.zeros(1, 1, dtype=torch.float64)}
>>> u = torch.ones(1, 3, 1, dtype=torch.float64)  # x(k+1) = 0.5 x(k) + 1 from x(0) = 0
>>> free_run(torch.zeros(1, 1, dtype=torch.float64), u, w)[0, :, 0].tolist()
[0.0, 1.0, 1.5]
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["free_run", "FreeRun"]


class FreeRun(torch.autograd.Function):
    """Free run of eq. (7) (optionally its volume step) with the adjoint gradient.

    ``apply(x0, u, s, A, B, C, D, E, F)``: x0 (B, N) initial hyperstates, u (B, T, Nu) scaled
    inputs, s (B, T, 1) step fractions or None (eq. 7's fixed step), the weight matrices
    (F None without input in the tanh). Returns the scaled outputs (B, T, Ny).
    """

    @staticmethod
    def forward(ctx, x0: Tensor, u: Tensor, s: Tensor | None, A: Tensor, B: Tensor, C: Tensor, D: Tensor,
                E: Tensor, F: Tensor | None) -> Tensor:
        drives = (u @ B.T).unbind(1)  # u_k W_Bᵀ of every sample, formed at once
        bias_tanh = (u @ F.T).unbind(1) if F is not None else None
        fractions = s.unbind(1) if s is not None else None
        a_t, d_t, e_t = A.T, D.T, E.T
        xs, hs = [x0], []
        x = x0
        for k in range(u.shape[1]):
            h = torch.tanh(x @ e_t if bias_tanh is None else torch.addmm(bias_tanh[k], x, e_t))
            f = torch.addmm(torch.addmm(drives[k], x, a_t), h, d_t)
            x = f if fractions is None else torch.lerp(x, f, fractions[k])
            xs.append(x)
            hs.append(h)
        states = torch.stack(xs[:-1], dim=1)
        ctx.save_for_backward(states, torch.stack(hs, dim=1), u, s, A, C, D, E, F)
        return states @ C.T

    @staticmethod
    def backward(ctx, grad_y: Tensor):  # type: ignore[override]
        states, hs, u, s, A, C, D, E, F = ctx.saved_tensors
        n_windows, n_samples, n_states = states.shape
        from_output = (grad_y @ C).unbind(1)
        slope = (1.0 - hs * hs).unbind(1)
        fractions = s.unbind(1) if s is not None else None
        g = torch.zeros(n_windows, n_states, dtype=states.dtype, device=states.device)
        gfs, gpres = [], []
        keep = (1.0 - s).unbind(1) if s is not None else None
        for k in range(n_samples - 1, -1, -1):
            gf = g if fractions is None else fractions[k] * g
            gpre = (gf @ D) * slope[k]
            base = from_output[k] if keep is None else torch.addcmul(from_output[k], keep[k], g)
            g = torch.addmm(torch.addmm(base, gf, A), gpre, E)
            gfs.append(gf)
            gpres.append(gpre)
        gf_all = torch.stack(gfs[::-1], dim=1).reshape(-1, n_states)
        gpre_all = torch.stack(gpres[::-1], dim=1).reshape(-1, E.shape[0])
        x_all = states.reshape(-1, n_states)
        u_all = u.reshape(-1, u.shape[-1])
        need = ctx.needs_input_grad
        grad_a = gf_all.T @ x_all if need[3] else None
        grad_b = gf_all.T @ u_all if need[4] else None
        grad_c = grad_y.reshape(-1, grad_y.shape[-1]).T @ x_all if need[5] else None
        grad_d = gf_all.T @ hs.reshape(-1, hs.shape[-1]) if need[6] else None
        grad_e = gpre_all.T @ x_all if need[7] else None
        grad_f = gpre_all.T @ u_all if F is not None and need[8] else None
        return g, None, None, grad_a, grad_b, grad_c, grad_d, grad_e, grad_f


def free_run(x0: Tensor, u: Tensor, weights: dict[str, Tensor], step_fraction: Tensor | None = None) -> Tensor:
    """Scaled outputs (B, T, Ny) of the model of ``weights`` run free from ``x0`` (B, N)
    over the scaled inputs ``u`` (B, T, Nu), y[:, k] = W_C x(k).

    Parameters
    ----------
    x0 : (B, N) initial hyperstates.
    u : (B, T, Nu) scaled inputs (data: no gradient flows to them).
    weights : W_A, W_B, W_C, W_D, W_E [, W_F] as matrices (eq. 7).
    step_fraction : (B, T, 1), optional
        The volume step's fraction s(k) of every sample (None = eq. 7's fixed step).

    Examples
    --------
    >>> import torch
    >>> w = {n: torch.zeros(1, 1, dtype=torch.float64) for n in ("W_A", "W_B", "W_D", "W_E")}
    >>> w["W_C"] = torch.ones(1, 1, dtype=torch.float64)
    >>> free_run(torch.ones(2, 1, dtype=torch.float64), torch.zeros(2, 2, 1, dtype=torch.float64), w).shape
    torch.Size([2, 2, 1])
    """
    if u.requires_grad or (step_fraction is not None and step_fraction.requires_grad):
        raise ValueError("free_run: the inputs are data; they must not require a gradient")
    return FreeRun.apply(x0, u, step_fraction, weights["W_A"], weights["W_B"], weights["W_C"], weights["W_D"],
                         weights["W_E"], weights.get("W_F"))
