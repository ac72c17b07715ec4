"""Closed-loop performance metrics of a run.

Tracking metrics use the *true* outlet temperature of the plant (``t_out_true_c``), not the
reading: a faulty or noisy sensor must not flatter the controller.

Examples
--------
>>> import pandas as pd
>>> signals = pd.DataFrame({"time_s": [0.0, 15.0], "reference_c": [250.0, 250.0], "t_out_true_c": [249.0, 251.0],
...                         "power_w": [1e6, 1e6], "flow_total_l_s": [6.0, 6.0]})
>>> m = compute_metrics(signals, 15.0, [])
>>> m["iae_c_h"] == 2 * 15.0 / 3600.0, m["rmse_c"]
(True, 1.0)
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["SETTLE_AFTER_S", "RECONNECTION_WINDOW_S", "compute_metrics", "recovery_time_s"]

#: Time after a reference step or a fault change from which the error counts as settled [s].
SETTLE_AFTER_S = 600.0
#: Window after a reconnection of loops over which its transient is measured [s].
RECONNECTION_WINDOW_S = 900.0


def compute_metrics(
    signals: pd.DataFrame,
    sample_time_s: float,
    change_times_s: list[float],
    t_out_max_c: float = 305.0,
    flow_limits_l_s: tuple[float, float] | None = None,
) -> dict[str, float]:
    """Metrics of a run.

    Parameters
    ----------
    signals : DataFrame
        The runner's table: needs ``time_s``, ``reference_c``, ``t_out_true_c``, ``power_w``,
        ``flow_total_l_s``.
    sample_time_s : float
        Ts [s].
    change_times_s : list of float
        Reference steps and fault onsets/ends [s of day]; ``settled_mae_c`` averages only the
        samples at least 10 min after the latest of these (and after the start).
    t_out_max_c : float
        Outlet limit [°C] for ``time_above_305_s``.
    flow_limits_l_s : (float, float), optional
        The pump's total-flow range [l/s]; with it, ``iae_at_flow_limit_c_h`` is reported.

    Returns
    -------
    dict with ``iae_c_h`` (∫|r − T| dt [°C·h]), ``rmse_c`` [°C], ``max_t_out_c`` [°C],
    ``time_above_305_s`` [s], ``energy_mwh`` (heat collected [MWh]),
    ``flow_total_variation_l_s`` (Σ|Δq| of the delivered total flow [l/s]), ``settled_mae_c``
    [°C] (NaN when no sample qualifies), ``settled_samples``, ``sensor_fault_true_mae_c``
    (mean |r − true outlet| while a sensor fault is active; NaN without one),
    ``pump_saturated_fraction``, ``iae_at_flow_limit_c_h`` (the part of ``iae_c_h`` accrued
    while the delivered flow sat at a limit of the pump, where no controller could have done
    more at that instant; needs ``flow_limits_l_s``) and ``n_samples``. Runs with the
    diagnosing supervisor (``ctrl_diag_alarm`` logged) add ``false_alarm_fraction`` (alarmed share of the samples
    before the first fault, all samples of a fault-free run; after a fault, an alarm may
    rightly outlast it) and ``fault_detected`` (1 if an alarm was raised while a fault was
    active, 0 if not, NaN without a fault). Runs in which loops are reconnected add the
    ``reconnection_*`` metrics of :func:`_reconnection`.
    """
    t = signals["time_s"].to_numpy(dtype=float)
    err = signals["reference_c"].to_numpy(dtype=float) - signals["t_out_true_c"].to_numpy(dtype=float)
    abs_err = np.abs(err)
    changes = np.array(sorted([t[0], *[c for c in change_times_s if c <= t[-1]]]))
    last_change = changes[np.searchsorted(changes, t, side="right") - 1]
    settled = (t - last_change) >= SETTLE_AFTER_S
    flow = signals["flow_total_l_s"].to_numpy(dtype=float)
    t_out = signals["t_out_true_c"].to_numpy(dtype=float)
    metrics = {
        "iae_c_h": float(abs_err.sum() * sample_time_s / 3600.0),
        "rmse_c": float(np.sqrt(np.mean(err**2))),
        "max_t_out_c": float(t_out.max()),
        "time_above_305_s": float((t_out > t_out_max_c).sum() * sample_time_s),
        "energy_mwh": float(signals["power_w"].to_numpy(dtype=float).sum() * sample_time_s / 3.6e9),
        "flow_total_variation_l_s": float(np.abs(np.diff(flow)).sum()),
        "settled_mae_c": float(abs_err[settled].mean()) if settled.any() else float("nan"),
        "settled_samples": int(settled.sum()),
        "n_samples": int(len(t)),
    }
    if "faults" in signals:
        sensor = signals["faults"].astype(str).str.contains("sensor_").to_numpy()
        metrics["sensor_fault_true_mae_c"] = float(abs_err[sensor].mean()) if sensor.any() else float("nan")
    if "ctrl_diag_alarm" in signals and "faults" in signals:
        alarm = signals["ctrl_diag_alarm"].to_numpy(dtype=float) > 0.5
        faulty = signals["faults"].astype(str).str.len().to_numpy() > 0
        before = np.cumsum(faulty) == 0
        metrics["false_alarm_fraction"] = float(alarm[before].mean()) if before.any() else float("nan")
        metrics["fault_detected"] = float(alarm[faulty].any()) if faulty.any() else float("nan")
    if "loops_open" in signals:
        metrics.update(_reconnection(signals, err, sample_time_s))
    if "pump_saturated" in signals:
        metrics["pump_saturated_fraction"] = float(signals["pump_saturated"].to_numpy(dtype=float).mean())
    if flow_limits_l_s is not None:
        lo, hi = flow_limits_l_s
        tol = 1e-6 * (hi - lo)
        at_limit = (flow <= lo + tol) | (flow >= hi - tol)
        metrics["iae_at_flow_limit_c_h"] = float(abs_err[at_limit].sum() * sample_time_s / 3600.0)
    return metrics


def _reconnection(signals: pd.DataFrame, err_c: np.ndarray, sample_time_s: float) -> dict[str, float]:
    """The transient after the first reconnection of loops (``loops_open`` rises), over the
    :data:`RECONNECTION_WINDOW_S` after it: ``reconnection_dip_c``, how far the outlet falls
    below the lowest set point of the window [°C] (the level the field is held to, also when
    a set-point programme raises it around the reconnection); ``reconnection_mix_dip_c``,
    how far below it the equal-share mix of the loops' outlets is as the valves open
    (``loopN_t_out_c``): the dip the stagnant oil makes in the first sample whatever the
    controller does then; ``reconnection_overshoot_c``, the largest T − r [°C]; and
    ``reconnection_iae_c_h``. Empty without a reconnection (or a sample after it)."""
    rises = np.flatnonzero(np.diff(signals["loops_open"].to_numpy(dtype=float)) > 0)
    if rises.size == 0:
        return {}
    k = int(rises[0]) + 1  # the sample whose step opens the valves
    t = signals["time_s"].to_numpy(dtype=float)
    window = (t > t[k]) & (t <= t[k] + RECONNECTION_WINDOW_S)
    if not window.any():  # the run ends as the valves open
        return {}
    loops = signals[[c for c in signals.columns if c.startswith("loop") and c.endswith("_t_out_c")]]
    mix = float(loops.iloc[k].mean()) if loops.shape[1] else float("nan")
    r_low = float(signals["reference_c"].to_numpy(dtype=float)[window | (t == t[k])].min())
    t_out = signals["t_out_true_c"].to_numpy(dtype=float)
    return {"reconnection_dip_c": r_low - float(t_out[window].min()), "reconnection_overshoot_c": float(-err_c[window].min()),
            "reconnection_iae_c_h": float(np.abs(err_c[window]).sum() * sample_time_s / 3600.0),
            "reconnection_mix_dip_c": r_low - mix}


def recovery_time_s(time_s: np.ndarray, abs_error_c: np.ndarray, start_s: float, end_s: float,
                    threshold_c: float = 0.5, window_s: float = 600.0) -> float:
    """How long after ``start_s`` the error settles for good [s], or inf if it never does.

    The error has settled at t when the mean |error| over every window of ``window_s`` that
    starts at or after t and ends by ``end_s`` is at most ``threshold_c``; the result is the
    earliest such t minus ``start_s``. It measures how fast a controller recovers from an
    event at ``start_s`` (a soiling event, a fault) before the next change at ``end_s``.

    Parameters
    ----------
    time_s : (N,) sample times [s], increasing and evenly spaced.
    abs_error_c : (N,) |reference − true outlet| [°C].
    start_s, end_s : the event and the next change [s], with at least one window between them.
    threshold_c : the settled error [°C].
    window_s : the averaging window [s].

    Examples
    --------
    >>> t = np.arange(0.0, 3600.0, 15.0)
    >>> err = np.where(t < 1200.0, 2.0, 0.1)  # the window from 1080 s: 8 samples of 2, 32 of 0.1, mean 0.48
    >>> recovery_time_s(t, err, 0.0, 3600.0)
    1080.0
    >>> recovery_time_s(t, np.full_like(t, 1.0), 0.0, 3600.0)
    inf
    """
    t = np.asarray(time_s, dtype=float)
    e = np.asarray(abs_error_c, dtype=float)
    dt = float(t[1] - t[0])
    n = int(round(window_s / dt))
    idx = np.flatnonzero((t >= start_s) & (t < end_s))
    if n < 1 or len(idx) < n:
        raise ValueError(f"recovery_time_s needs a window of {window_s} s between {start_s} and {end_s} s")
    seg = e[idx]
    means = np.convolve(seg, np.ones(n) / n, mode="valid")  # means[i]: window starting at idx[i]
    bad = np.flatnonzero(means > threshold_c)
    if len(bad) == 0:
        return float(t[idx[0]] - start_s)
    first_good = bad[-1] + 1
    return float(t[idx[first_good]] - start_s) if first_good < len(means) else float("inf")
