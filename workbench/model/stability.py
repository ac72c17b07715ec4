"""Stability bound of the neural state-space model and its projection (Cardoso et al.).

Paper bound:   ‖W_A‖₂ + max_ij |e_ij| · ‖W_D‖₂ < 1,   e_ij the entries of W_E.
Strict bound:  ‖W_A‖₂ + ‖W_D‖₂ · ‖W_E‖₂ < 1  — a contraction certificate: since
|tanh'| ≤ 1, the Jacobian of x ↦ f(x, u) is W_A + W_D diag(tanh') W_E, whose norm is at
most the left-hand side for every x and u (with or without an input inside the tanh).

Projection: when the bound b > 1 − margin, W_A and W_D are both multiplied by
s = (1 − margin)/b. Both bounds are linear in (W_A, W_D) jointly, so the projected model
sits exactly at 1 − margin; a model already inside is left unchanged.

Examples
--------
>>> import torch
>>> from workbench.model.nssnn import NSSNN, NSSNNConfig
>>> model = NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64, seed=0)
>>> with torch.no_grad():
...     _ = model.theta.mul_(10.0)  # far outside the bound
>>> _ = project(model)
>>> round(model_bound(model), 6), is_stable(model)
(0.99, True)
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

from workbench.errors import ConfigError
from workbench.model.nssnn import NSSNN, NSSNNConfig, weight_matrix

__all__ = ["DEFAULT_MARGIN", "stability_bound", "model_bound", "is_stable", "project", "project_flat"]

Bound = Literal["paper", "strict"]
DEFAULT_MARGIN = 0.01
#: Relative slack under which a model counts as already on the boundary (round-off of a
#: previous projection), so projecting twice changes nothing.
_TOLERANCE = 1e-12


def _spectral(m: Tensor) -> Tensor:
    """‖m‖₂ over the last two dimensions. With at most two rows or columns (the paper's
    hyperstate of two), the square root of the largest eigenvalue of the 1×1 or 2×2 Gram
    matrix in closed form: a few elementwise operations instead of an SVD, whose fixed cost
    dominates on matrices this small."""
    rows, cols = m.shape[-2:]
    if min(rows, cols) > 2:
        return torch.linalg.matrix_norm(m, ord=2)
    gram = m @ m.mT if rows <= cols else m.mT @ m
    if gram.shape[-1] == 1:
        return gram[..., 0, 0].sqrt()
    a, b, c = gram[..., 0, 0], gram[..., 0, 1], gram[..., 1, 1]
    return (0.5 * (a + c) + torch.hypot(0.5 * (a - c), b)).sqrt()


def stability_bound(w_a: Tensor, w_d: Tensor, w_e: Tensor, kind: Bound = "paper") -> Tensor:
    """Left-hand side of the bound (batched over leading dimensions)."""
    if kind == "paper":
        return _spectral(w_a) + w_e.abs().amax(dim=(-2, -1)) * _spectral(w_d)
    if kind == "strict":
        return _spectral(w_a) + _spectral(w_d) * _spectral(w_e)
    raise ConfigError(f"stability bound kind must be 'paper' or 'strict', got {kind!r}")


def model_bound(model: NSSNN, kind: Bound = "paper") -> float:
    """The left-hand side of the stability bound of ``model`` [-] (< 1: certified)."""
    return float(stability_bound(model.W_A.detach(), model.W_D.detach(), model.W_E.detach(), kind))


def is_stable(model: NSSNN, kind: Bound = "paper") -> bool:
    """The bound of ``model`` is below 1."""
    return model_bound(model, kind) < 1.0


@torch.no_grad()
def project(model: NSSNN, kind: Bound = "paper", margin: float = DEFAULT_MARGIN) -> float:
    """Project the model's weights onto {bound ≤ 1 − margin} in place; return the scale s ≤ 1."""
    if not 0.0 < margin < 1.0:
        raise ConfigError(f"margin must be in (0, 1), got {margin!r}")
    b = model_bound(model, kind)
    if b <= (1.0 - margin) * (1.0 + _TOLERANCE):
        return 1.0
    s = (1.0 - margin) / b
    w = model.weights()  # views of model.theta
    w["W_A"].mul_(s)
    w["W_D"].mul_(s)
    return s


def project_flat(theta: Tensor, config: NSSNNConfig, kind: Bound = "paper", margin: float = DEFAULT_MARGIN) -> Tensor:
    """The same projection on flat weight vectors (..., n_weights); returns a new tensor."""
    b = stability_bound(*(weight_matrix(theta, config, name) for name in ("W_A", "W_D", "W_E")), kind)
    inside = b <= (1.0 - margin) * (1.0 + _TOLERANCE)
    if theta.dim() == 1 and bool(inside):  # one weight vector inside the bound: unchanged
        return theta.clone()
    s = torch.where(inside, torch.ones_like(b), (1.0 - margin) / b)
    out = theta.clone()
    shapes = config.shapes()
    i = 0
    for name, (r, c) in shapes.items():
        if name in ("W_A", "W_D"):
            out[..., i : i + r * c] = theta[..., i : i + r * c] * s.unsqueeze(-1)
        i += r * c
    return out
