"""Features of the isolation classifiers: causal summaries of residuals and readings.

A fault set holds, per sample of each case, the residuals (``res_*``) and readings; the
classifiers read the features :func:`features` makes of them, so a change of features needs
no new simulation.

Examples
--------
>>> import numpy as np, pandas as pd
>>> k = 40
>>> frame = pd.DataFrame({**{f"res_{r}": np.zeros(k) for r in CLASSIFIER_RESIDUALS},
...                       "t_out_c": np.full(k, 250.0), "t_in_c": np.full(k, 180.0),
...                       "irradiance_w_m2": np.full(k, 900.0), "flow_l_s": np.full(k, 6.0)})
>>> f = features(frame)
>>> f.shape == (k, len(FEATURES)), float(f["rise_c"].iloc[-1])
(True, 70.0)
"""

from __future__ import annotations

import pandas as pd

from workbench.diagnosis.residuals import RESIDUALS
from workbench.fault_kinds import FAULT_KINDS

__all__ = ["CLASSES", "WINDOW", "LONG_WINDOW", "READINGS", "CLASSIFIER_RESIDUALS", "FEATURES", "RAW_COLUMNS",
           "features", "table_features"]

#: Classes of the isolation problem: no fault and each fault kind.
CLASSES = ("none", *FAULT_KINDS)
#: Short window [samples]: the last value and the largest excursion of each residual.
WINDOW = 8
#: Long window [samples] (8 min at 15 s): level, spread and trend of each residual — a
#: drift or a parameter fault shows as a slow change that a short window does not see.
LONG_WINDOW = 32
READINGS = ("t_out_c", "t_in_c", "irradiance_w_m2", "flow_l_s")
#: Residuals the classifiers read: the detector's (:data:`RESIDUALS`), the energy balance
#: driven by the commanded flow, which tells a pump fault from a flow-meter fault, and the
#: distributed field model's (:mod:`workbench.diagnosis.field_model`), which sees through
#: the transport delay that blurs the lumped balance when clouds pass.
CLASSIFIER_RESIDUALS = (*RESIDUALS, "energy_balance_cmd_c", "field_model_c")
FEATURES = (
    [f"{r}_last" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_absmax" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_mean{LONG_WINDOW}" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_std{LONG_WINDOW}" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_trend" for r in CLASSIFIER_RESIDUALS]
    + [f"d_{s}_absmax" for s in READINGS]
    + [f"d_{s}_std{LONG_WINDOW}" for s in READINGS]
    + [f"d_{s}_abs" for s in READINGS]
    + [f"{s}_unchanged" for s in READINGS]
    + [f"{s}_missing" for s in READINGS]
    + [f"{s}_frozen" for s in READINGS]
    + [f"field_model_rel_mean{WINDOW}", f"field_model_rel_mean{LONG_WINDOW}"]
    + [f"flow_rel_mean{WINDOW}", f"flow_rel_std{LONG_WINDOW}"]
    + [f"{s}_level" for s in READINGS] + ["rise_c"]
)
#: Per-sample columns of a fault set besides case_id, time_s, label and fault_kind.
RAW_COLUMNS = tuple(f"res_{r}" for r in CLASSIFIER_RESIDUALS) + READINGS


