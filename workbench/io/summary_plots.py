"""Figures that summarise many runs or cases: controllers compared on one day, a campaign's
metric distributions, a classifier's confusion matrix and per-class F1. Each is written
as SVG beside a 200-dpi PNG (:func:`workbench.io.figures.save_figure`).

Examples
--------
>>> import tempfile, pathlib
>>> png = pathlib.Path(tempfile.mkdtemp()) / "confusion.png"
>>> files = plot_confusion([[3, 1], [0, 4]], ["none", "fault"], png, "example", f1=[0.86, 0.89])
>>> sorted(p.name for p in files)
['confusion.png', 'confusion.svg']
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from workbench.io.figures import legend_outside, metric_label, save_figure, subplots

__all__ = ["plot_comparison", "plot_comparison_metrics", "plot_confusion", "plot_campaign"]


def plot_comparison(runs: Mapping[str, pd.DataFrame], path: str | Path, title: str) -> list[Path]:
    """Controllers on the same day, overlaid: true outlet temperature with the reference
    above, the delivered flow per loop below; ``runs`` maps a controller's label to its
    signals (the runner's table)."""
    fig, axes = subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True,
                         gridspec_kw={"height_ratios": [3, 2]})
    first = next(iter(runs.values()))
    hours = first["time_s"].to_numpy() / 3600.0
    axes[0].plot(hours, first["reference_c"], "k--", lw=1.2, label="reference")
    for i, (label, signals) in enumerate(runs.items()):
        h = signals["time_s"].to_numpy() / 3600.0
        axes[0].plot(h, signals["t_out_true_c"], color=f"C{i}", lw=0.9, label=label)
        axes[1].plot(h, signals["loop_flow_l_s"], color=f"C{i}", lw=0.9, label=label)
    axes[0].set_ylabel("true outlet temperature [°C]")
    axes[1].set_ylabel("oil flow per loop [l/s]")
    axes[1].set_xlabel("local time of day [h]")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
        legend_outside(ax)
    return save_figure(fig, path)


def plot_comparison_metrics(rows: Sequence[Mapping], keys: Sequence[str], path: str | Path,
                            title: str) -> list[Path]:
    """One bar chart per metric of ``keys``, a bar per controller (``rows``: dicts with
    ``controller`` and the metrics); a metric a controller lacks is left out."""
    keys = [k for k in keys if any(np.isfinite(float(r.get(k, np.nan))) for r in rows if r.get(k) is not None)]
    cols = min(3, len(keys)) or 1
    n_rows = max(1, -(-len(keys) // cols))
    fig, axes = subplots(n_rows, cols, figsize=(4.2 * cols, 2.8 * n_rows), constrained_layout=True,
                         squeeze=False)
    labels = [str(r["controller"]) for r in rows]
    for ax, key in zip(axes.flat, keys):
        values = [float(r[k]) if r.get(k) is not None else np.nan for r in rows for k in [key]]
        ax.bar(range(len(rows)), values, color=[f"C{i}" for i in range(len(rows))])
        ax.set_xticks(range(len(rows)), labels, rotation=30, ha="right", fontsize=7)
        ax.set_ylabel(metric_label(key), fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(keys):]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def plot_confusion(matrix: Sequence[Sequence[int]], classes: Sequence[str], path: str | Path, title: str,
                   f1: Sequence[float] | None = None) -> list[Path]:
    """Row-normalised confusion matrix (true class down, predicted across) and, with ``f1``,
    each class's F1 score beside it."""
    cm = np.asarray(matrix, dtype=float)
    rows = cm.sum(axis=1, keepdims=True)
    norm = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
    if f1 is None:
        fig, ax = subplots(figsize=(8, 7), constrained_layout=True)
    else:
        fig, (ax, bar) = subplots(1, 2, figsize=(11, 7), constrained_layout=True,
                                  gridspec_kw={"width_ratios": [4, 1.3]})
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(classes)), classes, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(classes)), classes, fontsize=7)
    for i in range(len(classes)):
        for j in range(len(classes)):
            if cm[i, j]:
                ax.text(j, i, f"{int(cm[i, j])}", ha="center", va="center", fontsize=6,
                        color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted class")
    ax.set_ylabel("true class")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.04, label="share of the true class's samples")
    if f1 is not None:
        scores = np.array([np.nan if v is None else float(v) for v in f1])
        bar.barh(range(len(classes)), np.nan_to_num(scores), color="tab:blue")
        bar.set_yticks(range(len(classes)), classes, fontsize=7)
        bar.invert_yaxis()
        bar.set_xlim(0, 1)
        bar.set_xlabel("F1 score per class")
        bar.grid(alpha=0.3, axis="x")
    return save_figure(fig, path)


def plot_campaign(report: dict, path: str | Path,
                  metrics: Sequence[str] = ("iae_c_h", "max_t_out_c", "sensor_fault_true_mae_c",
                                            "false_alarm_fraction")) -> list[Path]:
    """Metric distributions of a campaign report: per fault kind, per controller, the median
    (marker) and the 5th–95th percentile range (bar), one panel per metric."""
    rows = report["table"]
    metrics = [m for m in metrics if rows and m in rows[0]["metrics"]]
    kinds = list(dict.fromkeys(r["fault_kind"] for r in rows))
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = subplots(len(metrics), 1, figsize=(max(8, 0.7 * len(kinds) + 3), 2.6 * len(metrics) + 0.3 * len(labels)),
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
        ax.set_ylabel(metric_label(metric, report.get("units", {}).get(metric)), fontsize=8)
        ax.grid(alpha=0.3)
    legend: dict = {}
    for ax in axes[:, 0]:
        for h, n in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(n, h)
    names = [n for n in labels if n in legend]
    fig.legend([legend[n] for n in names], names, loc="outside lower center", fontsize=7,
               ncol=1 if max(map(len, labels)) > 30 else len(labels))
    axes[0, 0].set_title(f"campaign {report.get('campaign')}: median and 5–95 % range", fontsize=9)
    axes[-1, 0].set_xticks(range(len(kinds)), kinds, rotation=45, ha="right", fontsize=7)
    axes[-1, 0].set_xlabel("fault kind")
    return save_figure(fig, path)
