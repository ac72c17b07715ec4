"""Campaign reports: distributions of run metrics per controller and fault kind.

For every controller label and fault kind (and all kinds together) the report gives, of
each metric, the median and the 5th and 95th percentiles over the campaign's successful
jobs (NaNs — e.g. ``sensor_fault_true_mae_c`` of a run without a sensor fault — are left
out, and ``n`` says how many values remain). It is written beside the jobs as
``report.json``, ``report.md`` and ``report.svg`` / ``report.png``.

Examples
--------
>>> report = {"metrics": {"iae_c_h": "°C·h"}, "table": [{"controller": "pi-ff", "fault_kind": "all",
...           "jobs": 3, "metrics": {"iae_c_h": {"n": 3, "median": 17.8, "p5": 16.0, "p95": 19.0}}}]}
>>> print(pivot_markdown(report, "iae_c_h").splitlines()[2])
| faults (jobs) | pi-ff |
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from workbench.experiments.campaign import MANIFEST, load_results
from workbench.io.atomic import atomic_path
from workbench.io.strict_json import dumps
from workbench.io.summary_plots import plot_campaign

__all__ = ["REPORT_METRICS", "ALL_KINDS", "MIN_JOBS_FOR_PERCENTILES", "campaign_report", "few_jobs_rows", "report_markdown",
           "pivot_markdown", "write_report"]

#: Metrics reported, with their units, in the order of the tables.
REPORT_METRICS = {
    "iae_c_h": "°C·h",
    "rmse_c": "°C",
    "max_t_out_c": "°C",
    "time_above_305_s": "s",
    "sensor_fault_true_mae_c": "°C",
    "energy_mwh": "MWh",
    "false_alarm_fraction": "",
    "fault_detected": "",
}
ALL_KINDS = "all"


def _stats(values: pd.Series) -> dict[str, Any]:
    v = values.to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"n": 0, "median": None, "p5": None, "p95": None}
    p5, med, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(len(v)), "median": float(med), "p5": float(p5), "p95": float(p95)}


def _with_variant_names(ok: pd.DataFrame) -> pd.DataFrame:
    """Name each controller variant: its label, plus the swept settings when a label has several."""
    ok = ok.copy()
    varying: dict[str, set[str]] = {}
    for label in set(ok["controller"]):
        sets = [json.loads(o) for o in set(ok.loc[ok["controller"] == label, "options"])]
        keys = {k for d in sets for k in d}
        varying[label] = {k for k in keys if len({json.dumps(d.get(k)) for d in sets}) > 1}

    def name(label: str, opts: str) -> str:
        keys = sorted(varying[label])
        if not keys:
            return label
        d = json.loads(opts)
        return f"{label} [" + ", ".join(f"{k}={d.get(k)}" for k in keys) + "]"

    ok["controller"] = [name(label, o) for label, o in zip(ok["controller"], ok["options"])]
    return ok


def campaign_report(out_dir: str | Path) -> dict[str, Any]:
    """The report of a campaign directory as a dict (see the module docstring)."""
    out_dir = Path(out_dir)
    manifest = json.loads((out_dir / MANIFEST).read_text()) if (out_dir / MANIFEST).exists() else {}
    df = load_results(out_dir)
    status = df["status"].value_counts().to_dict()
    ok = _with_variant_names(df[df["status"] == "ok"])
    rows = []
    if len(ok):
        metrics = [m for m in REPORT_METRICS if m in ok]
        for label in dict.fromkeys(ok["controller"]):
            mine = ok[ok["controller"] == label]
            kinds = [ALL_KINDS] + sorted(set(mine["fault_kind"]))
            for kind in kinds:
                part = mine if kind == ALL_KINDS else mine[mine["fault_kind"] == kind]
                rows.append({"controller": label, "fault_kind": kind, "jobs": int(len(part)),
                             "metrics": {m: _stats(part[m]) for m in metrics}})
    failed = df[df["status"] == "failed"]
    return {
        "campaign": manifest.get("name"),
        "jobs": int(len(df)),
        "status": {k: int(v) for k, v in status.items()},
        "failed": [{"job_id": r.job_id, "controller": r.controller, "error": r.error} for r in failed.itertuples()],
        "units": REPORT_METRICS,
        "table": rows,
    }


#: Jobs below which a row's 5th and 95th percentiles are flagged as resting on too few.
MIN_JOBS_FOR_PERCENTILES = 10


def _cell(stat: dict[str, Any]) -> str:
    if not stat["n"]:
        return "–"
    fmt = (lambda x: f"{x:.3g}") if abs(stat["p95"]) < 10 else (lambda x: f"{x:.1f}")
    return f"{fmt(stat['median'])} [{fmt(stat['p5'])}, {fmt(stat['p95'])}]"


def report_markdown(report: dict[str, Any], metrics: tuple[str, ...] | None = None) -> str:
    """A markdown table: median [p5, p95] of each metric per controller and fault kind."""
    metrics = metrics or tuple(m for m in REPORT_METRICS if report["table"] and m in report["table"][0]["metrics"])
    head = ["controller", "faults", "jobs"] + [f"{m} [{REPORT_METRICS[m]}]" if REPORT_METRICS[m] else m for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in report["table"]:
        cells = [row["controller"], row["fault_kind"], str(row["jobs"])]
        cells += [_cell(row["metrics"][m]) if m in row["metrics"] else "–" for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    counts = ", ".join(f"{v} {k}" for k, v in sorted(report["status"].items()))
    few = few_jobs_rows(report)
    note = (f"\n**Warning**: {len(few)} of {len(report['table'])} rows rest on fewer than {MIN_JOBS_FOR_PERCENTILES} "
            "jobs; their 5th and 95th percentiles are little more than the extremes.\n") if few else ""
    return (f"Campaign `{report['campaign']}`: {report['jobs']} jobs ({counts}). "
            "Each cell: median [5th, 95th percentile].\n\n" + "\n".join(lines) + "\n" + note)


def few_jobs_rows(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows of the report whose percentiles rest on fewer than
    :data:`MIN_JOBS_FOR_PERCENTILES` jobs."""
    return [row for row in report["table"] if row["jobs"] < MIN_JOBS_FOR_PERCENTILES]


