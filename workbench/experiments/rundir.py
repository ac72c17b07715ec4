"""A run's output directory: log.mcap, signals.parquet, figure.svg and .png, metrics.json, config.json.

Written whole or not at all (:func:`workbench.io.atomic.atomic_directory`).

Examples
--------
>>> import tempfile, pathlib
>>> from dataclasses import replace
>>> from workbench.experiments.closed_loop import run_experiment
>>> from workbench.sim.scenarios import get_scenario
>>> result = run_experiment(replace(get_scenario("paper-5.1"), end="12:05"), "pi-ff")
>>> out = write_run(result, pathlib.Path(tempfile.mkdtemp()) / "run")
>>> sorted(p.name for p in out.iterdir())
['.workbench-output.json', 'config.json', 'figure.png', 'figure.svg', 'log.mcap', 'metrics.json', 'signals.parquet']
"""

from __future__ import annotations

from pathlib import Path

from workbench.io.atomic import atomic_directory
from workbench.io.mcap_log import topics_for, write_mcap
from workbench.io.plots import plot_run
from workbench.sim.runner import RunResult
from workbench.io.strict_json import dumps

__all__ = ["write_run"]


def write_run(result: RunResult, out_dir: str | Path) -> Path:
    """Write the run's files into ``out_dir`` (replacing a previous run there)."""
    out_dir = Path(out_dir)
    s = result.scenario
    with atomic_directory(out_dir, marker="run") as tmp:
        write_mcap(
            tmp / "log.mcap", result.signals, topics_for(list(result.signals.columns)), s.date,
            metadata={"run": {"config": result.config}, "metrics": result.metrics},
        )
        result.signals.to_parquet(tmp / "signals.parquet", index=False)
        windows = [(f.start_s, f.end_s, f.label) for f in s.faults]
        plot_run(result.signals, tmp / "figure.png", f"{s.name} ({s.date}) — {result.controller}", windows, s.t_out_max_c)
        (tmp / "metrics.json").write_text(dumps(result.metrics, indent=2) + "\n")
        (tmp / "config.json").write_text(dumps(result.config, indent=2) + "\n")
    return out_dir
