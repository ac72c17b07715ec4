"""Figures of runs laid out like the paper's (Cardoso et al., Figs. 5–7): outlet temperature
and reference over the flow, the inlet temperature and the irradiance, fault windows
shaded; and of a model's predictions against the measurements. Each figure is written as
SVG beside a 200-dpi PNG (:func:`workbench.io.figures.save_figure`).

Examples
--------
>>> import tempfile, pathlib
>>> import numpy as np, pandas as pd
>>> t = 43200.0 + 15.0 * np.arange(40)
>>> frame = pd.DataFrame({"time_s": t, "segment": 0, "y": 250.0 + np.sin(t / 600), "free_run": 250.0,
...                       "pred_h": 250.0 + np.sin(t / 600) + 0.1})
>>> out = pathlib.Path(tempfile.mkdtemp()) / "prediction.png"
>>> sorted(p.suffix for p in plot_prediction(frame, out, 10, "outlet temperature", "°C"))
['.png', '.svg']
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
import pandas as pd

from workbench.io.figures import legend_outside, save_figure, subplots

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["plot_run", "plot_replay", "plot_prediction"]


def plot_run(
    signals: pd.DataFrame,
    path: str | Path,
    title: str,
    fault_windows: Sequence[tuple[float, float, str]] = (),
    t_out_max_c: float = 305.0,
) -> None:
    """Write the paper-style figure of a run: ``path`` as SVG and 200-dpi PNG (atomically).

    Parameters
    ----------
    signals : DataFrame
        The runner's table (``time_s``, ``reference_c``, ``t_out_c``, ``t_out_true_c``,
        ``flow_cmd_l_s``, ``loop_flow_l_s``, ``t_in_c``, ``t_in_true_c``, ``irradiance_w_m2``).
    fault_windows : sequence of (start_s, end_s, label)
        Shaded on every panel.
    """
    hours = signals["time_s"].to_numpy() / 3600.0
    diag = "ctrl_res_innovation" in signals
    fig, axes = subplots(6 if diag else 4, 1, figsize=(9, 14 if diag else 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(hours, signals["reference_c"], "k--", lw=1.2, label="reference")
    ax.plot(hours, signals["t_out_c"], color="tab:red", lw=0.8, label="outlet, measured")
    if "t_out_true_c" in signals:
        ax.plot(hours, signals["t_out_true_c"], color="tab:blue", lw=1.0, label="outlet, true")
    ax.axhline(t_out_max_c, color="grey", lw=0.8, ls=":", label=f"limit {t_out_max_c:.0f} °C")
    ax.set_ylabel("outlet temperature [°C]")
    legend_outside(ax)
    ax = axes[1]
    ax.plot(hours, signals["flow_cmd_l_s"], color="tab:green", lw=1.0, label="command per loop")
    ax.plot(hours, signals["loop_flow_l_s"], color="tab:olive", lw=0.8, ls="--", label="delivered per open loop")
    ax.set_ylabel("oil flow per loop [l/s]")
    legend_outside(ax)
    ax = axes[2]
    ax.plot(hours, signals["t_in_c"], color="tab:purple", lw=0.8, label="inlet, measured")
    if "t_in_true_c" in signals:
        ax.plot(hours, signals["t_in_true_c"], color="tab:pink", lw=1.0, ls="--", label="inlet, true")
    ax.set_ylabel("inlet temperature [°C]")
    legend_outside(ax)
    ax = axes[3]
    ax.plot(hours, signals["irradiance_w_m2"], color="tab:orange", lw=0.8, label="effective direct")
    ax.set_ylabel("irradiance [W/m²]")
    legend_outside(ax)
    if diag:
        ax = axes[4]
        ax.plot(hours, signals["ctrl_res_innovation"].clip(-20, 20), lw=0.8, label="model innovation [σ], clipped at ±20")
        ax.plot(hours, signals["ctrl_res_energy_balance_c"], lw=0.8, label="energy balance [°C]")
        ax.plot(hours, 10 * signals["ctrl_res_flow_l_s"], lw=0.8, label="flow, command − measured, ×10 [l/s]")
        ax.set_ylabel("residual [see legend]")
        legend_outside(ax)
        ax = axes[5]
        ax.step(hours, signals["ctrl_diag_class"], where="post", color="k", lw=1.0, label="isolated class")
        ax.set_ylabel("isolated fault class")
        ax.set_yticks(range(5), ["none", "outlet sensor", "inlet sensor", "actuator", "parameter"], fontsize=7)
        ax.set_ylim(-0.3, 4.3)
        twin = ax.twinx()
        twin.plot(hours, signals["ctrl_diag_bias_t_out_c"], color="tab:red", lw=0.8, label="outlet bias [°C]")
        twin.plot(hours, signals["ctrl_diag_bias_t_in_c"], color="tab:purple", lw=0.8, label="inlet bias [°C]")
        twin.set_ylabel("sensor bias estimate [°C]")
        twin.legend(loc="upper left", bbox_to_anchor=(1.08, 1.0), borderaxespad=0.0, fontsize=8, frameon=False)
    axes[-1].set_xlabel("local time of day [h]")
    for start, end, label in fault_windows:
        for i, a in enumerate(axes):
            a.axvspan(start / 3600.0, end / 3600.0, color="tab:red", alpha=0.12, lw=0)
        axes[0].text(start / 3600.0, axes[0].get_ylim()[1], label, fontsize=6, rotation=90, va="top", ha="right")
    for a in axes:
        a.grid(alpha=0.3)
    axes[0].set_title(title)
    save_figure(fig, path)


def plot_replay(record: pd.DataFrame, path: str | Path, horizon: int, quantity: str, unit: str) -> None:
    """Measured against predicted output ``horizon`` samples ahead, adapted and frozen, and
    their errors below; ``quantity`` and ``unit`` name the output in words."""
    fig, axes = subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    hours = record["time_s"].to_numpy() / 3600.0
    shifted = record.groupby("segment")["time_s"].shift(-horizon).to_numpy() / 3600.0
    ax = axes[0]
    ax.plot(hours, record["y"], "k", lw=1.0, label="measured")
    ax.plot(shifted, record["adapted_pred_h"], color="tab:blue", lw=0.8, label=f"adapted, {horizon} ahead")
    ax.plot(shifted, record["frozen_pred_h"], color="tab:red", lw=0.8, ls="--", label=f"frozen, {horizon} ahead")
    ax.set_ylabel(f"{quantity} [{unit}]")
    legend_outside(ax)
    ax = axes[1]
    ax.plot(shifted, record["adapted_error_h"], color="tab:blue", lw=0.8, label="adapted")
    ax.plot(shifted, record["frozen_error_h"], color="tab:red", lw=0.8, label="frozen")
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.set_ylabel(f"{horizon}-step prediction error [{unit}]")
    ax.set_xlabel("time of day [h]")
    legend_outside(ax)
    for a in axes:
        a.grid(alpha=0.3)
    save_figure(fig, path)


def plot_prediction(frame: pd.DataFrame, path: str | Path, horizon: int, quantity: str, unit: str) -> list[Path]:
    """A model against the measurements: the measured output, the free run and the
    prediction ``horizon`` samples ahead (each at the time it predicts), and both errors
    below; ``frame`` has ``time_s``, ``segment``, ``y``, ``free_run`` and ``pred_h``."""
    fig, axes = subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True,
                         gridspec_kw={"height_ratios": [2, 1]})
    hours = frame["time_s"].to_numpy() / 3600.0
    breaks = np.flatnonzero(np.diff(frame["segment"].to_numpy()) != 0) + 1  # no line across segments

    def line(ax: Axes, y: np.ndarray, **kw) -> None:
        for i, (h, v) in enumerate(zip(np.split(hours, breaks), np.split(y, breaks))):
            ax.plot(h, v, **(kw if i == 0 else {k: x for k, x in kw.items() if k != "label"}))

    ax = axes[0]
    line(ax, frame["y"].to_numpy(), color="k", lw=1.0, label="measured")
    line(ax, frame["free_run"].to_numpy(), color="tab:red", lw=0.9, label="free run")
    line(ax, frame["pred_h"].to_numpy(), color="tab:blue", lw=0.8, ls="--", label=f"{horizon} samples ahead")
    ax.set_ylabel(f"{quantity} [{unit}]")
    legend_outside(ax)
    ax = axes[1]
    line(ax, (frame["free_run"] - frame["y"]).to_numpy(), color="tab:red", lw=0.8, label="free run")
    line(ax, (frame["pred_h"] - frame["y"]).to_numpy(), color="tab:blue", lw=0.8, label=f"{horizon} samples ahead")
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.set_ylabel(f"prediction error [{unit}]")
    ax.set_xlabel("time of day [h]")
    legend_outside(ax)
    for a in axes:
        a.grid(alpha=0.3)
    return save_figure(fig, path)
