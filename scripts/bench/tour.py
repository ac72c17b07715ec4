"""Benchmark: the README's tour, command by command, as a user types it.

Each command of the tour runs in a fresh directory that holds (as links) the project's
``datasets/`` and ``checkpoints/``, through ``bash`` (so its brace expansion and
redirection are the shell's), with ``--json`` added to read what it reports. Per command:
its wall time (process start included) and the lines the README prints under it, made from
that JSON. ``scripts/bench_table.py --update README.md`` writes the tour from this output.
Prints one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from _common import ROOT, emit  # noqa: E402


def _n(value: float, digits: int = 4) -> str:
    return f"{value:.{digits}g}"


def _run_metrics(keys: str) -> Callable[[Any], list[str]]:
    """``key value unit`` for each metric key of a ``run`` report."""
    units = {"_c_h": "°C·h", "_c": "°C"}

    def lines(report: Any) -> list[str]:
        m = report["metrics"]
        parts = []
        for key in keys.split():
            unit = next(u for suffix, u in units.items() if key.endswith(suffix))
            parts.append(f"{key} {_n(m[key])} {unit}")
        return [", ".join(parts)]
    return lines


def _compare(report: Any) -> list[str]:
    iae = ", ".join(f"{c['controller']} {c['iae_c_h']:.2f}" for c in report["controllers"])
    return [f"IAE {iae} °C·h"]


def _faulted_day(report: Any) -> list[str]:
    m = report["metrics"]
    alarms = round(m["false_alarm_fraction"] * m["n_samples"])
    return [f"sensor_fault_true_mae_c {_n(m['sensor_fault_true_mae_c'], 3)} °C, "
            f"{'no false alarm' if alarms == 0 else f'false alarms on {alarms} samples'},",
            f"reconnection_dip_c {_n(m['reconnection_dip_c'], 3)} °C"]


def _drawn_plant(report: Any) -> list[str]:
    m = report["metrics"]
    alarms = round(m["false_alarm_fraction"] * m["n_samples"])
    return [f"iae_c_h {_n(m['iae_c_h'])} °C·h, {alarms} of {m['n_samples']} samples alarmed"]


def _train(report: Any) -> list[str]:
    return [f"val_free_run_rmse {_n(report['val_free_run_rmse'])} °C "
            f"(best at iteration {report['best_iteration']}, then early stopping)"]


def _evaluate(report: Any) -> list[str]:
    return [f"free_run_rmse {_n(report['free_run_rmse'])} °C, {report['horizon']} samples ahead "
            f"{_n(report['horizon_rmse'])} °C on the new days"]


def _adapt(report: Any) -> list[str]:
    return [f"{report['horizon']} samples ahead: adapted {_n(report['adapted']['horizon_rmse'])} °C, "
            f"frozen {_n(report['frozen']['horizon_rmse'])} °C"]


def _classifier(report: Any) -> list[str]:
    lo, hi = report["macro_f1_ci95"]
    return [f"macro_f1 {report['macro_f1']:.4f} ({lo:.3f} to {hi:.3f}) on a shipped set of realistic plants"]


@dataclass(frozen=True)
class Step:
    """One command of the tour: its lines as shown, what it does, what it printed."""

    lines: tuple[str, ...]
    note: str = ""
    printed: Callable[[Any], list[str]] | None = None
    #: add ``--json`` (off for a command whose JSON is redirected to a file)
    add_json: bool = True


TOUR = (
    Step(("workbench scenarios",),
         "the paper's three experiments, a soiling event and a cloudy day"),
    Step(("workbench run paper-5.2 --controller nmpc-oc",), "the adaptive NMPC with offset compensation, 4 h",
         _run_metrics("iae_c_h max_t_out_c")),
    Step(("workbench compare paper-5.2 --controllers pi-ff nmpc-fixed nmpc-oc",),
         "an overlay (comparison.svg) and a bar chart of the metrics", _compare),
    Step(("workbench run paper-5.3 --controller nmpc-oc --diagnosis on",), "the faulted day (make demo's run)",
         _faulted_day),
    Step(("workbench compare paper-5.2 --plant drifted --controllers nmpc-fixed nmpc",),
         "dirty mirrors, worn insulation: the adaptive controller against the frozen one", _compare),
    Step(("workbench plant show realistic --json > my-field.json",), "a field that is not the model, as a file",
         add_json=False),
    Step(("workbench run paper-5.1 --plant my-field.json --diagnosis on",), "a plant drawn from it (docs/plants.md)",
         _drawn_plant),
    Step(("workbench make-dataset --days 2 --seed 7 --out runs/ds",), "two new simulated days"),
    Step(("workbench train --data datasets/acurex-sim/day_00{0,1,2,3,4}.parquet \\",
          "  --val-data datasets/acurex-sim/day_005.parquet --output t_out_c --out runs/model.pt \\",
          '  --inputs flow_cmd_l_s irradiance_w_m2 "irr_per_flow=irradiance_w_m2/flow_cmd_l_s" t_in_c'),
         "defaults", _train),
    Step(("workbench evaluate --checkpoint runs/model.pt --data runs/ds/day_000.parquet runs/ds/day_001.parquet",),
         "", _evaluate),
    Step(("workbench adapt --checkpoint checkpoints/acurex-physics-volume.pt --data datasets/acurex-sim/day_005.parquet",),
         "", _adapt),
    Step(("workbench eval-classifier --checkpoint checkpoints/classifier-recurrent.pt --data datasets/faultset-realistic",),
         "", _classifier),
    Step(("workbench campaign --list",), "the shipped Monte Carlo and tuning campaigns"),
)


def run_step(step: Step, cwd: Path, env: dict) -> dict:
    command = " ".join(line.rstrip("\\").strip() for line in step.lines)
    if step.add_json:
        command += " --json"
    t0 = time.perf_counter()
    proc = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"tour: `{command}` failed ({proc.returncode}): {proc.stderr[-2000:]}")
    printed = step.printed(json.loads(proc.stdout)) if step.printed else []
    return {"lines": list(step.lines), "note": step.note, "wall_s": wall, "printed": printed}


def main() -> None:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        for name in ("datasets", "checkpoints"):
            (cwd / name).symlink_to(ROOT / name)
        commands = [run_step(step, cwd, env) for step in TOUR]
    emit("tour", {"commands": commands, "total_wall_s": sum(c["wall_s"] for c in commands)})


if __name__ == "__main__":
    main()
