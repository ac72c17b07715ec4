"""Replay logged data through the dual UKF: online adaptation against the frozen model.

For each contiguous segment the hyperstate starts from the first measurement
(W_C x̂ = y(0)); then each sample k runs ``DualUKF.step(y(k), u(k−1))``. Scored after a
warm-up of :data:`~workbench.model.evaluate.WARMUP_SAMPLES` samples of each segment:

* ``one_step_rmse`` — of ŷ(k|k−1) against y(k);
* ``horizon_rmse`` — of the prediction ``horizon`` samples ahead from x̂(k|k) with the
  current weights and the logged future inputs, against y(k + horizon).

The frozen model is the same filter with ``freeze()`` from the start (the state filter
still runs). Weights adapt across segments in order; the state restarts in each.

Examples
--------
>>> import numpy as np, torch
>>> from workbench.model.data import Segment
>>> from workbench.model.nssnn import NSSNN, NSSNNConfig
>>> k = 60
>>> seg = Segment("constant", 15.0 * np.arange(k), np.full((k, 1), 0.6), np.full((k, 1), 250.0))
>>> result = replay(NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64, seed=0), [seg], horizon=5)
>>> sorted(result.metrics)[:2]
['adapted', 'frozen']
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd
import torch

from workbench.errors import ConfigError
from workbench.estimation.dual_ukf import DualUKF, DualUKFConfig
from workbench.model.data import Segment
from workbench.model.evaluate import WARMUP_SAMPLES
from workbench.model.nssnn import NSSNN
from workbench.parallel import torch_threads
from workbench.progress import ProgressCallback, report

__all__ = ["ReplayResult", "replay", "predict_ahead"]


@dataclass
class ReplayResult:
    """Scores and the sample-by-sample record of a replay.

    Attributes
    ----------
    metrics : dict with ``adapted`` and ``frozen`` sub-dicts (one_step_rmse, horizon_rmse,
        n_samples) and the counts ``jitter_repairs``, ``skipped_samples``, ``gated_samples``.
    record : DataFrame, one row per sample: time_s, segment, y, and for both modes the
        one-step and horizon predictions and errors.
    """

    metrics: dict = field(default_factory=dict)
    record: pd.DataFrame | None = None


def _run(model: NSSNN, config: DualUKFConfig, segments: Sequence[Segment], horizon: int, frozen: bool,
         progress: ProgressCallback | None, done_before: int, total_all: int,
         sun_inputs: Sequence[int] = ()) -> tuple[pd.DataFrame, dict]:
    f = DualUKF(model, config, sun_inputs=sun_inputs)
    if frozen:
        f.freeze()
    rows = []
    gated = 0
    done = done_before
    for si, seg in enumerate(segments):
        y = torch.as_tensor(seg.outputs, dtype=torch.float64)
        u = torch.as_tensor(seg.inputs, dtype=torch.float64)
        f.initialise(y[0])
        f.xf.P = config.p_xx0 * torch.eye(model.config.n_states, dtype=torch.float64)
        for k in range(1, len(seg)):
            est = f.step(y[k], u[k - 1])
            gated += int(est.gated)
            pred_h = float("nan")
            if k + horizon < len(seg):
                pred_h = float(f.predict_outputs(u[k : k + horizon])[-1, 0])
            rows.append({
                "segment": si, "time_s": float(seg.time_s[k]), "k": k, "y": float(y[k, 0]),
                "y_pred_1": float(est.y_pred[0]),
                "y_pred_h": pred_h, "y_target_h": float(y[k + horizon, 0]) if k + horizon < len(seg) else float("nan"),
                "nis": est.nis, "gated": est.gated, "skipped": est.skipped,
            })
        done += len(seg)
        report(progress, done, total_all)
    frame = pd.DataFrame(rows)
    scored = frame[frame["k"] >= WARMUP_SAMPLES]
    e1 = (scored["y_pred_1"] - scored["y"]).to_numpy()
    eh = (scored["y_pred_h"] - scored["y_target_h"]).dropna().to_numpy()
    counts = {"jitter_repairs": f.jitter_repairs, "skipped_samples": f.skipped, "gated_samples": gated,
              "weight_projections": f.projections}
    scores = {
        "one_step_rmse": float(np.sqrt(np.nanmean(e1**2))),
        "horizon_rmse": float(np.sqrt(np.mean(eh**2))) if len(eh) else float("nan"),
        "n_samples": int(np.isfinite(e1).sum()),
        "n_horizon_samples": int(len(eh)),
    }
    return frame, {**scores, **counts}


def replay(model: NSSNN, segments: Sequence[Segment], config: DualUKFConfig | None = None, horizon: int = 10,
           progress: ProgressCallback | None = None, sun_inputs: Sequence[int] = ()) -> ReplayResult:
    """Replay ``segments`` through the dual UKF, adapted and frozen (the model is not modified).

    ``progress(done, total)`` is called after each segment of each of the two passes, with
    ``total`` the samples of both. ``sun_inputs``: the positions of the irradiance-proportional
    inputs, for ``config.adapted = "optics"`` (:class:`~workbench.estimation.dual_ukf.DualUKF`).
    """
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise ConfigError(f"horizon must be an integer >= 1, got {horizon!r}")
    longest = max((len(s) for s in segments), default=0)
    if horizon >= longest - WARMUP_SAMPLES:
        raise ConfigError(f"horizon of {horizon} samples is not shorter than the scored part of any segment (the "
                          f"longest has {longest} samples, {WARMUP_SAMPLES} of them warm-up)")
    config = config or DualUKFConfig()
    total = sum(len(s) for s in segments)
    with torch_threads(1):  # tiny tensors: a second thread only slows the filter down
        adapted_frame, adapted = _run(copy.deepcopy(model), config, segments, horizon, False, progress, 0, 2 * total,
                                      sun_inputs)
        frozen_frame, frozen = _run(copy.deepcopy(model), config, segments, horizon, True, progress, total, 2 * total,
                                    sun_inputs)
    record = adapted_frame[["segment", "time_s", "k", "y"]].copy()
    for name, frame in (("adapted", adapted_frame), ("frozen", frozen_frame)):
        record[f"{name}_pred_1"] = frame["y_pred_1"].to_numpy()
        record[f"{name}_pred_h"] = frame["y_pred_h"].to_numpy()
        record[f"{name}_error_h"] = (frame["y_pred_h"] - frame["y_target_h"]).to_numpy()
        record[f"{name}_nis"] = frame["nis"].to_numpy()
    metrics = {
        "horizon": horizon,
        "adapted": {k: adapted[k] for k in ("one_step_rmse", "horizon_rmse", "n_samples", "n_horizon_samples")},
        "frozen": {k: frozen[k] for k in ("one_step_rmse", "horizon_rmse", "n_samples", "n_horizon_samples")},
        "jitter_repairs": adapted["jitter_repairs"] + frozen["jitter_repairs"],
        "skipped_samples": adapted["skipped_samples"],
        "gated_samples": adapted["gated_samples"],
        "weight_projections": adapted["weight_projections"],
    }
    return ReplayResult(metrics=metrics, record=record)


def predict_ahead(model: NSSNN, segments: Sequence[Segment], horizon: int = 10,
                  config: DualUKFConfig | None = None, progress: ProgressCallback | None = None) -> pd.DataFrame:
    """The frozen model's prediction ``horizon`` samples ahead of every sample: from the state
    the UKF filters from the measurements up to sample k, with the logged inputs after it.

    Returns one row per predicted sample: ``segment``, ``time_s`` (the time predicted, k +
    horizon) and ``pred_h`` (output unit); the model is not modified. ``progress(done,
    total)`` is called after each segment, in samples.
    """
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise ConfigError(f"horizon must be an integer >= 1, got {horizon!r}")
    total = sum(len(s) for s in segments)
    with torch_threads(1):
        frame, _ = _run(copy.deepcopy(model), config or DualUKFConfig(), segments, horizon, True, progress, 0, total)
    frame = frame[np.isfinite(frame["y_pred_h"])]
    predicted_at = [float(segments[i].time_s[k + horizon]) for i, k in zip(frame["segment"], frame["k"])]
    return pd.DataFrame({"segment": frame["segment"].to_numpy(), "time_s": predicted_at,
                         "pred_h": frame["y_pred_h"].to_numpy()})
