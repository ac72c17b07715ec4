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

import numpy as np
import torch
from torch import Tensor

__all__ = ["free_run", "FreeRun"]


def _numpy(t: Tensor | None) -> np.ndarray | None:
    return None if t is None else t.detach().numpy()


def _time_major(a: np.ndarray | None) -> np.ndarray | None:
    """(B, T, …) as a contiguous (T, B, …) array: each sample's rows side by side in memory."""
    return None if a is None else np.ascontiguousarray(a.transpose(1, 0, 2))


def _batch_major(a: np.ndarray) -> Tensor:
    """(T, B, …) back to a contiguous (B, T, …) tensor."""
    return torch.from_numpy(np.ascontiguousarray(a.transpose(1, 0, 2)))


def _forward_numpy(x0: Tensor, u: Tensor, s: Tensor | None, A: Tensor, B: Tensor, D: Tensor, E: Tensor,
                   F: Tensor | None) -> tuple[Tensor, Tensor]:
    """The forward recursion in numpy (CPU tensors): states (B, T, N) and tanh outputs (B, T, Nh)."""
    ut = _time_major(_numpy(u))
    drives = ut @ _numpy(B).T  # u_k W_Bᵀ of every sample, formed at once
    bias = ut @ _numpy(F).T if F is not None else None
    fractions = _time_major(_numpy(s))
    a_t, d_t, e_t = (np.ascontiguousarray(_numpy(m).T) for m in (A, D, E))
    n_samples, n_windows = ut.shape[:2]
    xs = np.empty((n_samples + 1, n_windows, a_t.shape[0]), dtype=ut.dtype)
    hs = np.empty((n_samples, n_windows, e_t.shape[1]), dtype=ut.dtype)
    f, tmp = np.empty_like(xs[0]), np.empty_like(xs[0])
    xs[0] = _numpy(x0)
    for k in range(n_samples):
        x, h = xs[k], hs[k]
        np.matmul(x, e_t, out=h)
        if bias is not None:
            h += bias[k]
        np.tanh(h, out=h)
        np.matmul(x, a_t, out=f)
        f += drives[k]
        f += np.matmul(h, d_t, out=tmp)
        if fractions is None:
            xs[k + 1] = f
        else:  # x + s (f − x)
            np.subtract(f, x, out=tmp)
            tmp *= fractions[k]
            np.add(x, tmp, out=xs[k + 1])
    return _batch_major(xs[:-1]), _batch_major(hs)


def _backward_numpy(grad_y: Tensor, hs: Tensor, s: Tensor | None, A: Tensor, C: Tensor, D: Tensor,
                    E: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The adjoint recursion in numpy (CPU tensors): g_0 (B, N), gf (B, T, N), gpre (B, T, Nh)."""
    from_output = _time_major(_numpy(grad_y)) @ _numpy(C)
    h = _time_major(_numpy(hs))
    slope = 1.0 - h * h
    fractions = _time_major(_numpy(s))
    keep = 1.0 - fractions if fractions is not None else None
    a, d, e = _numpy(A), _numpy(D), _numpy(E)
    n_samples, n_windows, n_states = from_output.shape
    gfs, gpres = np.empty_like(from_output), np.empty_like(h)
    g, g_next, tmp = (np.zeros((n_windows, n_states), dtype=from_output.dtype) for _ in range(3))
    for k in range(n_samples - 1, -1, -1):
        gf, gpre = gfs[k], gpres[k]
        if fractions is None:
            gf[...] = g
        else:
            np.multiply(fractions[k], g, out=gf)
        np.matmul(gf, d, out=gpre)
        gpre *= slope[k]
        if keep is None:
            g_next[...] = from_output[k]
        else:
            np.multiply(keep[k], g, out=g_next)
            g_next += from_output[k]
        g_next += np.matmul(gf, a, out=tmp)
        g_next += np.matmul(gpre, e, out=tmp)
        g, g_next = g_next, g
    return torch.from_numpy(g.copy()), _batch_major(gfs), _batch_major(gpres)


class FreeRun(torch.autograd.Function):
    """Free run of eq. (7) (optionally its volume step) with the adjoint gradient.

    ``apply(x0, u, s, A, B, C, D, E, F)``: x0 (B, N) initial hyperstates, u (B, T, Nu) scaled
    inputs, s (B, T, 1) step fractions or None (eq. 7's fixed step), the weight matrices
    (F None without input in the tanh). Returns the scaled outputs (B, T, Ny).

    On the CPU both recursions run in numpy, whose operations on arrays this small cost a
    third to half of torch's (the recursion is a few tiny products per sample, so their fixed
    cost is all); elsewhere (a GPU) in torch. The two agree to rounding (tested).
    """

    @staticmethod
    def forward(ctx, x0: Tensor, u: Tensor, s: Tensor | None, A: Tensor, B: Tensor, C: Tensor, D: Tensor,
                E: Tensor, F: Tensor | None) -> Tensor:
        if u.device.type == "cpu":
            states, hs = _forward_numpy(x0, u, s, A, B, D, E, F)
        else:
            states, hs = _forward_torch(x0, u, s, A, B, D, E, F)
        ctx.save_for_backward(states, hs, u, s, A, C, D, E, F)
        return states @ C.T

    @staticmethod
    def backward(ctx, grad_y: Tensor):  # type: ignore[override]
        states, hs, u, s, A, C, D, E, F = ctx.saved_tensors
        if states.device.type == "cpu":
            g, gf, gpre = _backward_numpy(grad_y, hs, s, A, C, D, E)
        else:
            g, gf, gpre = _backward_torch(grad_y, states, hs, s, A, C, D, E)
        n_states = states.shape[-1]
        gf_all = gf.reshape(-1, n_states)
        gpre_all = gpre.reshape(-1, E.shape[0])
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


def _forward_torch(x0: Tensor, u: Tensor, s: Tensor | None, A: Tensor, B: Tensor, D: Tensor, E: Tensor,
                   F: Tensor | None) -> tuple[Tensor, Tensor]:
    """The forward recursion in torch (any device): states (B, T, N) and tanh outputs (B, T, Nh)."""
    drives = (u @ B.T).unbind(1)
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
    return torch.stack(xs[:-1], dim=1), torch.stack(hs, dim=1)


def _backward_torch(grad_y: Tensor, states: Tensor, hs: Tensor, s: Tensor | None, A: Tensor, C: Tensor, D: Tensor,
                    E: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The adjoint recursion in torch (any device): g_0 (B, N), gf (B, T, N), gpre (B, T, Nh)."""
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
    return g, torch.stack(gfs[::-1], dim=1), torch.stack(gpres[::-1], dim=1)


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
