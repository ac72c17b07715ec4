"""Commands on closed-loop runs: ``scenarios``, ``run``, ``compare`` and ``log``."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from workbench.cli.common import output_options, overwrite_option, plant_option, print_json, print_table, progress_bar
from workbench.cli.common import seed
from workbench.control.mpc import DEFAULT_MPC_PRESET, MPC_PRESETS
from workbench.control.registry import CONTROLLER_NAMES, DEFAULT_P_OPTICS0, DEFAULT_P_WW0
from workbench.estimation.dual_ukf_config import ADAPTED_CHOICES
from workbench.experiments.closed_loop import build_controller, run_experiment
from workbench.experiments.rundir import write_run
from workbench.io.atomic import atomic_path
from workbench.io.mcap_log import read_mcap
from workbench.io.output import check_output_dir, check_output_file, write_marker
from workbench.io.strict_json import dumps
from workbench.io.summary_plots import plot_comparison, plot_comparison_metrics
from workbench.io.tables import write_table
from workbench.loop import Controller
from workbench.signals import clock_s
from workbench.sim.plant_spec import PlantSpec, load_plant
from workbench.sim.scenarios import SCENARIOS, Scenario, get_scenario

__all__ = ["register", "solve_stats"]


def cmd_scenarios(args: argparse.Namespace) -> int:
    items = [
        {"name": s.name, "date": s.date, "start": s.start, "end": s.end, "faults": len(s.faults),
         "cloudiness": s.weather.cloudiness, "description": s.description}
        for s in SCENARIOS.values()
    ]
    if args.json:
        print_json(items)
    else:
        width = max(len(it["name"]) for it in items)
        for it in items:
            print(f"{it['name']:<{width}} {it['date']} {it['start']}-{it['end']}  {it['description']}")
    return 0


def _settings(args: argparse.Namespace, name: str) -> dict[str, Any]:
    """The registry settings of the NMPC options of ``run``/``compare`` (none for the others)."""
    if not name.startswith("nmpc"):
        return {}
    settings = {"checkpoint": args.checkpoint, "adapted": args.adapted, "p_ww0": args.pww, "mu": args.mu, "mpc": args.mpc,
                "mpc.horizon_p": args.horizon_p, "mpc.control_m": args.control_m, "mpc.reference_preview": args.preview}
    return {k: v for k, v in settings.items() if v is not None}


def _controller(args: argparse.Namespace, name: str, scenario: Scenario, plant: PlantSpec) -> Controller:
    return build_controller(name, scenario, args.seed, _settings(args, name), plant=plant)


def cmd_run(args: argparse.Namespace) -> int:
    scenario = get_scenario(args.scenario)
    plant = load_plant(args.plant)
    changes: dict[str, Any] = {}
    if args.start:
        changes["start"] = args.start
    if args.end:
        changes["end"] = args.end
    if args.profile:
        changes["weather"] = replace(scenario.weather, logged_profile=str(args.profile))
    if args.start and clock_s(args.start) < clock_s(scenario.reference[0][0]):
        # an earlier start holds the first reference from the new start on
        changes["reference"] = ((args.start, scenario.reference[0][1]),) + scenario.reference[1:]
    if changes:
        start, end = clock_s(changes.get("start", scenario.start)), clock_s(changes.get("end", scenario.end))
        # a shortened run keeps the faults that fall in its window
        changes["faults"] = tuple(f for f in scenario.faults if f.start_s < end and f.end_s > start)
        scenario = replace(scenario, **changes)
    ctrl = _controller(args, args.controller or scenario.controller, scenario, plant)
    controller = str(ctrl.name)
    suffix = "-diag" if args.diagnosis == "on" else ""
    out = Path(args.out) if args.out is not None else Path("runs") / f"{scenario.name}-{controller.replace('+', '-')}{suffix}"
    check_output_dir(out, "run", args.overwrite)
    with progress_bar(not args.no_progress, f"{scenario.name} [{controller}]", "sample") as progress:
        result = run_experiment(scenario, ctrl, seed=args.seed, diagnosis=args.diagnosis == "on", plant=plant,
                                progress=progress)
    write_run(result, out)
    report = {"scenario": scenario.name, "controller": controller, "diagnosis": args.diagnosis, "seed": args.seed,
              "plant": plant.name, "out": str(out), "metrics": result.metrics}
    if args.json:
        print_json(report)
    else:
        diag = ", diagnosis on" if args.diagnosis == "on" else ""
        on_plant = "" if plant.name == "nominal" else f" on plant {plant.name}"
        print(f"{scenario.name} with {controller}{diag}{on_plant} (seed {args.seed}) -> {out}/")
        print_table(result.metrics)
    return 0


def solve_stats(signals: pd.DataFrame) -> dict[str, float]:
    """Solve-time statistics [ms] and flagged solves of an NMPC run (empty for other controllers)."""
    if "ctrl_solve_ms" not in signals:
        return {}
    solve = signals["ctrl_solve_ms"].to_numpy()
    solver = signals["ctrl_solver_ms"].to_numpy()
    return {
        "solve_ms_median": float(np.median(solve)), "solve_ms_p95": float(np.percentile(solve, 95)),
        "solve_ms_max": float(solve.max()), "solver_ms_median": float(np.median(solver)),
        "flagged_solves": int((signals["ctrl_mpc_ok"] < 0.5).sum()),
    }


#: Columns of the comparison table.
COMPARE_KEYS = ["iae_c_h", "iae_at_flow_limit_c_h", "rmse_c", "settled_mae_c", "max_t_out_c", "time_above_305_s",
                "energy_mwh", "flow_total_variation_l_s", "solve_ms_median", "solve_ms_p95", "solver_ms_median",
                "flagged_solves"]


#: Metrics of the comparison's bar chart.
COMPARE_FIGURE_KEYS = ["iae_c_h", "rmse_c", "settled_mae_c", "max_t_out_c", "energy_mwh", "flow_total_variation_l_s"]


def cmd_compare(args: argparse.Namespace) -> int:
    scenario = get_scenario(args.scenario)
    plant = load_plant(args.plant)
    out = Path(args.out) if args.out is not None else Path("runs") / f"compare-{scenario.name}"
    check_output_dir(out, "compare", args.overwrite)
    rows, runs = [], {}
    controllers = [_controller(args, name, scenario, plant) for name in args.controllers]  # every name checked first
    for ctrl in controllers:
        label = str(ctrl.name)
        with progress_bar(not args.no_progress, f"{scenario.name} [{label}]", "sample") as progress:
            result = run_experiment(scenario, ctrl, seed=args.seed, plant=plant, progress=progress)
        write_run(result, out / label.replace("+", "-"))
        rows.append({"controller": label, **result.metrics, **solve_stats(result.signals)})
        runs[label] = result.signals
    keys = COMPARE_KEYS
    lines = [f"# {scenario.name} ({scenario.date}), seed {args.seed}", "",
             "| controller | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for row in rows:
        cells = [f"{row[k]:.4g}" if isinstance(row.get(k), float) else str(row.get(k, "")) for k in keys]
        lines.append(f"| {row['controller']} | " + " | ".join(cells) + " |")
    table = "\n".join(lines) + "\n"
    report = {"scenario": scenario.name, "seed": args.seed, "plant": plant.name, "out": str(out), "controllers": rows}
    write_marker(out, "compare")
    with atomic_path(out / "comparison.md") as tmp:
        tmp.write_text(table)
    with atomic_path(out / "comparison.json") as tmp:
        tmp.write_text(dumps(report, indent=2) + "\n")
    title = f"{scenario.name} ({scenario.date}), seed {args.seed}"
    plot_comparison(runs, out / "comparison.png", title)
    plot_comparison_metrics(rows, COMPARE_FIGURE_KEYS, out / "comparison-metrics.png", title)
    if args.json:
        print_json(report)
    else:
        print(table)
    return 0


def cmd_log(args: argparse.Namespace) -> int:
    if args.csv:
        check_output_file(args.csv, args.overwrite, option="--csv")
    frame, metadata, topics = read_mcap(args.file)
    summary = {
        "file": str(args.file),
        "topics": topics,
        "samples": int(len(frame)),
        "start_s": float(frame["time_s"].min()),
        "end_s": float(frame["time_s"].max()),
        "columns": list(frame.columns),
        "metadata": sorted(metadata),
    }
    if "metrics" in metadata:
        summary["metrics"] = metadata["metrics"]
    if args.csv:
        write_table(frame, args.csv)
        summary["csv"] = str(args.csv)
    if args.json:
        print_json(summary)
    else:
        print(f"{args.file}: {summary['samples']} samples, {summary['start_s']:.0f}..{summary['end_s']:.0f} s of day")
        print(f"  topics: {', '.join(topics)}")
        if "metrics" in summary:
            print_table({k: v for k, v in summary["metrics"].items()})
        if args.csv:
            print(f"  table written to {args.csv}")
    return 0


def _nmpc_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", type=Path, help="model checkpoint of the NMPC controllers "
                   "(default the shipped acurex-physics-warm.pt)")
    p.add_argument("--adapted", choices=ADAPTED_CHOICES,
                   help="what the adaptive NMPC's dual UKF estimates: all the model's weights, only its input and "
                        "output gains, or the field's optical efficiency factor (default: optics for nmpc, all for "
                        "nmpc-oc)")
    p.add_argument("--pww", type=float, help="initial covariance of the adaptive NMPC's parameter filter (default "
                   f"{DEFAULT_P_OPTICS0:g} for the optical factor, {DEFAULT_P_WW0:g} for weights)")
    p.add_argument("--mu", type=float, help="forgetting factor of the adaptive NMPC (default: the paper's)")
    paper, tuned = MPC_PRESETS["paper"], MPC_PRESETS["tuned"]
    p.add_argument("--mpc", choices=sorted(MPC_PRESETS), default=DEFAULT_MPC_PRESET,
                   help=f"NMPC settings: 'paper' (P = 10, M = 1, r(k) held over the horizon, largest move "
                        f"{paper.du_max_l_s:g} l/s per loop) or 'tuned' (P = {tuned.horizon_p}, M = {tuned.control_m}, "
                        "the known set-point schedule over the horizon, the cooling-flow clip, largest move "
                        f"{tuned.du_max_l_s:g} l/s; docs/control.md)")
    p.add_argument("--horizon-p", type=int, help="NMPC prediction horizon P [samples] (default: the --mpc preset's)")
    p.add_argument("--control-m", type=int, help="NMPC control horizon M [samples] (default: the --mpc preset's)")
    p.add_argument("--preview", action=argparse.BooleanOptionalAction, default=None,
                   help="the NMPC controllers track the scenario's known future set points over the horizon, "
                        "or (--no-preview) hold r(k) as the paper did (default: the --mpc preset's)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the commands of this module to the ``workbench`` parser."""
    names = ", ".join(CONTROLLER_NAMES)
    p = sub.add_parser("scenarios", help="list the built-in scenarios", description="List the built-in scenarios.")
    output_options(p, progress=False)
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser(
        "run", help="run a scenario in closed loop",
        description="Run a scenario (built-in name or .json file) in closed loop; write log.mcap, "
        "signals.parquet, figure.png, metrics.json and config.json into the output directory.",
    )
    p.add_argument("scenario", help="scenario name (see `workbench scenarios`) or a scenario .json file")
    p.add_argument("--controller", help=f"controller name: {names} (the oracles are performance bounds; "
                   "default: the scenario's)")
    p.add_argument("--out", help="output directory (default runs/SCENARIO-CONTROLLER)")
    p.add_argument("--seed", type=seed, default=0, help="seed of clouds and measurement noise")
    p.add_argument("--profile", type=Path, help="logged disturbance profile (CSV/parquet with time_s) to drive the plant")
    p.add_argument("--start", help="override the start, local 'HH:MM'")
    p.add_argument("--end", help="override the end, local 'HH:MM' (clouds are drawn over the run's span: "
                   "another start or end gives other clouds)")
    p.add_argument("--diagnosis", choices=["off", "on"], default="off",
                   help="fault diagnosis and accommodation around the controller")
    plant_option(p)
    _nmpc_options(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "compare", help="run several controllers on the same scenario and seed",
        description="Run controllers on the same scenario, day and seed; write each run and a table "
        "(comparison.md, comparison.json) of the metrics, solve-time statistics and flagged solves, an overlay of "
        "the controllers' outlet temperature and flow (comparison.svg/.png) and a bar chart of their metrics "
        "(comparison-metrics.svg/.png).",
    )
    p.add_argument("scenario", help="scenario name or .json file")
    p.add_argument("--controllers", nargs="+", default=["pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc"],
                   help=f"controllers ({names}); the oracles know the plant exactly and are slow: minutes per day")
    p.add_argument("--seed", type=seed, default=0, help="seed")
    p.add_argument("--out", help="output directory (default runs/compare-SCENARIO)")
    plant_option(p)
    _nmpc_options(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("log", help="summarise an MCAP log, convert it to a table",
                       description="Summarise a workbench MCAP log and optionally convert it to CSV or parquet.")
    p.add_argument("file", type=Path, help="the .mcap file")
    p.add_argument("--csv", type=Path, help="write the signals as a table (CSV, or parquet by extension)")
    output_options(p, progress=False)
    overwrite_option(p)
    p.set_defaults(func=cmd_log)
