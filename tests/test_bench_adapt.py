"""The adaptation benchmark's linear corrections of a frozen model's errors, on errors of
known structure."""

from __future__ import annotations

import numpy as np
import pandas as pd

from workbench.model.data import Segment

HORIZON = 10


def _day(errors: np.ndarray, inputs: np.ndarray) -> tuple[pd.DataFrame, list[Segment]]:
    """One segment whose frozen horizon errors are ``errors`` (the last HORIZON without a target)."""
    n = len(errors)
    seg = Segment("synthetic", np.arange(n) * 15.0, inputs, np.zeros((n, 1)))
    k = np.arange(1, n)
    e = errors[k].copy()
    e[k + HORIZON >= n] = np.nan
    record = pd.DataFrame({"segment": 0, "k": k, "frozen_error_h": e, "frozen_pred_h": np.where(np.isnan(e), np.nan, 0.0)})
    return record, [seg]


def test_errors_linear_in_the_inputs_are_removed_with_hindsight_and_learnt_causally(bench_script):
    module = bench_script("adapt")
    rng = np.random.default_rng(0)
    u = rng.normal(size=(1500, 2))
    e = 0.5 + 2.0 * u[:, 0] - 1.0 * u[:, 1]
    rows = module.correction_rows(*_day(e, u), HORIZON)
    ratios = module.linear_corrections(rows, rows, HORIZON)
    assert ratios["hindsight_all"] < 1e-9
    assert ratios["fitted_on_stopping_day"] < 1e-9
    assert ratios["causal_rls"] < 0.15  # the first samples, before it has learnt, are left
    x, target = rows
    late = module._rls_residuals(x, target, HORIZON, 1.0)[3 * (HORIZON + x.shape[1]):]
    assert np.abs(late).max() < 1e-3 * target.std()
    assert ratios["hindsight_past_errors"] > 0.95  # white in time: the past errors tell nothing


def test_the_past_errors_remove_what_an_autoregression_at_the_horizon_predicts(bench_script):
    # e(k) = rho e(k - h) + sqrt(1 - rho^2) w(k), unit variance: the best linear prediction from
    # the errors known h samples late leaves sqrt(1 - rho^2) of the RMSE
    module = bench_script("adapt")
    rng = np.random.default_rng(1)
    rho, n = 0.8, 40_000
    w = rng.normal(size=n)
    e = np.zeros(n)
    for k in range(n):
        e[k] = (rho * e[k - HORIZON] if k >= HORIZON else 0.0) + np.sqrt(1 - rho**2) * w[k]
    rows = module.correction_rows(*_day(e, rng.normal(size=(n, 1))), HORIZON)
    ratios = module.linear_corrections(rows, rows, HORIZON)
    assert abs(ratios["hindsight_past_errors"] - np.sqrt(1 - rho**2)) < 0.01
    assert ratios["hindsight_all"] <= ratios["hindsight_past_errors"]
