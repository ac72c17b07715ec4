"""Free-run evaluation of a model on logged segments.

Each segment's initial hyperstate is estimated from its first ``warmup`` samples (least
squares on the free-run output error, by L-BFGS over x0 only, all segments at once); the
model then runs free over the whole segment and the error is scored on the samples after
the warm-up, in the output's physical unit.

Examples
--------
>>> import numpy as np, torch
>>> from workbench.model.data import Segment
>>> from workbench.model.nssnn import NSSNN, NSSNNConfig
>>> k = 60
>>> seg = Segment("constant", 15.0 * np.arange(k), np.zeros((k, 1)), np.full((k, 1), 250.0))
>>> metrics = evaluate(NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64, seed=0), [seg])
>>> metrics["n_samples"] == k - WARMUP_SAMPLES
True
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
from torch import Tensor

from workbench.errors import DataError, DivergenceError
from workbench.model.data import Segment
from workbench.model.nssnn import NSSNN

__all__ = ["WARMUP_SAMPLES", "initial_state_guess", "estimate_initial_state", "free_run", "evaluate"]

WARMUP_SAMPLES = 20


def initial_state_guess(model: NSSNN, y0_scaled: Tensor) -> Tensor:
    """x0 with W_C x0 = y0 of least norm (B, Nn) — the starting point of the estimate."""
    return (torch.linalg.pinv(model.W_C.detach()) @ y0_scaled.unsqueeze(-1)).squeeze(-1)


def estimate_initial_state(model: NSSNN, u_scaled: Tensor, y_scaled: Tensor, iterations: int = 30) -> Tensor:
    """x0 (B, Nn) minimising Σ_k ‖ŷ(k) − y(k)‖² of the free run over the given samples.

    Parameters
    ----------
    u_scaled : (B, W, Nu) and y_scaled : (B, W, Ny), the warm-up samples, scaled.
    """
    x0 = initial_state_guess(model, y_scaled[:, 0]).clone().requires_grad_(True)
    opt = torch.optim.LBFGS([x0], lr=1.0, max_iter=iterations, line_search_fn="strong_wolfe")
    params = [p for p in model.parameters()]
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    try:
        def closure() -> Tensor:
            opt.zero_grad()
            loss = ((model(x0, u_scaled) - y_scaled) ** 2).sum()
            loss.backward()
            return loss

        opt.step(closure)
    finally:
        for p, f in zip(params, flags):
            p.requires_grad_(f)
    return x0.detach()


def _to_tensor(a: np.ndarray, dtype: torch.dtype) -> Tensor:
    return torch.as_tensor(np.asarray(a), dtype=dtype)


def free_run(model: NSSNN, segment: Segment, warmup: int = WARMUP_SAMPLES) -> np.ndarray:
    """Free-run prediction of a segment's outputs (T, Ny), physical units."""
    dtype = model.theta.dtype
    u = model.scale_u(_to_tensor(segment.inputs, dtype)).unsqueeze(0)
    y = model.scale_y(_to_tensor(segment.outputs, dtype)).unsqueeze(0)
    x0 = estimate_initial_state(model, u[:, :warmup], y[:, :warmup])
    with torch.no_grad():
        pred = model.unscale_y(model(x0, u))[0]
    return pred.numpy()


def evaluate(model: NSSNN, segments: Sequence[Segment], warmup: int = WARMUP_SAMPLES,
             predictions: Sequence[np.ndarray] | None = None) -> dict:
    """``free_run_rmse`` and ``free_run_mae`` (output unit) and ``n_samples`` after the warm-up.

    ``predictions``: the segments' free runs (:func:`free_run`) when the caller has them
    already; otherwise they are run here.
    """
    if predictions is not None and len(predictions) != len(segments):
        raise ValueError(f"{len(predictions)} predictions for {len(segments)} segments")
    errors, per_segment = [], []
    for i, seg in enumerate(segments):
        if len(seg) <= warmup:
            raise DataError(f"segment of {len(seg)} samples from {seg.source} is not longer than the warm-up ({warmup})")
        pred = free_run(model, seg, warmup) if predictions is None else predictions[i]
        err = (pred - seg.outputs)[warmup:]
        errors.append(err)
        per_segment.append({"source": seg.source, "start_s": float(seg.time_s[0]), "n_samples": int(len(err)),
                            "free_run_rmse": float(np.sqrt(np.mean(err**2)))})
    e = np.concatenate(errors)
    if not np.all(np.isfinite(e)):
        raise DivergenceError("the free run produced non-finite outputs")
    return {
        "free_run_rmse": float(np.sqrt(np.mean(e**2))),
        "free_run_mae": float(np.mean(np.abs(e))),
        "n_samples": int(e.shape[0]),
        "segments": per_segment,
    }
