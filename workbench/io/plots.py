"""Figures laid out like the paper's (Cardoso et al., Figs. 5–7): outlet temperature and
reference; flow per loop; inlet temperature; irradiance; fault windows shaded.

Examples
--------
>>> import tempfile, pathlib
>>> png = pathlib.Path(tempfile.mkdtemp()) / "confusion.png"
>>> plot_confusion([[3, 1], [0, 4]], ["none", "fault"], png, "example")
>>> png.stat().st_size > 0
True
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from workbench.io.atomic import atomic_path  # noqa: E402

__all__ = ["plot_run", "plot_replay", "plot_confusion", "plot_campaign"]


def plot_run(
    signals: pd.DataFrame,
    path: str | Path,
    title: str,
    fault_windows: Sequence[tuple[float, float, str]] = (),
    t_out_max_c: float = 305.0,
) -> None:
    """Write the paper-style four-panel figure of a run as a PNG (atomically).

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
    fig, axes = plt.subplots(6 if diag else 4, 1, figsize=(9, 14 if diag else 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(hours, signals["reference_c"], "k--", lw=1.2, label="reference")
    ax.plot(hours, signals["t_out_c"], color="tab:red", lw=0.8, label="outlet (measured)")
    if "t_out_true_c" in signals:
        ax.plot(hours, signals["t_out_true_c"], color="tab:blue", lw=1.0, label="outlet (true)")
    ax.axhline(t_out_max_c, color="grey", lw=0.8, ls=":", label=f"limit {t_out_max_c:.0f} °C")
    ax.set_ylabel("outlet T [°C]")
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    ax = axes[1]
    ax.plot(hours, signals["flow_cmd_l_s"], color="tab:green", lw=1.0, label="u (command, per loop)")
    ax.plot(hours, signals["loop_flow_l_s"], color="tab:olive", lw=0.8, ls="--", label="flow per open loop")
    ax.set_ylabel("flow per loop [l/s]")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    ax.plot(hours, signals["t_in_c"], color="tab:purple", lw=0.8, label="inlet (measured)")
    if "t_in_true_c" in signals:
        ax.plot(hours, signals["t_in_true_c"], color="tab:pink", lw=1.0, ls="--", label="inlet (true)")
    ax.set_ylabel("inlet T [°C]")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[3]
    ax.plot(hours, signals["irradiance_w_m2"], color="tab:orange", lw=0.8)
    ax.set_ylabel("irradiance [W/m²]")
    if diag:
        ax = axes[4]
        ax.plot(hours, signals["ctrl_res_innovation"].clip(-20, 20), lw=0.8, label="innovation [σ] (clipped ±20)")
        ax.plot(hours, signals["ctrl_res_energy_balance_c"], lw=0.8, label="energy balance [°C]")
        ax.plot(hours, 10 * signals["ctrl_res_flow_l_s"], lw=0.8, label="flow ×10 [l/s]")
        ax.set_ylabel("residuals")
        ax.legend(fontsize=7, loc="upper right")
        ax = axes[5]
        ax.step(hours, signals["ctrl_diag_class"], where="post", color="k", lw=1.0, label="isolated class")
        ax.set_ylabel("isolated class")
        ax.set_yticks(range(5))
        ax.set_ylim(-0.3, 4.3)
        twin = ax.twinx()
        twin.plot(hours, signals["ctrl_diag_bias_t_out_c"], color="tab:red", lw=0.8, label="outlet bias [°C]")
        twin.plot(hours, signals["ctrl_diag_bias_t_in_c"], color="tab:purple", lw=0.8, label="inlet bias [°C]")
        twin.set_ylabel("sensor bias estimate [°C]")
        twin.legend(fontsize=7, loc="upper left")
        ax.text(1.0, 0.02, "classes: 0 none, 1 outlet sensor, 2 inlet sensor, 3 actuator, 4 parameter",
                transform=ax.transAxes, fontsize=6, ha="right")
    axes[-1].set_xlabel("local time [h]")
    for start, end, label in fault_windows:
        for i, a in enumerate(axes):
            a.axvspan(start / 3600.0, end / 3600.0, color="tab:red", alpha=0.12, lw=0)
        axes[0].text(start / 3600.0, axes[0].get_ylim()[1], label, fontsize=6, rotation=90, va="top", ha="right")
    for a in axes:
        a.grid(alpha=0.3)
    axes[0].set_title(title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_replay(record: pd.DataFrame, path: str | Path, horizon: int, ylabel: str) -> None:
    """Measured against predicted output (one step and ``horizon`` ahead), and the horizon errors."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    hours = record["time_s"].to_numpy() / 3600.0
    shifted = record.groupby("segment")["time_s"].shift(-horizon).to_numpy() / 3600.0
    ax = axes[0]
    ax.plot(hours, record["y"], "k", lw=1.0, label="measured")
    ax.plot(shifted, record["adapted_pred_h"], color="tab:blue", lw=0.8, label=f"adapted, {horizon} ahead")
    ax.plot(shifted, record["frozen_pred_h"], color="tab:red", lw=0.8, ls="--", label=f"frozen, {horizon} ahead")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(shifted, record["adapted_error_h"], color="tab:blue", lw=0.8, label="adapted")
    ax.plot(shifted, record["frozen_error_h"], color="tab:red", lw=0.8, label="frozen")
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.set_ylabel(f"{horizon}-step error")
    ax.set_xlabel("time [h]")
    ax.legend(fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_confusion(matrix: Sequence[Sequence[int]], classes: Sequence[str], path: str | Path, title: str) -> None:
    """Row-normalised confusion matrix (true class down, predicted across) as a PNG."""
    import numpy as np

    cm = np.asarray(matrix, dtype=float)
    rows = cm.sum(axis=1, keepdims=True)
    norm = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
    fig, ax = plt.subplots(figsize=(8, 7), constrained_layout=True)
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(classes)), classes, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(classes)), classes, fontsize=7)
    for i in range(len(classes)):
        for j in range(len(classes)):
            if cm[i, j]:
                ax.text(j, i, f"{int(cm[i, j])}", ha="center", va="center", fontsize=6,
                        color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.04)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_campaign(report: dict, path: str | Path,
                  metrics: Sequence[str] = ("iae_c_h", "max_t_out_c", "sensor_fault_true_mae_c", "false_alarm_fraction")) -> None:
    """Metric distributions of a campaign report: per fault kind, per controller, the median
    (marker) and the 5th–95th percentile range (bar), one panel per metric."""
    import numpy as np

    rows = report["table"]
    metrics = [m for m in metrics if rows and m in rows[0]["metrics"]]
    kinds = list(dict.fromkeys(r["fault_kind"] for r in rows))
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(len(metrics), 1, figsize=(max(8, 0.7 * len(kinds) + 3), 2.6 * len(metrics) + 0.3 * len(labels)),
                             sharex=True, constrained_layout=True, squeeze=False)
    width = 0.8 / max(len(labels), 1)
    for ax, metric in zip(axes[:, 0], metrics):
        for j, label in enumerate(labels):
            xs, med, lo, hi = [], [], [], []
            for r in rows:
                s = r["metrics"][metric]
                if r["controller"] == label and s["n"]:
                    xs.append(kinds.index(r["fault_kind"]) - 0.4 + (j + 0.5) * width)
                    med.append(s["median"])
                    lo.append(s["median"] - s["p5"])
                    hi.append(s["p95"] - s["median"])
            if xs:
                ax.errorbar(xs, med, yerr=np.array([lo, hi]), fmt="o", ms=4, capsize=2, lw=1, label=label, color=f"C{j}")
        unit = report.get("units", {}).get(metric, "")
        ax.set_ylabel(f"{metric}\n[{unit}]" if unit else metric, fontsize=8)
        ax.grid(alpha=0.3)
    legend: dict = {}
    for ax in axes[:, 0]:
        for h, n in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(n, h)
    names = [n for n in labels if n in legend]
    handles = [legend[n] for n in names]
    fig.legend(handles, names, loc="outside lower center", fontsize=7, ncol=1 if max(map(len, labels)) > 30 else len(labels))
    axes[0, 0].set_title(f"campaign {report.get('campaign')}: median and 5–95 % range", fontsize=9)
    axes[-1, 0].set_xticks(range(len(kinds)), kinds, rotation=45, ha="right", fontsize=7)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
