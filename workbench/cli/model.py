"""Commands on plant models: ``make-dataset``, ``train``, ``evaluate`` and ``adapt``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from workbench.cli.common import output_options, overwrite_option, plant_option, print_json, print_table, progress_bar
from workbench.cli.common import seed
from workbench.datasets.identification import make_dataset
from workbench.errors import ConfigError
from workbench.estimation.dual_ukf import preset
from workbench.estimation.dual_ukf_config import ADAPTED_CHOICES
from workbench.estimation.replay import predict_ahead, replay
from workbench.io.atomic import atomic_directory
from workbench.io.figures import quantity_label
from workbench.io.mcap_log import write_mcap
from workbench.io.output import check_output_dir, check_output_file
from workbench.io.plots import plot_prediction, plot_replay
from workbench.io.strict_json import dumps
from workbench.model.checkpoint import Checkpoint, guess_unit, load_checkpoint, save_checkpoint
from workbench.model.data import NONFINITE_POLICIES, SegmentSummary, files_hash, load_segments, parse_column_spec
from workbench.model.evaluate import WARMUP_SAMPLES, evaluate, free_run
from workbench.model.features import inputs_proportional_to
from workbench.model.nssnn import NSSNNConfig
from workbench.model.train import TrainConfig, train
from workbench.sim.plant_spec import load_plant

#: Logged sun signals, in the order ``adapt --adapted optics`` looks for them in a model's inputs.
SUN_SIGNALS = ("irradiance_w_m2", "dni_w_m2")

__all__ = ["register"]


def _data_policy(args: argparse.Namespace) -> dict:
    return {"allow_out_of_range": args.allow_out_of_range, "on_nonfinite": args.on_nonfinite}


def _warn_dropped(summary: SegmentSummary) -> None:
    """Rows left out for missing or non-finite values are said, never dropped in silence."""
    if summary.rows_nonfinite:
        print(f"workbench: warning: left out {summary.rows_nonfinite} row(s) with a missing or non-finite input or "
              f"output (first: {', '.join(summary.first_nonfinite)}); --on-nonfinite error makes this fatal",
              file=sys.stderr)


def _data_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-out-of-range", action="store_true",
                   help="accept values outside the plausible range of their unit (°C, W/m², l/s, kg/s)")
    p.add_argument("--on-nonfinite", choices=list(NONFINITE_POLICIES), default="drop",
                   help="rows with a missing or non-finite input or output: leave them out (reported) or stop")


def cmd_make_dataset(args: argparse.Namespace) -> int:
    if args.days < 1:
        raise ConfigError(f"--days must be >= 1, got {args.days}")
    plant = load_plant(args.plant)
    check_output_dir(args.out, "make-dataset", args.overwrite)
    with progress_bar(not args.no_progress, "days", "day") as progress:
        manifest = make_dataset(args.days, args.seed, args.out, batch_size=args.batch_size, progress=progress,
                                plant=plant)
    report = {"out": str(args.out), "days": args.days, "seed": args.seed, "plant": plant.name,
              "content_hash": manifest["content_hash"],
              "files": sorted(manifest["files"])}
    if args.json:
        print_json(report)
    else:
        print(f"{args.days} simulated day(s) -> {args.out}/ (content hash {manifest['content_hash'][:12]})")
    return 0


def _data_hash_and_manifests(files: Sequence[Path]) -> tuple[str, dict[str, Any]]:
    manifests = {}
    for parent in sorted({f.parent for f in files}):
        m = parent / "manifest.json"
        if m.exists():
            manifests[str(parent)] = json.loads(m.read_text()).get("content_hash", "")
    return files_hash(files), manifests


def cmd_train(args: argparse.Namespace) -> int:
    check_output_file(args.out, args.overwrite)
    names_in = [parse_column_spec(c)[0] for c in args.inputs]
    unknown = [c for c in args.level_input if c not in names_in]
    if unknown:
        raise ConfigError(f"--level-input {unknown} not among the --inputs names {names_in}")
    if args.volume_step is not None and args.volume_step not in names_in:
        raise ConfigError(f"--volume-step {args.volume_step!r} not among the --inputs names {names_in}")
    config = TrainConfig(iterations=args.iterations, window=args.window, stride=max(1, args.window // 4),
                         lr=args.lr, lbfgs_iterations=args.lbfgs, bound=args.bound, seed=args.seed,
                         level_shifts_c=tuple(args.level_shift), level_inputs=tuple(names_in.index(c) for c in args.level_input),
                         linear_warmup=args.linear_warmup, nonlinear_lr=args.nonlinear_lr)
    outputs = [args.output]
    segments, summary = load_segments(args.data, args.inputs, outputs, args.time_col, args.ts, args.where,
                                      **_data_policy(args))
    _warn_dropped(summary)
    val = None
    if args.val_data:
        val, _ = load_segments(args.val_data, args.inputs, outputs, args.time_col, args.ts, args.where,
                               **_data_policy(args))
    model_config = NSSNNConfig(n_inputs=len(args.inputs), n_states=args.states, n_outputs=1,
                               n_hidden=args.hidden, input_in_tanh=args.input_in_tanh,
                               volume_input=None if args.volume_step is None else names_in.index(args.volume_step))
    with progress_bar(not args.no_progress, "train", "it") as progress:
        result = train(segments, model_config, config, val_segments=val, progress=progress)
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
        "segments": summary.segments_kept, "samples": summary.samples_kept, "rows_nonfinite": summary.rows_nonfinite,
        "train_free_run_rmse": train_metrics["free_run_rmse"],
        "val_free_run_rmse": val_metrics["free_run_rmse"] if val_metrics else None,
        "best_iteration": result.best_iteration, "wall_time_s": result.wall_time_s,
    }
    if args.json:
        print_json(report)
    else:
        print(f"trained {model_config.n_weights} weights on {summary.samples_kept} samples -> {args.out}")
        out_unit = guess_unit(parse_column_spec(outputs[0])[0])
        print_table({k: v for k, v in report.items() if k not in ("model", "out") and v is not None},
                    units={"train_free_run_rmse": out_unit, "val_free_run_rmse": out_unit})
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    ckpt = load_checkpoint(args.checkpoint)
    out = Path(args.out) if args.out is not None else Path("runs") / f"evaluate-{Path(args.checkpoint).stem}"
    check_output_dir(out, "evaluate", args.overwrite)
    time_col = args.time_col or ckpt.info.get("time_col", "time_s")
    segments, summary = load_segments(args.data, ckpt.inputs, ckpt.outputs, time_col, ckpt.sample_time_s, args.where,
                                      **_data_policy(args))
    _warn_dropped(summary)
    runs = [free_run(ckpt.model, seg) for seg in segments]
    metrics = evaluate(ckpt.model, segments, predictions=runs)
    frame = pd.concat([pd.DataFrame({"segment": i, "time_s": seg.time_s, "y": seg.outputs[:, 0], "free_run": run[:, 0]})
                       for i, (seg, run) in enumerate(zip(segments, runs))])
    with progress_bar(not args.no_progress, f"{args.horizon}-step prediction", "sample") as progress:
        ahead = predict_ahead(ckpt.model, segments, args.horizon, progress=progress)
    frame = frame.merge(ahead, on=["segment", "time_s"], how="left")
    scored = frame.dropna(subset=["pred_h"])
    unit = ckpt.units.get(ckpt.outputs[0], "")
    report = {"checkpoint": str(args.checkpoint), "output": ckpt.outputs[0], "unit": unit,
              "free_run_rmse": metrics["free_run_rmse"], "free_run_mae": metrics["free_run_mae"],
              "n_samples": metrics["n_samples"], "horizon": args.horizon,
              "horizon_rmse": float(np.sqrt(np.mean((scored["pred_h"] - scored["y"]) ** 2))),
              "segments": metrics["segments"], "rows_nonfinite": summary.rows_nonfinite, "out": str(out)}
    with atomic_directory(out, marker="evaluate") as tmp:
        frame.to_parquet(tmp / "predictions.parquet", index=False)
        plot_prediction(frame, tmp / "figure.png", args.horizon,
                        quantity_label(ckpt.outputs[0]), unit)
        (tmp / "metrics.json").write_text(dumps(report, indent=2) + "\n")
    if args.json:
        print_json(report)
    else:
        print(f"{args.checkpoint} on {len(segments)} segment(s) -> {out}/")
        print_table({"free_run_rmse": metrics["free_run_rmse"], f"horizon_rmse ({args.horizon} samples)":
                     report["horizon_rmse"], "free_run_mae": metrics["free_run_mae"]}, unit=unit)
        print(f"  n_samples  {metrics['n_samples']}")
    return 0


def cmd_adapt(args: argparse.Namespace) -> int:
    if args.out:
        check_output_dir(args.out, "adapt", args.overwrite)
    config = preset(args.preset, mu=args.mu, p_ww0=args.pww, p_xx0=args.pxx, r_output=args.r_output, q_x=args.q_x,
                    settle_samples=WARMUP_SAMPLES if args.settle is None else args.settle, adapted=args.adapted)
    ckpt = load_checkpoint(args.checkpoint)
    sun: tuple[int, ...] = ()
    if config.adapted == "optics":  # the inputs the optical factor multiplies: those proportional to the logged sun
        sun = next((found for signal in SUN_SIGNALS if (found := inputs_proportional_to(ckpt.inputs, signal))), ())
    time_col = args.time_col or ckpt.info.get("time_col", "time_s")
    segments, summary = load_segments(args.data, ckpt.inputs, ckpt.outputs, time_col, ckpt.sample_time_s, args.where,
                                      **_data_policy(args))
    _warn_dropped(summary)
    with progress_bar(not args.no_progress, "replay", "sample") as progress:
        result = replay(ckpt.model, segments, config, horizon=args.horizon, progress=progress, sun_inputs=sun)
    unit = ckpt.units.get(ckpt.outputs[0], "")
    report = {"checkpoint": str(args.checkpoint), "preset": args.preset, "unit": unit, **result.metrics,
              "rows_nonfinite": summary.rows_nonfinite,
              "config": {k: getattr(config, k) for k in config.__dataclass_fields__}}
    if args.out:

        with atomic_directory(args.out, marker="adapt") as tmp:
            record = result.record
            write_mcap(tmp / "log.mcap", record, {
                "/replay/measured": ["segment", "k", "y"],
                "/replay/adapted": ["adapted_pred_1", "adapted_pred_h", "adapted_error_h", "adapted_nis"],
                "/replay/frozen": ["frozen_pred_1", "frozen_pred_h", "frozen_error_h", "frozen_nis"],
            }, args.date, metadata={"replay": {"metrics": result.metrics, "checkpoint": str(args.checkpoint)}})
            record.to_parquet(tmp / "replay.parquet", index=False)
            plot_replay(record, tmp / "figure.png", args.horizon, quantity_label(ckpt.outputs[0]), unit)
            (tmp / "metrics.json").write_text(dumps(report, indent=2) + "\n")
        report["out"] = str(args.out)
    if args.json:
        print_json(report)
    else:
        print(f"{args.checkpoint}: dual-UKF replay of {len(segments)} segment(s), horizon {args.horizon} samples")
        for mode in ("adapted", "frozen"):
            m = result.metrics[mode]
            print(f"  {mode:<8} one_step_rmse {m['one_step_rmse']:.4g} {unit}   horizon_rmse {m['horizon_rmse']:.4g} {unit}")
        print(f"  jitter repairs {result.metrics['jitter_repairs']}, skipped {result.metrics['skipped_samples']}, "
              f"gated {result.metrics['gated_samples']}")
    return 0


def _register_training(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "make-dataset", help="simulate logged field days for model training",
        description="Simulate identification days of the ACUREX field (feedforward operating points plus "
        "flow steps, clouds) and write them as MCAP logs and parquet tables with a manifest.",
    )
    p.add_argument("--days", type=int, required=True, help="number of days")
    p.add_argument("--seed", type=seed, default=0, help="seed (days, clouds, excitation, noise)")
    p.add_argument("--batch-size", type=int, default=8,
                   help="days simulated at once on the batched plant (the days do not depend on it)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    plant_option(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_make_dataset)

    p = sub.add_parser(
        "train", help="train a neural state-space model (eq. 7) from logged data",
        description="Train the neural state-space model of the paper by backprop-through-time on the free-run "
        "error of logged data (CSV, parquet or MCAP). Columns are names or NAME=EXPRESSION (numbers, columns, + - * / **, comparisons, and/or/not, math functions).",
    )
    p.add_argument("--data", type=Path, nargs="+", required=True, help="training files")
    p.add_argument("--inputs", nargs="+", required=True, help="input columns (NAME or NAME=EXPR)")
    p.add_argument("--output", required=True, help="output column")
    p.add_argument("--time-col", default="time_s", help="time column in seconds")
    p.add_argument("--ts", type=float, default=15.0, help="model sample time [s]")
    p.add_argument("--where", help="condition selecting operating rows, e.g. 'focus > 0.5 and mass_flow_kg_s > 0.5'")
    p.add_argument("--val-data", type=Path, nargs="+", help="validation files (early stopping)")
    p.add_argument("--states", type=int, default=2, help="hyperstate dimension (paper: 2)")
    p.add_argument("--hidden", type=int, help="tanh width (default: = states, the paper)")
    p.add_argument("--input-in-tanh", action="store_true", help="inputs also inside the tanh (not in the paper)")
    p.add_argument("--volume-step", metavar="FLOW_COL", default=None,
                   help="the input (by name) whose pumped volume sets each sample's step: the state advances by "
                        "the fraction flow/max training flow of eq. (7)'s step (not in the paper; "
                        "workbench.model.nssnn)")
    p.add_argument("--iterations", type=int, default=1000, help="Adam iterations at most")
    p.add_argument("--window", type=int, default=120, help="multiple-shooting window [samples]")
    p.add_argument("--lr", type=float, default=0.01, help="Adam learning rate")
    p.add_argument("--lbfgs", type=int, default=0, help="L-BFGS polish iterations")
    p.add_argument("--bound", choices=["paper", "strict"], default="paper", help="stability bound to enforce")
    p.add_argument("--level-shift", type=float, nargs="+", default=[], metavar="DELTA_C",
                   help="level augmentation: also train on copies of the data with the output and the "
                        "--level-input columns shifted by each DELTA_C [°C] (e.g. -50 -100)")
    p.add_argument("--level-input", nargs="+", default=[], metavar="NAME",
                   help="input names shifted with the output by --level-shift (e.g. t_in_c)")
    p.add_argument("--linear-warmup", type=int, default=0, metavar="N",
                   help="first fit the linear part alone (W_D held at 0) for N Adam iterations (0: none)")
    p.add_argument("--nonlinear-lr", type=float, metavar="LR",
                   help="Adam learning rate of the full model after --linear-warmup (default: --lr)")
    p.add_argument("--seed", type=seed, default=0, help="seed")
    p.add_argument("--out", type=Path, required=True, help="checkpoint file (.pt)")
    _data_options(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_train)


def _register_use(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate", help="free-run error of a checkpoint on logged data",
        description="Simulate each contiguous segment free-running from an initial state estimated on its first "
        "20 samples; report free_run_rmse, free_run_mae (output unit) and n_samples over the rest, and the "
        "RMSE of the prediction HORIZON samples ahead from the state the UKF filters; writes the measured output, "
        "the free run and the prediction, with their errors, as a figure.",
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="checkpoint file")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="data files")
    p.add_argument("--where", help="condition selecting operating rows (the same expression language)")
    p.add_argument("--time-col", help="time column (default: the one used in training)")
    p.add_argument("--horizon", type=int, default=10, help="prediction horizon of the k-step prediction [samples]")
    p.add_argument("--out", type=Path, help="write predictions.parquet, metrics.json and figure.svg/.png here "
                   "(default runs/evaluate-CHECKPOINT)")
    _data_options(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "adapt", help="replay logged data through the dual UKF (online adaptation)",
        description="Replay logged data through the paper's dual unscented Kalman filter and report, for the "
        "adapted and the frozen model, one_step_rmse and horizon_rmse (prediction HORIZON samples ahead from "
        "the filtered state with the logged future inputs), plus jitter repairs and skipped samples.",
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="checkpoint file")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="data files")
    p.add_argument("--where", help="condition selecting operating rows (the same expression language)")
    p.add_argument("--time-col", help="time column (default: the one used in training)")
    p.add_argument("--horizon", type=int, default=10, help="prediction horizon [samples]")
    p.add_argument("--preset", default="replay", choices=["replay", "paper-5.1", "paper-5.2"],
                   help="filter settings: replay (tuned for replays of logged data) or the paper's")
    p.add_argument("--mu", type=float, help="forgetting factor (overrides the preset)")
    p.add_argument("--adapted", choices=ADAPTED_CHOICES,
                   help="what the parameter filter estimates: all the weights, the input and output gains, or "
                        "the optical efficiency factor on the inputs proportional to the sun (default: the preset's, all)")
    p.add_argument("--pww", type=float, help="initial covariance of the parameter filter Pww(0) = PWW·I")
    p.add_argument("--pxx", type=float, help="initial state covariance Pxx(0) = PXX·I")
    p.add_argument("--r-output", type=float, help="measurement noise variance [output unit²]")
    p.add_argument("--q-x", type=float, help="state process noise variance (scaled units)")
    p.add_argument("--settle", type=int, metavar="N",
                   help="hold the weights for the first N samples of each segment while the state filter "
                        "settles (default: the unscored warm-up, 20 samples; 0 = adapt from the first sample)")
    p.add_argument("--date", default="2000-01-01", help="date of the log for MCAP timestamps")
    p.add_argument("--out", type=Path, help="write log.mcap, replay.parquet, figure.svg/.png, metrics.json here")
    _data_options(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_adapt)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the commands of this module to the ``workbench`` parser."""
    _register_training(sub)
    _register_use(sub)