def pivot_markdown(report: dict[str, Any], metric: str) -> str:
    """Medians of one metric: a row per fault kind, a column per controller (paired cases)."""
    labels = list(dict.fromkeys(r["controller"] for r in report["table"]))
    kinds = list(dict.fromkeys(r["fault_kind"] for r in report["table"]))
    cell = {(r["fault_kind"], r["controller"]): r for r in report["table"]}
    unit = REPORT_METRICS.get(metric, "")
    lines = [f"| faults (jobs) | {' | '.join(labels)} |", "|" + "---|" * (len(labels) + 1)]
    for kind in kinds:
        rows = [cell.get((kind, label)) for label in labels]
        jobs = max((r["jobs"] for r in rows if r), default=0)
        vals = []
        for r in rows:
            stat = r["metrics"].get(metric) if r else None
            vals.append(f"{stat['median']:.3g}" if stat and stat["n"] else "–")
        lines.append(f"| {kind} ({jobs}) | " + " | ".join(vals) + " |")
    return f"Median {metric}{f' [{unit}]' if unit else ''}:\n\n" + "\n".join(lines) + "\n"


def write_report(out_dir: str | Path) -> dict[str, Any]:
    """Compute the report and write report.json, report.md and report.svg / report.png into ``out_dir``."""

    out_dir = Path(out_dir)
    report = campaign_report(out_dir)
    with atomic_path(out_dir / "report.json") as tmp:
        tmp.write_text(dumps(report, indent=1) + "\n")
    with atomic_path(out_dir / "report.md") as tmp:
        pivots = [pivot_markdown(report, m) for m in ("iae_c_h", "max_t_out_c", "sensor_fault_true_mae_c")
                  if report["table"] and m in report["table"][0]["metrics"]]
        tmp.write_text("\n".join([report_markdown(report), *pivots]))
    if report["table"]:
        plot_campaign(report, out_dir / "report.png")
    return report
