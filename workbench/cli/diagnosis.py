"""Commands on fault diagnosis: ``make-faultset``, ``train-classifier`` and ``eval-classifier``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from workbench.cli.common import output_options, overwrite_option, plant_option, print_json, print_table, progress_bar
from workbench.cli.common import seed
from workbench.datasets.faultset import load_faultset, make_faultset
from workbench.diagnosis.classifier_training import train_classifier
from workbench.diagnosis.classifiers import ClassifierConfig, load_classifier, save_classifier
from workbench.diagnosis.metrics import classification_metrics, detection_metrics, macro_f1_interval
from workbench.errors import ConfigError, DataError
from workbench.io.atomic import atomic_directory
from workbench.io.output import check_output_dir, check_output_file
from workbench.io.strict_json import dumps
from workbench.io.summary_plots import plot_confusion
from workbench.sim.plant_spec import load_plant

__all__ = ["register"]


def cmd_make_faultset(args: argparse.Namespace) -> int:
    plant = load_plant(args.plant)
    if not (math.isfinite(args.onset_from_min) and 0.0 <= args.onset_from_min <= 30.0):
        raise ConfigError(f"--onset-from-min must be in 0 to 30 min, got {args.onset_from_min}")
    check_output_dir(args.out, "make-faultset", args.overwrite)
    with progress_bar(not args.no_progress, "fault cases", "case") as progress:
        manifest = make_faultset(args.n, args.seed, args.out, workers=args.workers, batch_size=args.batch_size,
                                 progress=progress, plant=plant, earliest_onset_s=60.0 * args.onset_from_min)
    report = {"out": str(args.out), "n": args.n, "seed": args.seed, "plant": plant.name,
              "content_hash": manifest["content_hash"], "classes": manifest["classes"]}
    if args.json:
        print_json(report)
    else:
        print(f"{args.n} fault case(s) -> {args.out}/faultset.parquet (content hash {manifest['content_hash'][:12]})")
    return 0


def cmd_train_classifier(args: argparse.Namespace) -> int:
    check_output_file(args.out, args.overwrite)
    config = ClassifierConfig(kind=args.kind, epochs=args.epochs, hidden=args.hidden, lr=args.lr,
                              lr_schedule=args.lr_schedule, seed=args.seed, members=args.members)
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    sets = [load_faultset(d) for d in args.data]
    x, y = np.concatenate([fs.x for fs in sets]), np.concatenate([fs.y for fs in sets])
    # case numbers restart in every set: shift each set's past the previous ones
    offsets = np.cumsum([0] + [int(fs.table["case_id"].max()) + 1 for fs in sets[:-1]])
    case_ids = np.concatenate([fs.table["case_id"].to_numpy() + off for fs, off in zip(sets, offsets)])
    features, classes = sets[0].features, sets[0].classes
    with progress_bar(not args.no_progress, f"train {args.kind}", "epoch" if args.members == 1 else "model") as progress:
        clf = train_classifier(x, y, features, classes, config, progress=progress, case_ids=case_ids,
                               workers=args.workers)
    clf.info["data"] = [{"path": str(d), "content_hash": fs.content_hash} for d, fs in zip(args.data, sets)]
    save_classifier(clf, args.out)
    report = {"out": str(args.out), "kind": args.kind, "samples": int(len(y)), "final_loss": clf.info["loss_history"][-1],
              "wall_time_s": clf.info["wall_time_s"]}
    if args.kind == "fuzzy":
        report["rules"] = clf.rules()
    if args.json:
        print_json(report)
    else:
        print(f"{args.kind} classifier trained on {len(y)} samples -> {args.out}")
        for line in report.get("rules", []):
            print("  " + line)
    return 0


def cmd_eval_classifier(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out is not None else Path("runs") / f"eval-classifier-{Path(args.checkpoint).stem}"
    check_output_dir(out, "eval-classifier", args.overwrite)
    fs = load_faultset(args.data)
    table, y, classes = fs.table, fs.y, fs.classes
    case_ids = table["case_id"].to_numpy()
    if args.valve_states == "on" and fs.loops_out is None:
        raise DataError(f"--valve-states on: {args.data} records no valve states (a fault set from an older "
                        "version; make it again, or use --valve-states off)")
    loops_out = None if args.valve_states == "off" else fs.loops_out

    def predictions(path: Path) -> np.ndarray:
        clf = load_classifier(path)
        unknown = [f for f in clf.features if f not in fs.features]
        if unknown:
            raise DataError(f"{path}: reads features {unknown}, which {args.data} does not have")
        if clf.classes != classes:
            raise DataError(f"{path}: classes {clf.classes}, but {args.data} has {classes}")
        # a classifier of fewer features (an older one) reads its own columns
        return clf.predict(fs.x[:, [fs.features.index(f) for f in clf.features]], case_ids=case_ids,
                           loops_out=loops_out)

    pred = predictions(args.checkpoint)
    report = {"checkpoint": str(args.checkpoint), "data": str(args.data), "valve_states": loops_out is not None,
              **classification_metrics(y, pred, classes),
              "macro_f1_ci95": list(macro_f1_interval(case_ids, y, pred, len(classes))),
              **detection_metrics(table, y, pred)}
    if args.baseline:
        base = predictions(args.baseline)
        report["baseline"] = {"checkpoint": str(args.baseline), "macro_f1": classification_metrics(y, base, classes)["macro_f1"],
                              "macro_f1_difference_ci95": list(macro_f1_interval(case_ids, y, pred, len(classes),
                                                                                 y_pred_baseline=base))}
        report["baseline"]["macro_f1_difference"] = report["macro_f1"] - report["baseline"]["macro_f1"]
    report["out"] = str(out)
    with atomic_directory(out, marker="eval-classifier") as tmp:
        plot_confusion(report["confusion_matrix"], classes, tmp / "confusion.png",
                       f"{Path(args.checkpoint).name} on {Path(args.data).name}",
                       f1=[report["per_class"][c]["f1"] if c in report["per_class"] else None for c in classes])
        (tmp / "metrics.json").write_text(dumps(report, indent=2) + "\n")
    if args.json:
        print_json(report)
    else:
        lo, hi = report["macro_f1_ci95"]
        print_table({"valve states": "used" if report["valve_states"] else "not used",
                     **{k: report[k] for k in ("accuracy", "macro_f1")},
                     "macro_f1_ci95 (cases resampled)": f"{lo:.3f} to {hi:.3f}",
                     **{k: report[k] for k in ("detection_delay_mean_samples", "detection_delay_max_samples",
                                               "false_alarm_rate", "missed_detection_rate")}})
        if args.baseline:
            b = report["baseline"]
            lo, hi = b["macro_f1_difference_ci95"]
            print(f"  against {args.baseline}: macro_f1 {b['macro_f1']:.4g}, difference {b['macro_f1_difference']:+.4f} "
                  f"(95 % interval {lo:+.4f} to {hi:+.4f}, cases resampled)")
        print(f"  confusion matrix and per-class F1: {out / 'confusion.svg'} and .png; metrics: {out / 'metrics.json'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the commands of this module to the ``workbench`` parser."""
    p = sub.add_parser("make-faultset", help="labelled fault set from a simulation campaign",
                       description="Simulate N short cases (random day, clouds, fault kind, onset, magnitude, "
                       "duration; fault-free cases included) in parallel; write faultset.parquet and a manifest.")
    p.add_argument("--n", type=int, required=True, help="number of cases")
    p.add_argument("--seed", type=seed, default=0, help="seed")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument("--batch-size", type=int, default=32,
                   help="cases simulated at once on the batched plant (the set does not depend on it)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--onset-from-min", type=float, default=5.0,
                   help="earliest fault onset after a case's start [min], 0 to 30")
    plant_option(p)
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_make_faultset)

    p = sub.add_parser("train-classifier", help="train a fault-isolation classifier",
                       description="Train the neuro-fuzzy (Takagi-Sugeno), the neural or the recurrent isolation classifier on fault sets.")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="fault-set directories (their rows are pooled)")
    p.add_argument("--kind", choices=["fuzzy", "neural", "recurrent"], required=True,
                   help="classifier kind: fuzzy (Takagi-Sugeno rules), neural (per-sample MLP), recurrent (GRU over each case)")
    p.add_argument("--epochs", type=int, default=40, help="training epochs")
    p.add_argument("--hidden", type=int, default=64, help="width of the neural and recurrent models")
    p.add_argument("--lr", type=float, default=3e-3, help="Adam learning rate")
    p.add_argument("--lr-schedule", choices=["constant", "cosine"], default="constant",
                   help="constant learning rate or cosine annealing to 0 over the epochs")
    p.add_argument("--seed", type=seed, default=0, help="seed (of the first member: member i has SEED + i)")
    p.add_argument("--members", type=int, default=1,
                   help="train an ensemble of this many models, their log-probabilities averaged")
    p.add_argument("--workers", type=int, default=1, help="parallel processes for an ensemble's members")
    p.add_argument("--out", type=Path, required=True, help="classifier file (.pt)")
    output_options(p)
    overwrite_option(p)
    p.set_defaults(func=cmd_train_classifier)

    p = sub.add_parser("eval-classifier", help="evaluate a classifier on a fault set",
                       description="Accuracy, macro-F1 with its 95% interval over resampled cases, per-class "
                       "precision and recall, confusion matrix (also as a figure), detection delay, false-alarm and "
                       "missed-detection rates; with --baseline, the difference to another classifier (both "
                       "deciding alike, with or without the valve states).")
    p.add_argument("--checkpoint", type=Path, required=True, help="classifier file")
    p.add_argument("--data", type=Path, required=True, help="fault-set directory")
    p.add_argument("--out", type=Path, help="output directory: metrics.json and confusion.svg/.png (the confusion "
                   "matrix and per-class F1); default runs/eval-classifier-CHECKPOINT")
    p.add_argument("--baseline", type=Path,
                   help="another classifier file: also report the macro-F1 difference and its 95%% interval "
                   "(paired, the same cases resampled for both)")
    p.add_argument("--valve-states", choices=["auto", "on", "off"], default="auto",
                   help="decide with the set's valve states (a loop disconnection where they report loops out, "
                   "never elsewhere): on, off (from the residuals alone), or auto (on where the set records them)")
    output_options(p, progress=False)
    overwrite_option(p)
    p.set_defaults(func=cmd_eval_classifier)