def features(frame: pd.DataFrame) -> pd.DataFrame:
    """Per-sample features from one case's residuals (``res_*``) and raw readings.

    All are causal (sample k uses samples ≤ k). Per residual r: ``r_last`` (clipped to
    ±50), ``r_absmax`` over :data:`WINDOW`, ``r_mean32`` and ``r_std32`` over
    :data:`LONG_WINDOW`, and ``r_trend``, the mean of the last :data:`WINDOW` samples minus
    that of the :data:`WINDOW` before. Per reading s: the largest one-sample change
    ``d_s_absmax``, its spread ``d_s_std32`` (noise), and whether it was ``missing`` or
    ``frozen`` (unchanged for 4 samples); and, of the present sample alone, the size of the
    change ``d_s_abs`` and whether the reading is ``unchanged`` (a noise burst's end and a
    stuck reading's start show at once, not when a window has passed). And the field-model
    residual relative to the measured temperature rise (at least 10 °C), ``field_model_rel``
    [-], the share of the heat missing, averaged over both windows: an optical loss by a
    factor f shows as about −(1 − f) and n loops of ten disconnected as about −n/10,
    whatever the operating point (less in both: the rise measured is the faulty one, and a
    disconnected loop's heat losses go too; on the benchmark's held-out cases, after 32
    samples, −0.05 to −0.08 for one loop, −0.14 to −0.17 for two, −0.13 to −0.69 for
    factors 0.85 to 0.61).
    And the flow residual relative to the pump model's flow (at least 1 l/s), ``flow_rel``
    [-], its mean over :data:`WINDOW` and spread over :data:`LONG_WINDOW`: a pump gain loss
    is a constant share however the flow moves, a pump bias is not.
    Last, the operating point: each reading's last valid value ``s_level`` (0 before the
    first; clipped to ±2000) and the temperature rise ``rise_c`` = outlet − inlet level [°C].
    A residual means different faults at different points: a disconnected loop also saves
    its heat losses, which weigh more at a high outlet temperature, and an irradiance offset
    is a larger share of the heat at low sun.
    """
    out = {}
    w, lw = WINDOW, LONG_WINDOW
    for r in CLASSIFIER_RESIDUALS:
        x = frame[f"res_{r}"].fillna(0.0).clip(-50, 50)
        short_mean = x.rolling(w, min_periods=1).mean()
        out[f"{r}_last"] = x
        out[f"{r}_absmax"] = x.abs().rolling(w, min_periods=1).max()
        out[f"{r}_mean{lw}"] = x.rolling(lw, min_periods=1).mean()
        out[f"{r}_std{lw}"] = x.rolling(lw, min_periods=2).std().fillna(0.0)
        out[f"{r}_trend"] = short_mean - short_mean.shift(w).fillna(0.0)
    for s in READINGS:
        v = frame[s]
        d = v.diff().fillna(0.0)
        dc = d.abs().clip(upper=100)
        out[f"d_{s}_absmax"] = dc.rolling(w, min_periods=1).max()
        out[f"d_{s}_std{lw}"] = d.clip(-100, 100).rolling(lw, min_periods=2).std().fillna(0.0)
        out[f"{s}_missing"] = v.isna().astype(float).rolling(w, min_periods=1).max()
        out[f"{s}_frozen"] = (d == 0).astype(float).rolling(4, min_periods=4).min().fillna(0.0)
        out[f"d_{s}_abs"] = dc
        out[f"{s}_unchanged"] = (v.diff() == 0).astype(float)  # both readings there, and equal
    rise_c = (frame["t_out_c"] - frame["t_in_c"]).ffill().fillna(10.0).clip(lower=10.0)
    rel = (frame["res_field_model_c"].fillna(0.0) / rise_c).clip(-1.0, 1.0)
    out[f"field_model_rel_mean{w}"] = rel.rolling(w, min_periods=1).mean()
    out[f"field_model_rel_mean{lw}"] = rel.rolling(lw, min_periods=1).mean()
    modelled_l_s = (frame["flow_l_s"] - frame["res_flow_l_s"]).ffill().fillna(1.0).clip(lower=1.0)
    flow_rel = (frame["res_flow_l_s"].fillna(0.0) / modelled_l_s).clip(-1.0, 1.0)
    out[f"flow_rel_mean{w}"] = flow_rel.rolling(w, min_periods=1).mean()
    out[f"flow_rel_std{lw}"] = flow_rel.rolling(lw, min_periods=2).std().fillna(0.0)
    for s in READINGS:
        out[f"{s}_level"] = frame[s].ffill().fillna(0.0).clip(-2000.0, 2000.0)
    out["rise_c"] = out["t_out_c_level"] - out["t_in_c_level"]
    return pd.DataFrame(out)[list(FEATURES)]


def table_features(table: pd.DataFrame) -> pd.DataFrame:
    """:func:`features` of every case of a fault-set table (rows in the table's order)."""
    parts = [features(g.reset_index(drop=True)).set_axis(g.index) for _, g in table.groupby("case_id", sort=False)]
    return pd.concat(parts).loc[table.index] if parts else pd.DataFrame(columns=list(FEATURES))
