"""The ``workbench`` command.

Every command has ``--help``; those that report have ``--json`` (the same object on stdout,
nothing else there). Errors go to stderr as ``workbench: error: ...`` with exit code 2; exit
code 0 means success.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

EXIT_USAGE = 2


class CliError(Exception):
    """An error the user can fix; printed without a traceback."""


def _print_json(obj: Any) -> None:
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    print(json.dumps(clean(obj), indent=2))


def _print_table(rows: dict[str, Any]) -> None:
    width = max(len(k) for k in rows)
    for k, v in rows.items():
        print(f"  {k:<{width}}  {v:.4g}" if isinstance(v, float) else f"  {k:<{width}}  {v}")


# Commands ------------------------------------------------------------------------------------
def cmd_scenarios(args: argparse.Namespace) -> int:
    from workbench.experiments.scenarios import SCENARIOS

    items = [
        {"name": s.name, "date": s.date, "start": s.start, "end": s.end, "faults": len(s.faults),
         "cloudiness": s.weather.cloudiness, "description": s.description}
        for s in SCENARIOS.values()
    ]
    if args.json:
        _print_json(items)
    else:
        for it in items:
            print(f"{it['name']:<11} {it['date']} {it['start']}-{it['end']}  {it['description']}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from workbench.experiments.runner import run_scenario
    from workbench.experiments.scenarios import get_scenario
    from workbench.faults.schedule import clock_s
    from workbench.io.rundir import write_run

    scenario = get_scenario(args.scenario)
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
        scenario = replace(scenario, **changes)
    ctrl = _controller(args, args.controller or scenario.controller, scenario)
    controller = _label(args.controller or scenario.controller, ctrl)
    result = run_scenario(scenario, ctrl, seed=args.seed, progress=not args.no_progress,
                          diagnosis=args.diagnosis == "on")
    suffix = "-diag" if args.diagnosis == "on" else ""
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}-{controller.replace('+', '-')}{suffix}"
    write_run(result, out)
    report = {"scenario": scenario.name, "controller": controller, "diagnosis": args.diagnosis, "seed": args.seed,
              "out": str(out), "metrics": result.metrics}
    if args.json:
        _print_json(report)
    else:
        diag = ", diagnosis on" if args.diagnosis == "on" else ""
        print(f"{scenario.name} with {controller}{diag} (seed {args.seed}) -> {out}/")
        _print_table(result.metrics)
    return 0


def _label(name: str, ctrl: Any) -> str:
    """The controller's name in reports: its own (``NAME+preview`` for an NMPC that previews
    the reference), else the name it was asked for."""
    return str(getattr(ctrl, "name", name))


#: The performance bounds ``run`` and ``compare`` accept beside the controllers: the oracle
#: with the day's disturbance forecast, and without it (workbench/experiments/oracle.py).
ORACLES = {"oracle": True, "oracle-no-forecast": False}


def _controller(args: argparse.Namespace, name: str, scenario: Any):
    """A controller from its name and the NMPC options of ``run``/``compare`` (or an oracle of
    the scenario and seed)."""
    from workbench.control.registry import make_controller

    sample_time_s = scenario.sample_time_s
    if name in ORACLES:
        from workbench.experiments.oracle import OracleConfig, OracleController

        return OracleController(scenario, args.seed, config=OracleConfig(forecast=ORACLES[name]))
    overrides = {"p_ww0": args.pww, "mu": args.mu}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if name == "pi-ff":
        return make_controller(name, sample_time_s)
    from workbench.control.mpc import MPCConfig

    mpc = MPCConfig(horizon_p=args.horizon_p, control_m=args.control_m, reference_preview=args.preview)
    return make_controller(name, sample_time_s, checkpoint=args.checkpoint, mpc=mpc, **overrides)


def solve_stats(signals) -> dict[str, float]:
    """Solve-time statistics [ms] and flagged solves of an NMPC run (empty for other controllers)."""
    import numpy as np

    if "ctrl_solve_ms" not in signals:
        return {}
    solve = signals["ctrl_solve_ms"].to_numpy()
    solver = signals["ctrl_solver_ms"].to_numpy()
    return {
        "solve_ms_median": float(np.median(solve)), "solve_ms_p95": float(np.percentile(solve, 95)),
        "solve_ms_max": float(solve.max()), "solver_ms_median": float(np.median(solver)),
        "flagged_solves": int((signals["ctrl_mpc_ok"] < 0.5).sum()),
    }


def cmd_compare(args: argparse.Namespace) -> int:
    from workbench.experiments.runner import run_scenario
    from workbench.experiments.scenarios import get_scenario
    from workbench.io.atomic import atomic_path
    from workbench.io.rundir import write_run

    scenario = get_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / f"compare-{scenario.name}"
    rows = []
    for name in args.controllers:
        ctrl = _controller(args, name, scenario)
        label = _label(name, ctrl)
        result = run_scenario(scenario, ctrl, seed=args.seed, progress=not args.no_progress)
        write_run(result, out / label.replace("+", "-"))
        rows.append({"controller": label, **result.metrics, **solve_stats(result.signals)})
    keys = ["iae_c_h", "iae_at_flow_limit_c_h", "rmse_c", "settled_mae_c", "max_t_out_c", "time_above_305_s",
            "energy_mwh", "flow_total_variation_l_s", "solve_ms_median", "solve_ms_p95", "solver_ms_median",
            "flagged_solves"]
    lines = [f"# {scenario.name} ({scenario.date}), seed {args.seed}", "",
             "| controller | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for row in rows:
        cells = [f"{row[k]:.4g}" if isinstance(row.get(k), float) else str(row.get(k, "")) for k in keys]
        lines.append(f"| {row['controller']} | " + " | ".join(cells) + " |")
    table = "\n".join(lines) + "\n"
    report = {"scenario": scenario.name, "seed": args.seed, "out": str(out), "controllers": rows}
    with atomic_path(out / "comparison.md") as tmp:
        tmp.write_text(table)
    with atomic_path(out / "comparison.json") as tmp:
        tmp.write_text(json.dumps(report, indent=2, default=str) + "\n")
    if args.json:
        _print_json(report)
    else:
        print(table)
    return 0


def cmd_log(args: argparse.Namespace) -> int:
    from workbench.io.mcap_log import read_mcap
    from workbench.io.tables import write_table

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
        _print_json(summary)
    else:
        print(f"{args.file}: {summary['samples']} samples, {summary['start_s']:.0f}..{summary['end_s']:.0f} s of day")
        print(f"  topics: {', '.join(topics)}")
        if "metrics" in summary:
            _print_table({k: v for k, v in summary["metrics"].items()})
        if args.csv:
            print(f"  table written to {args.csv}")
    return 0


def cmd_steady_state(args: argparse.Namespace) -> int:
    from workbench.plant.acurex import AcurexParameters, steady_state_flow_l_s, steady_state_outlet_c

    for name in ("irradiance", "t_in", "t_amb"):
        v = getattr(args, name)
        if not math.isfinite(v):
            raise CliError(f"--{name.replace('_', '-')} must be finite, got {v}")
    params = AcurexParameters()
    result: dict[str, float] = {"irradiance_w_m2": args.irradiance, "t_in_c": args.t_in, "t_amb_c": args.t_amb}
    if args.t_out is not None:
        result["t_out_c"] = args.t_out
        result["flow_total_l_s"] = steady_state_flow_l_s(params, args.irradiance, args.t_in, args.t_amb, args.t_out)
    else:
        if not (math.isfinite(args.flow_l_s) and args.flow_l_s > 0):
            raise CliError(f"--flow-l-s must be a positive total field flow, got {args.flow_l_s}")
        result["flow_total_l_s"] = args.flow_l_s
        result["t_out_c"] = steady_state_outlet_c(params, args.irradiance, args.t_in, args.t_amb, args.flow_l_s)
    result["flow_per_loop_l_s"] = result["flow_total_l_s"] / params.n_loops
    if args.json:
        _print_json(result)
    else:
        _print_table(result)
    return 0


def cmd_make_dataset(args: argparse.Namespace) -> int:
    from workbench.experiments.datasets import make_dataset

    if args.days < 1:
        raise CliError(f"--days must be >= 1, got {args.days}")
    manifest = make_dataset(args.days, args.seed, args.out, progress=not args.no_progress, batch_size=args.batch_size)
    report = {"out": str(args.out), "days": args.days, "seed": args.seed, "content_hash": manifest["content_hash"],
              "files": sorted(manifest["files"])}
    if args.json:
        _print_json(report)
    else:
        print(f"{args.days} simulated day(s) -> {args.out}/ (content hash {manifest['content_hash'][:12]})")
    return 0


def _data_hash_and_manifests(files: Sequence[Path]) -> tuple[str, dict[str, Any]]:
    from workbench.model.data import files_hash

    manifests = {}
    for parent in sorted({f.parent for f in files}):
        m = parent / "manifest.json"
        if m.exists():
            manifests[str(parent)] = json.loads(m.read_text()).get("content_hash", "")
    return files_hash(files), manifests


def cmd_train(args: argparse.Namespace) -> int:
    from workbench.model.checkpoint import Checkpoint, guess_unit, save_checkpoint
    from workbench.model.data import load_segments, parse_column_spec
    from workbench.model.evaluate import evaluate
    from workbench.model.nssnn import NSSNNConfig
    from workbench.model.train import TrainConfig, train

    names_in = [parse_column_spec(c)[0] for c in args.inputs]
    unknown = [c for c in args.level_input if c not in names_in]
    if unknown:
        raise ValueError(f"--level-input {unknown} not among the --inputs names {names_in}")
    if args.volume_step is not None and args.volume_step not in names_in:
        raise ValueError(f"--volume-step {args.volume_step!r} not among the --inputs names {names_in}")
    config = TrainConfig(iterations=args.iterations, window=args.window, stride=max(1, args.window // 4),
                         lr=args.lr, lbfgs_iterations=args.lbfgs, bound=args.bound, seed=args.seed,
                         level_shifts_c=tuple(args.level_shift), level_inputs=tuple(names_in.index(c) for c in args.level_input),
                         linear_warmup=args.linear_warmup, nonlinear_lr=args.nonlinear_lr)
    outputs = [args.output]
    segments, summary = load_segments(args.data, args.inputs, outputs, args.time_col, args.ts, args.where)
    val = None
    if args.val_data:
        val, _ = load_segments(args.val_data, args.inputs, outputs, args.time_col, args.ts, args.where)
    model_config = NSSNNConfig(n_inputs=len(args.inputs), n_states=args.states, n_outputs=1,
                               n_hidden=args.hidden, input_in_tanh=args.input_in_tanh,
                               volume_input=None if args.volume_step is None else names_in.index(args.volume_step))
    result = train(segments, model_config, config, val_segments=val, progress=not args.no_progress)
    train_metrics = evaluate(result.model, segments)
    val_metrics = evaluate(result.model, val) if val else None
    data_hash, manifests = _data_hash_and_manifests(args.data)
    names = [parse_column_spec(c)[0] for c in [*args.inputs, *outputs]]
    ckpt = Checkpoint(
        model=result.model, inputs=list(args.inputs), outputs=outputs, sample_time_s=args.ts,
        units={n: guess_unit(n) for n in names}, data_hash=data_hash,
        info={"data_files": [str(f) for f in args.data], "data_manifests": manifests, "where": args.where or "",
              "time_col": args.time_col, "train": result.to_dict(),
              "train_free_run_rmse": train_metrics["free_run_rmse"],
              "val_free_run_rmse": val_metrics["free_run_rmse"] if val_metrics else None},
    )
    save_checkpoint(ckpt, args.out)
    report = {
        "out": str(args.out), "model": result.model.config.to_dict(), "n_weights": model_config.n_weights,
        "segments": summary.segments_kept, "samples": summary.samples_kept,
        "train_free_run_rmse": train_metrics["free_run_rmse"],
        "val_free_run_rmse": val_metrics["free_run_rmse"] if val_metrics else None,
        "best_iteration": result.best_iteration, "wall_time_s": result.wall_time_s,
    }
    if args.json:
        _print_json(report)
    else:
        print(f"trained {model_config.n_weights} weights on {summary.samples_kept} samples -> {args.out}")
        _print_table({k: v for k, v in report.items() if k not in ("model", "out") and v is not None})
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from workbench.model.checkpoint import load_checkpoint
    from workbench.model.data import load_segments
    from workbench.model.evaluate import evaluate

    ckpt = load_checkpoint(args.checkpoint)
    time_col = args.time_col or ckpt.info.get("time_col", "time_s")
    segments, summary = load_segments(args.data, ckpt.inputs, ckpt.outputs, time_col, ckpt.sample_time_s, args.where)
    metrics = evaluate(ckpt.model, segments)
    unit = ckpt.units.get(ckpt.outputs[0], "")
    report = {"checkpoint": str(args.checkpoint), "output": ckpt.outputs[0], "unit": unit,
              "free_run_rmse": metrics["free_run_rmse"], "free_run_mae": metrics["free_run_mae"],
              "n_samples": metrics["n_samples"], "segments": metrics["segments"]}
    if args.json:
        _print_json(report)
    else:
        print(f"{args.checkpoint} on {len(segments)} segment(s):")
        _print_table({"free_run_rmse": metrics["free_run_rmse"], "free_run_mae": metrics["free_run_mae"],
                      "n_samples": metrics["n_samples"]})
    return 0


def cmd_adapt(args: argparse.Namespace) -> int:
    from workbench.estimation.dual_ukf import preset
    from workbench.estimation.replay import replay
    from workbench.model.checkpoint import load_checkpoint
    from workbench.model.data import load_segments
    from workbench.model.evaluate import WARMUP_SAMPLES

    config = preset(args.preset, mu=args.mu, p_ww0=args.pww, p_xx0=args.pxx, r_output=args.r_output, q_x=args.q_x,
                    settle_samples=WARMUP_SAMPLES if args.settle is None else args.settle)
    ckpt = load_checkpoint(args.checkpoint)
    time_col = args.time_col or ckpt.info.get("time_col", "time_s")
    segments, _ = load_segments(args.data, ckpt.inputs, ckpt.outputs, time_col, ckpt.sample_time_s, args.where)
    result = replay(ckpt.model, segments, config, horizon=args.horizon, progress=not args.no_progress)
    unit = ckpt.units.get(ckpt.outputs[0], "")
    report = {"checkpoint": str(args.checkpoint), "preset": args.preset, "unit": unit, **result.metrics,
              "config": {k: getattr(config, k) for k in config.__dataclass_fields__}}
    if args.out:
        from workbench.io.atomic import atomic_directory
        from workbench.io.mcap_log import write_mcap
        from workbench.io.plots import plot_replay

        with atomic_directory(args.out) as tmp:
            record = result.record
            write_mcap(tmp / "log.mcap", record, {
                "/replay/measured": ["segment", "k", "y"],
                "/replay/adapted": ["adapted_pred_1", "adapted_pred_h", "adapted_error_h", "adapted_nis"],
                "/replay/frozen": ["frozen_pred_1", "frozen_pred_h", "frozen_error_h", "frozen_nis"],
            }, args.date, metadata={"replay": {"metrics": result.metrics, "checkpoint": str(args.checkpoint)}})
            record.to_parquet(tmp / "replay.parquet", index=False)
            plot_replay(record, tmp / "figure.png", args.horizon, f"{ckpt.outputs[0]} [{unit}]")
            (tmp / "metrics.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
        report["out"] = str(args.out)
    if args.json:
        _print_json(report)
    else:
        print(f"{args.checkpoint}: dual-UKF replay of {len(segments)} segment(s), horizon {args.horizon} samples")
        for mode in ("adapted", "frozen"):
            m = result.metrics[mode]
            print(f"  {mode:<8} one_step_rmse {m['one_step_rmse']:.4g} {unit}   horizon_rmse {m['horizon_rmse']:.4g} {unit}")
        print(f"  jitter repairs {result.metrics['jitter_repairs']}, skipped {result.metrics['skipped_samples']}, "
              f"gated {result.metrics['gated_samples']}")
    return 0


def cmd_make_faultset(args: argparse.Namespace) -> int:
    from workbench.diagnosis.faultset import make_faultset

    manifest = make_faultset(args.n, args.seed, args.out, workers=args.workers, progress=not args.no_progress,
                             batch_size=args.batch_size)
    report = {"out": str(args.out), "n": args.n, "seed": args.seed, "content_hash": manifest["content_hash"],
              "classes": manifest["classes"]}
    if args.json:
        _print_json(report)
    else:
        print(f"{args.n} fault case(s) -> {args.out}/faultset.parquet (content hash {manifest['content_hash'][:12]})")
    return 0


def cmd_train_classifier(args: argparse.Namespace) -> int:
    import numpy as np

    from workbench.diagnosis.classifiers import ClassifierConfig, save_classifier, train_classifier
    from workbench.diagnosis.faultset import load_faultset

    config = ClassifierConfig(kind=args.kind, epochs=args.epochs, hidden=args.hidden, lr=args.lr,
                              lr_schedule=args.lr_schedule, seed=args.seed, members=args.members)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    sets = [load_faultset(d) for d in args.data]
    x, y = np.concatenate([fs.x for fs in sets]), np.concatenate([fs.y for fs in sets])
    # case numbers restart in every set: shift each set's past the previous ones
    offsets = np.cumsum([0] + [int(fs.table["case_id"].max()) + 1 for fs in sets[:-1]])
    case_ids = np.concatenate([fs.table["case_id"].to_numpy() + off for fs, off in zip(sets, offsets)])
    features, classes = sets[0].features, sets[0].classes
    clf = train_classifier(x, y, features, classes, config, progress=not args.no_progress, case_ids=case_ids,
                           workers=args.workers)
    clf.info["data"] = [{"path": str(d), "content_hash": fs.content_hash} for d, fs in zip(args.data, sets)]
    save_classifier(clf, args.out)
    report = {"out": str(args.out), "kind": args.kind, "samples": int(len(y)), "final_loss": clf.info["loss_history"][-1],
              "wall_time_s": clf.info["wall_time_s"]}
    if args.kind == "fuzzy":
        report["rules"] = clf.rules()
    if args.json:
        _print_json(report)
    else:
        print(f"{args.kind} classifier trained on {len(y)} samples -> {args.out}")
        for line in report.get("rules", []):
            print("  " + line)
    return 0


def cmd_eval_classifier(args: argparse.Namespace) -> int:
    import numpy as np

    from workbench.diagnosis.classifiers import load_classifier
    from workbench.diagnosis.faultset import load_faultset
    from workbench.diagnosis.metrics import classification_metrics, detection_metrics, macro_f1_interval
    from workbench.io.plots import plot_confusion

    fs = load_faultset(args.data)
    table, y, classes = fs.table, fs.y, fs.classes
    case_ids = table["case_id"].to_numpy()

    def predictions(path: Path) -> np.ndarray:
        clf = load_classifier(path)
        unknown = [f for f in clf.features if f not in fs.features]
        if unknown:
            raise ValueError(f"{path}: reads features {unknown}, which {args.data} does not have")
        if clf.classes != classes:
            raise ValueError(f"{path}: classes {clf.classes}, but {args.data} has {classes}")
        # a classifier of fewer features (an older one) reads its own columns
        return clf.predict(fs.x[:, [fs.features.index(f) for f in clf.features]], case_ids=case_ids)

    pred = predictions(args.checkpoint)
    report = {"checkpoint": str(args.checkpoint), "data": str(args.data), **classification_metrics(y, pred, classes),
              "macro_f1_ci95": list(macro_f1_interval(case_ids, y, pred, len(classes))),
              **detection_metrics(table, y, pred)}
    if args.baseline:
        base = predictions(args.baseline)
        report["baseline"] = {"checkpoint": str(args.baseline), "macro_f1": classification_metrics(y, base, classes)["macro_f1"],
                              "macro_f1_difference_ci95": list(macro_f1_interval(case_ids, y, pred, len(classes),
                                                                                 y_pred_baseline=base))}
        report["baseline"]["macro_f1_difference"] = report["macro_f1"] - report["baseline"]["macro_f1"]
    png = Path(args.out) if args.out else Path(args.data) / f"confusion-{Path(args.checkpoint).stem}.png"
    plot_confusion(report["confusion_matrix"], classes, png, f"{Path(args.checkpoint).name} on {args.data}")
    report["confusion_png"] = str(png)
    if args.json:
        _print_json(report)
    else:
        lo, hi = report["macro_f1_ci95"]
        _print_table({**{k: report[k] for k in ("accuracy", "macro_f1")}, "macro_f1_ci95 (cases resampled)": f"{lo:.3f} to {hi:.3f}",
                      **{k: report[k] for k in ("detection_delay_mean_samples", "detection_delay_max_samples",
                                                "false_alarm_rate", "missed_detection_rate")}})
        if args.baseline:
            b = report["baseline"]
            lo, hi = b["macro_f1_difference_ci95"]
            print(f"  against {args.baseline}: macro_f1 {b['macro_f1']:.4g}, difference {b['macro_f1_difference']:+.4f} "
                  f"(95 % interval {lo:+.4f} to {hi:+.4f}, cases resampled)")
        print(f"  confusion matrix: {png}")
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    from workbench.experiments.campaign import job_status, load_spec, run_campaign

    spec, raw = load_spec(args.spec)
    out = args.out or Path("runs") / "campaigns" / spec.name
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ModuleNotFoundError as exc:
            raise CliError("--backend ray needs Ray: pip install 'workbench[ray]'") from exc
    failures: list[dict[str, str]] = []

    def note(outcome) -> None:
        if outcome.result["status"] == "failed":
            failures.append({"job_id": outcome.job_id, "error": outcome.result["error"]})

    counts = run_campaign(spec, out, backend=args.backend, workers=args.workers, address=args.address,
                          progress=not args.no_progress, raw_spec=raw, on_outcome=note)
    failed_total = sum(job_status(Path(out), j) == "failed" for j in _campaign_job_ids(Path(out)))
    report = {"campaign": spec.name, "out": str(out), "backend": args.backend, **counts,
              "failed_total": failed_total, "failures": failures}
    if args.json:
        _print_json(report)
    else:
        print(f"campaign {spec.name}: {counts['jobs']} jobs, {counts['skipped']} already done, ran {counts['ran']} "
              f"({counts['ok']} ok, {counts['failed']} failed) in {counts['wall_s']:.1f} s -> {out}")
        for f in failures:
            print(f"  failed {f['job_id']}: {f['error']}", file=sys.stderr)
        print(f"  report: workbench campaign-report {out}")
    return 1 if failed_total else 0


def _campaign_job_ids(out: Path) -> list[str]:
    from workbench.experiments.campaign import MANIFEST

    return json.loads((out / MANIFEST).read_text())["job_ids"]


def cmd_campaign_report(args: argparse.Namespace) -> int:
    from workbench.experiments.campaign import MANIFEST
    from workbench.experiments.report import report_markdown, write_report

    if not (args.dir / MANIFEST).exists():
        raise CliError(f"{args.dir} is not a campaign directory (no {MANIFEST}); run `workbench campaign` first")
    report = write_report(args.dir)
    if args.json:
        _print_json(report)
    else:
        print(report_markdown(report))
        print(f"written: {args.dir / 'report.md'}, {args.dir / 'report.json'}"
              + (f", {args.dir / 'report.png'}" if report["table"] else ""))
    return 0


# Parser --------------------------------------------------------------------------------------
def _output_options(p: argparse.ArgumentParser, progress: bool = True) -> None:
    """``--json`` on every reporting command, and ``--no-progress`` on the long ones."""
    if progress:
        p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def _nmpc_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", type=Path, help="model checkpoint of the NMPC controllers "
                   "(default checkpoints/acurex-physics-warm.pt)")
    p.add_argument("--pww", type=float, help="initial weight covariance of the adaptive NMPC (default 1e-6)")
    p.add_argument("--mu", type=float, help="forgetting factor of the adaptive NMPC (default: the paper's)")
    p.add_argument("--horizon-p", type=int, default=10, help="NMPC prediction horizon P [samples] (paper: 10)")
    p.add_argument("--control-m", type=int, default=1, help="NMPC control horizon M [samples] (paper: 1)")
    p.add_argument("--preview", action="store_true",
                   help="the NMPC controllers track the scenario's known future set points over "
                        "the horizon (default off: the paper's r(k) held over the horizon)")


def build_parser() -> argparse.ArgumentParser:
    from workbench import __version__

    parser = argparse.ArgumentParser(
        prog="workbench", description="Learning-based, fault-tolerant control of the ACUREX solar field."
    )
    parser.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("scenarios", help="list the built-in scenarios", description="List the built-in scenarios.")
    _output_options(p, progress=False)
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser(
        "run", help="run a scenario in closed loop",
        description="Run a scenario (built-in name or .json file) in closed loop; write log.mcap, "
        "signals.parquet, figure.png, metrics.json and config.json into the output directory.",
    )
    p.add_argument("scenario", help="scenario name (see `workbench scenarios`) or a scenario .json file")
    p.add_argument("--controller", help="controller name: pi-ff, nmpc-fixed, nmpc, nmpc-oc, or the bounds oracle and "
                   "oracle-no-forecast (default: the scenario's)")
    p.add_argument("--out", help="output directory (default runs/SCENARIO-CONTROLLER)")
    p.add_argument("--seed", type=int, default=0, help="seed of clouds and measurement noise (default 0)")
    p.add_argument("--profile", type=Path, help="logged disturbance profile (CSV/parquet with time_s) to drive the plant")
    p.add_argument("--start", help="override the start, local 'HH:MM'")
    p.add_argument("--end", help="override the end, local 'HH:MM' (clouds are drawn over the run's span: "
                   "another start or end gives other clouds)")
    p.add_argument("--diagnosis", choices=["off", "on"], default="off",
                   help="fault diagnosis and accommodation around the controller (default off)")
    _nmpc_options(p)
    _output_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "compare", help="run several controllers on the same scenario and seed",
        description="Run controllers on the same scenario, day and seed; write each run and a table "
        "(comparison.md, comparison.json) of the metrics, solve-time statistics and flagged solves.",
    )
    p.add_argument("scenario", help="scenario name or .json file")
    p.add_argument("--controllers", nargs="+", default=["pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc"],
                   help="controllers (pi-ff, nmpc-fixed, nmpc, nmpc-oc), and the performance bounds oracle and "
                   "oracle-no-forecast (a controller that knows the plant exactly; slow: minutes per day)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--out", help="output directory (default runs/compare-SCENARIO)")
    _nmpc_options(p)
    _output_options(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("log", help="summarise an MCAP log, convert it to a table",
                       description="Summarise a workbench MCAP log and optionally convert it to CSV or parquet.")
    p.add_argument("file", type=Path, help="the .mcap file")
    p.add_argument("--csv", type=Path, help="write the signals as a table (CSV, or parquet by extension)")
    _output_options(p, progress=False)
    p.set_defaults(func=cmd_log)

    p = sub.add_parser("plant", help="plant utilities", description="Utilities of the field simulator.")
    psub = p.add_subparsers(dest="plant_command", required=True, metavar="SUBCOMMAND")
    q = psub.add_parser(
        "steady-state", help="steady-state flow or outlet temperature of the simulator",
        description="Steady state of the simulator's equations (all loops open): the total field flow "
        "for a given outlet temperature, or the outlet temperature for a given flow.",
    )
    q.add_argument("--irradiance", type=float, required=True, help="effective irradiance [W/m²]")
    q.add_argument("--t-in", type=float, required=True, help="inlet temperature [°C]")
    q.add_argument("--t-amb", type=float, required=True, help="ambient temperature [°C]")
    g = q.add_mutually_exclusive_group(required=True)
    g.add_argument("--t-out", type=float, help="outlet temperature [°C]: solve for the flow")
    g.add_argument("--flow-l-s", type=float, help="total field flow [l/s]: solve for the outlet temperature")
    _output_options(q, progress=False)
    q.set_defaults(func=cmd_steady_state)

    p = sub.add_parser(
        "make-dataset", help="simulate logged field days for model training",
        description="Simulate identification days of the ACUREX field (feedforward operating points plus "
        "flow steps, clouds) and write them as MCAP logs and parquet tables with a manifest.",
    )
    p.add_argument("--days", type=int, required=True, help="number of days")
    p.add_argument("--seed", type=int, default=0, help="seed (days, clouds, excitation, noise)")
    p.add_argument("--batch-size", type=int, default=8,
                   help="days simulated at once on the batched plant (default 8; the days do not depend on it)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    _output_options(p)
    p.set_defaults(func=cmd_make_dataset)

    p = sub.add_parser(
        "train", help="train a neural state-space model (eq. 7) from logged data",
        description="Train the neural state-space model of the paper by backprop-through-time on the free-run "
        "error of logged data (CSV, parquet or MCAP). Columns are names or NAME=EXPRESSION (pandas).",
    )
    p.add_argument("--data", type=Path, nargs="+", required=True, help="training files")
    p.add_argument("--inputs", nargs="+", required=True, help="input columns (NAME or NAME=EXPR)")
    p.add_argument("--output", required=True, help="output column")
    p.add_argument("--time-col", default="time_s", help="time column in seconds (default time_s)")
    p.add_argument("--ts", type=float, default=15.0, help="model sample time [s] (default 15)")
    p.add_argument("--where", help="pandas query selecting operating rows, e.g. 'focus > 0.5'")
    p.add_argument("--val-data", type=Path, nargs="+", help="validation files (early stopping)")
    p.add_argument("--states", type=int, default=2, help="hyperstate dimension (paper: 2)")
    p.add_argument("--hidden", type=int, help="tanh width (default: = states, the paper)")
    p.add_argument("--input-in-tanh", action="store_true", help="inputs also inside the tanh (not in the paper)")
    p.add_argument("--volume-step", metavar="FLOW_COL", default=None,
                   help="the input (by name) whose pumped volume sets each sample's step: the state advances by "
                        "the fraction flow/max training flow of eq. (7)'s step (not in the paper; "
                        "workbench.model.nssnn)")
    p.add_argument("--iterations", type=int, default=600, help="Adam iterations at most (default 600)")
    p.add_argument("--window", type=int, default=120, help="multiple-shooting window [samples] (default 120)")
    p.add_argument("--lr", type=float, default=0.01, help="Adam learning rate")
    p.add_argument("--lbfgs", type=int, default=0, help="L-BFGS polish iterations (default 0)")
    p.add_argument("--bound", choices=["paper", "strict"], default="paper", help="stability bound to enforce")
    p.add_argument("--level-shift", type=float, nargs="+", default=[], metavar="DELTA_C",
                   help="level augmentation: also train on copies of the data with the output and the "
                        "--level-input columns shifted by each DELTA_C [°C] (e.g. -50 -100)")
    p.add_argument("--level-input", nargs="+", default=[], metavar="NAME",
                   help="input names shifted with the output by --level-shift (e.g. t_in_c)")
    p.add_argument("--linear-warmup", type=int, default=0, metavar="N",
                   help="first fit the linear part alone (W_D held at 0) for N Adam iterations (default 0: none)")
    p.add_argument("--nonlinear-lr", type=float, metavar="LR",
                   help="Adam learning rate of the full model after --linear-warmup (default: --lr)")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument("--out", type=Path, required=True, help="checkpoint file (.pt)")
    _output_options(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser(
        "evaluate", help="free-run error of a checkpoint on logged data",
        description="Simulate each contiguous segment free-running from an initial state estimated on its first "
        "20 samples; report free_run_rmse, free_run_mae (output unit) and n_samples over the rest.",
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="checkpoint file")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="data files")
    p.add_argument("--where", help="pandas query selecting operating rows")
    p.add_argument("--time-col", help="time column (default: the one used in training)")
    _output_options(p, progress=False)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "adapt", help="replay logged data through the dual UKF (online adaptation)",
        description="Replay logged data through the paper's dual unscented Kalman filter and report, for the "
        "adapted and the frozen model, one_step_rmse and horizon_rmse (prediction HORIZON samples ahead from "
        "the filtered state with the logged future inputs), plus jitter repairs and skipped samples.",
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="checkpoint file")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="data files")
    p.add_argument("--where", help="pandas query selecting operating rows")
    p.add_argument("--time-col", help="time column (default: the one used in training)")
    p.add_argument("--horizon", type=int, default=10, help="prediction horizon [samples] (default 10)")
    p.add_argument("--preset", default="paper-5.1", choices=["paper-5.1", "paper-5.2"], help="filter settings")
    p.add_argument("--mu", type=float, help="forgetting factor (overrides the preset)")
    p.add_argument("--pww", type=float, help="initial weight covariance Pww(0) = PWW·I")
    p.add_argument("--pxx", type=float, help="initial state covariance Pxx(0) = PXX·I")
    p.add_argument("--r-output", type=float, help="measurement noise variance [output unit²]")
    p.add_argument("--q-x", type=float, help="state process noise variance (scaled units)")
    p.add_argument("--settle", type=int, metavar="N",
                   help="hold the weights for the first N samples of each segment while the state filter "
                        "settles (default: the unscored warm-up, 20 samples; 0 = adapt from the first sample)")
    p.add_argument("--date", default="2000-01-01", help="date of the log for MCAP timestamps (default 2000-01-01)")
    p.add_argument("--out", type=Path, help="write log.mcap, replay.parquet, figure.png, metrics.json here")
    _output_options(p)
    p.set_defaults(func=cmd_adapt)

    p = sub.add_parser("make-faultset", help="labelled fault set from a simulation campaign",
                       description="Simulate N short cases (random day, clouds, fault kind, onset, magnitude, "
                       "duration; fault-free cases included) in parallel; write faultset.parquet and a manifest.")
    p.add_argument("--n", type=int, required=True, help="number of cases")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument("--batch-size", type=int, default=16,
                   help="cases simulated at once on the batched plant (default 16; the set does not depend on it)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    _output_options(p)
    p.set_defaults(func=cmd_make_faultset)

    p = sub.add_parser("train-classifier", help="train a fault-isolation classifier",
                       description="Train the neuro-fuzzy (Takagi-Sugeno), the neural or the recurrent isolation classifier on fault sets.")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="fault-set directories (their rows are pooled)")
    p.add_argument("--kind", choices=["fuzzy", "neural", "recurrent"], required=True,
                   help="classifier kind: fuzzy (Takagi-Sugeno rules), neural (per-sample MLP), recurrent (GRU over each case)")
    p.add_argument("--epochs", type=int, default=40, help="training epochs (default 40)")
    p.add_argument("--hidden", type=int, default=64, help="width of the neural and recurrent models (default 64)")
    p.add_argument("--lr", type=float, default=3e-3, help="Adam learning rate (default 3e-3)")
    p.add_argument("--lr-schedule", choices=["constant", "cosine"], default="constant",
                   help="constant learning rate (default) or cosine annealing to 0 over the epochs")
    p.add_argument("--seed", type=int, default=0, help="seed (of the first member: member i has SEED + i)")
    p.add_argument("--members", type=int, default=1,
                   help="train an ensemble of this many models, their log-probabilities averaged (default 1)")
    p.add_argument("--workers", type=int, default=1, help="parallel processes for an ensemble's members (default 1)")
    p.add_argument("--out", type=Path, required=True, help="classifier file (.pt)")
    _output_options(p)
    p.set_defaults(func=cmd_train_classifier)

    p = sub.add_parser("eval-classifier", help="evaluate a classifier on a fault set",
                       description="Accuracy, macro-F1 with its 95% interval over resampled cases, per-class "
                       "precision and recall, confusion matrix (also PNG), detection delay, false-alarm and "
                       "missed-detection rates; with --baseline, the difference to another classifier.")
    p.add_argument("--checkpoint", type=Path, required=True, help="classifier file")
    p.add_argument("--data", type=Path, required=True, help="fault-set directory")
    p.add_argument("--out", type=Path, help="confusion-matrix PNG (default DATA/confusion-NAME.png)")
    p.add_argument("--baseline", type=Path,
                   help="another classifier file: also report the macro-F1 difference and its 95%% interval "
                   "(paired, the same cases resampled for both)")
    _output_options(p, progress=False)
    p.set_defaults(func=cmd_eval_classifier)

    p = sub.add_parser("campaign", help="run (or resume) a campaign of many runs",
                       description="Expand a campaign spec (TOML: scenarios or random days x faults x seeds x "
                       "controller variants and settings) into jobs and run them in parallel, one result directory "
                       "per job under OUT/jobs. Finished jobs are skipped, so rerunning resumes; a failed job is "
                       "recorded with its error and the others go on (exit code 1 if any job failed). SPEC is a "
                       "TOML file or a built-in spec name (mc-robustness).")
    p.add_argument("spec", help="campaign spec: TOML file or built-in name")
    p.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local process pool (default) or Ray (pip install 'workbench[ray]')")
    p.add_argument("--workers", type=int, help="worker processes / Ray CPUs (default: all cores)")
    p.add_argument("--address", help="Ray cluster address (e.g. auto or ray://host:10001); default: start a local Ray")
    p.add_argument("--out", type=Path, help="campaign directory (default runs/campaigns/NAME)")
    _output_options(p)
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser("campaign-report", help="metric distributions of a campaign",
                       description="Median and 5th/95th percentiles of each run metric per controller and fault "
                       "kind; writes report.md, report.json and report.png into DIR.")
    p.add_argument("dir", type=Path, help="campaign directory")
    _output_options(p, progress=False)
    p.set_defaults(func=cmd_campaign_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (CliError, ValueError, FileNotFoundError, KeyError, FloatingPointError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"workbench: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("workbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
