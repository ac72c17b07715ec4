"""Benchmark: one dual-UKF sample against filterpy's UKF doing the weight step.

Paper configuration (1 input, 2 states, 1 output: 16 weights). Ours: a full
``DualUKF.step`` (weight filter + state filter, all sigma points batched in torch, float64).
filterpy: its ``UnscentedKalmanFilter`` on the same weight-estimation problem (random walk
θ, measurement W_C f(x̂, u, θ) evaluated in NumPy one sigma point at a time, as filterpy
calls it), predict + update. Same data, same run; medians of per-sample times, ours
after an untimed first pass over the data.
Batched: ``step_many`` of 16 such filters (each its own data), what a campaign batch of
16 adaptive MPCs runs each sample, per filter, beside the same 16 stepped one by one.
Prints one JSON object.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import torch

from workbench.estimation.dual_ukf import DualUKF, DualUKFConfig
from workbench.estimation.dual_ukf_batch import step_many
from workbench.model.nssnn import NSSNN, NSSNNConfig, unflatten
from _common import emit  # noqa: E402

SAMPLES = 600
BATCH = 16


def data(model: NSSNN) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-1.5, 1.5, SAMPLES // 20 + 1), 20)[:SAMPLES, None]
    x = torch.zeros(2, dtype=torch.float64)
    ys = []
    with torch.no_grad():
        for k in range(SAMPLES):
            ys.append(model.output(x).numpy() + rng.normal(0, 0.01, 1))
            x = model.step(x, torch.tensor(u[k]))
    return u, np.array(ys)


def ours(model: NSSNN, u: np.ndarray, y: np.ndarray) -> list[float]:
    f = DualUKF(NSSNN(model.config, seed=9), DualUKFConfig(p_ww0=1e-4, r_output=1e-2, q_x=1e-4))
    times = []
    yt, ut = torch.tensor(y), torch.tensor(u)
    for k in range(1, SAMPLES):
        t0 = time.perf_counter()
        f.step(yt[k], ut[k - 1])
        times.append(time.perf_counter() - t0)
    return times


def batched(model: NSSNN, u: np.ndarray, y: np.ndarray) -> tuple[list[float], list[float]]:
    """Per-filter times of a sample of BATCH filters: stepped one by one, and by step_many."""
    rng = np.random.default_rng(1)
    ys = torch.tensor(y[None, :, :] + rng.normal(0.0, 0.01, (BATCH, *y.shape)))
    ut = torch.tensor(u)
    config = DualUKFConfig(p_ww0=1e-4, r_output=1e-2, q_x=1e-4)
    out = []
    for together in (False, True):
        fs = [DualUKF(NSSNN(model.config, seed=9), config) for _ in range(BATCH)]
        us = ut[:, None, :].expand(-1, BATCH, -1)
        times = []
        for k in range(1, SAMPLES):
            t0 = time.perf_counter()
            if together:
                step_many(fs, ys[:, k], us[k - 1])
            else:
                for i, f in enumerate(fs):
                    f.step(ys[i, k], us[k - 1, i])
            times.append((time.perf_counter() - t0) / BATCH)
        out.append(times)
    return out[0], out[1]


def filterpy_weights(model: NSSNN, u: np.ndarray, y: np.ndarray) -> list[float] | None:
    try:
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
    except ImportError:
        return None
    config = model.config

    def h(theta: np.ndarray, x: np.ndarray, uk: np.ndarray) -> np.ndarray:
        w = {k: v.numpy() for k, v in unflatten(torch.from_numpy(theta), config).items()}
        xn = w["W_D"] @ np.tanh(w["W_E"] @ x) + w["W_A"] @ x + w["W_B"] @ uk
        return w["W_C"] @ xn

    n = config.n_weights
    ukf = UnscentedKalmanFilter(dim_x=n, dim_z=1, dt=15.0, fx=lambda th, dt: th, hx=h,
                                points=MerweScaledSigmaPoints(n, alpha=1.0, beta=2.0, kappa=0.0))
    ukf.x = NSSNN(config, seed=9).flat_weights().numpy()
    ukf.P = 1e-4 * np.eye(n)
    ukf.Q = np.zeros((n, n))
    ukf.R = np.array([[1e-2]])
    x_hat = np.zeros(2)
    times = []
    for k in range(1, SAMPLES):
        t0 = time.perf_counter()
        ukf.P = ukf.P / 0.9986
        ukf.predict()
        ukf.update(y[k], x=x_hat, uk=u[k - 1])
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    torch.set_num_threads(1)
    teacher = NSSNN(NSSNNConfig(), seed=5)
    u, y = data(teacher)
    ours(teacher, u, y)  # a first pass warms the allocator and caches; the second is timed
    ours_t = ours(teacher, u, y)
    fp_t = filterpy_weights(teacher, u, y)
    alone_t, many_t = batched(teacher, u, y)
    result = {
        "weights": teacher.config.n_weights,
        "torch_threads": 1,
        "samples": SAMPLES - 1,
        "ours_dual_step_median_ms": statistics.median(ours_t) * 1e3,
        "filterpy_weight_step_median_ms": statistics.median(fp_t) * 1e3 if fp_t else None,
    }
    result["batch"] = {
        "filters": BATCH,
        "one_by_one_ms_per_filter_median": statistics.median(alone_t) * 1e3,
        "step_many_ms_per_filter_median": statistics.median(many_t) * 1e3,
    }
    result["batch"]["speedup"] = (result["batch"]["one_by_one_ms_per_filter_median"]
                                  / result["batch"]["step_many_ms_per_filter_median"])
    if fp_t:
        result["ratio_ours_over_filterpy"] = result["ours_dual_step_median_ms"] / result["filterpy_weight_step_median_ms"]
    emit("ukf", result)


if __name__ == "__main__":
    main()
