"""Benchmark: fault diagnosis.

1. Isolation classifiers (the shipped recurrent, neural and fuzzy ones, trained on fault sets
   of seeds 2002 and 3001 to 3008, checkpoints/README.md) on a held-out fault set of
   :data:`HELDOUT_CASES` nominal cases generated here with another seed (7), so other days,
   magnitudes and onsets, deciding with the set's valve states (a reported disconnection):
   accuracy, macro-F1 and its 95 % interval over resampled cases (target macro-F1 ≥ 0.95),
   detection delay, false-alarm and missed-detection rates; for an ensemble also each
   member's macro-F1 alone; and where the gap to the target is: the macro-F1 with the first
   :data:`LATENCIES` samples after each onset excused when classified as no fault
   (``latency_excused_macro_f1``). From the residuals alone (``residuals_only``: a
   disconnection the valve states do not report) the macro-F1, its false alarms, the same
   latency-excused figures, and the macro-F1 with the confusions between a loop
   disconnection and an optical-efficiency loss (which take the same heat away) counted right.
2. The supervisor (residuals + CUSUM + step isolation): delays to the correction and to the
   alarm of ±10 °C outlet and inlet sensor offsets (target ≤ 4 samples); alarms on fault-free cloudy and clear
   days (target ≤ 0.5 % on cloudy days); paper-5.3 with nmpc-oc, diagnosis off and on:
   ``sensor_fault_true_mae_c`` (target ≤ 2 °C with it on), and the transient after loops 4
   and 6 are reconnected (``reconnection_*``: the dip, the dip the mix of the loops' outlets
   makes as the valves open, the overshoot, the IAE over 15 min), with the reconnection
   announced (the scenario's valve plan: the supervisor heats the open loops ahead of it) and,
   diagnosis on, without the announcement (``unannounced_on``).
Prints one JSON object.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.diagnosis.classifiers import Ensemble, load_classifier  # noqa: E402
from workbench.datasets.faultset import FaultSet, load_faultset, make_faultset  # noqa: E402
from workbench.diagnosis.features import CLASSES  # noqa: E402
from workbench.diagnosis.metrics import (classification_metrics, detection_metrics,  # noqa: E402
                                         latency_excused_macro_f1, macro_f1_interval)
from workbench.diagnosis.supervisor import CLASSES as SUP_CLASSES  # noqa: E402
from workbench.experiments.closed_loop import run_experiment  # noqa: E402
from workbench.sim.scenarios import SCENARIOS  # noqa: E402
from workbench.sim.faults import SensorOffset  # noqa: E402
from workbench.signals import clock_s  # noqa: E402
from _common import emit  # noqa: E402


#: Cases of the held-out set. A set's first n cases do not depend on how many follow, so
#: these extend the 240 cases of seed 7 the benchmark held out before 2026-12-13; three
#: times as many make the macro-F1's interval about 1/sqrt(3) as wide (±0.02 on 240).
HELDOUT_CASES = 720
#: Samples after each onset excused in ``latency_excused_macro_f1`` (1 and 2.5 min).
LATENCIES = (4, 10)
#: Two fault classes that remove the same heat from the field.
SAME_HEAT = ("loop_disconnection", "optical_efficiency_loss")


def _pair_counted_right(y: np.ndarray, pred: np.ndarray) -> float:
    """Macro-F1 with the confusions between the two classes of :data:`SAME_HEAT` counted right."""
    a, b = (CLASSES.index(c) for c in SAME_HEAT)
    merged = pred.copy()
    merged[(y == a) & (pred == b)] = a
    merged[(y == b) & (pred == a)] = b
    return classification_metrics(y, merged, CLASSES)["macro_f1"]


def classifiers() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        make_faultset(HELDOUT_CASES, seed=7, out_dir=Path(tmp) / "heldout", workers=2)
        return score_classifiers(load_faultset(Path(tmp) / "heldout"))


def score_classifiers(fs: FaultSet) -> dict:
    """The shipped classifiers on a fault set, deciding with its valve states: accuracy,
    macro-F1 with its interval, the detection metrics, per-class F1 and, for an ensemble,
    each member's macro-F1; and, from the residuals alone (a disconnection the valve states
    did not report), the macro-F1 and where its gap is."""
    out = {}
    table, x, y = fs.table, fs.x, fs.y
    if fs.loops_out is None:
        raise RuntimeError("the held-out set has no valve states (a fault set from an older version)")
    for kind in ("recurrent", "neural", "fuzzy"):
        clf = load_classifier(ROOT / "checkpoints" / f"classifier-{kind}.pt")
        ids = table["case_id"].to_numpy()
        pred = clf.predict(x, case_ids=ids, loops_out=fs.loops_out)
        alone = clf.predict(x, case_ids=ids)
        m = classification_metrics(y, pred, CLASSES)
        out[kind] = {"accuracy": m["accuracy"], "macro_f1": m["macro_f1"],
                     "macro_f1_ci95": list(macro_f1_interval(ids, y, pred, len(CLASSES))),
                     **detection_metrics(table, y, pred),
                     "per_class_f1": {k: v["f1"] for k, v in m["per_class"].items()},
                     "macro_f1_latency_excused": {str(n): latency_excused_macro_f1(table, y, pred, CLASSES, n)
                                                  for n in LATENCIES},
                     "residuals_only": {
                         "macro_f1": classification_metrics(y, alone, CLASSES)["macro_f1"],
                         "macro_f1_ci95": list(macro_f1_interval(ids, y, alone, len(CLASSES))),
                         "false_alarm_rate": detection_metrics(table, y, alone)["false_alarm_rate"],
                         "macro_f1_latency_excused": {str(n): latency_excused_macro_f1(table, y, alone, CLASSES, n)
                                                      for n in LATENCIES},
                         "macro_f1_same_heat_pair_counted_right": _pair_counted_right(y, alone)}}
        if isinstance(clf.model, Ensemble):
            out[kind]["member_macro_f1"] = [
                classification_metrics(y, dataclasses.replace(clf, model=member).predict(
                    x, case_ids=ids, loops_out=fs.loops_out), CLASSES)["macro_f1"]
                for member in clf.model.members]
    out["heldout_samples"] = int(len(y))
    return out


def sensor_delays() -> dict:
    """Samples from the onset of ±10 °C sensor offsets to the first sample isolated as that
    class (``alarm``) and to the first sample the reading is corrected (``corrected``: an inlet
    step is corrected at once and alarmed once the outlet has confirmed it)."""
    delays = {}
    base = dataclasses.replace(SCENARIOS["paper-5.1"], start="13:00", end="13:40")
    for signal in ("t_out_c", "t_in_c"):
        for sign in (+1, -1):
            onset = clock_s("13:20")
            fault = SensorOffset(signal=signal, offset=10.0 * sign, start_s=onset, duration_s=900.0)
            s = run_experiment(dataclasses.replace(base, faults=(fault,)), "nmpc-oc", seed=3, diagnosis=True).signals
            want = SUP_CLASSES.index(f"sensor_offset:{signal}")
            after = s[s["time_s"] >= onset].reset_index(drop=True)
            hits = np.flatnonzero(after["ctrl_diag_class"].to_numpy() == want)
            fixed = np.flatnonzero(after[f"ctrl_diag_bias_{signal}"].to_numpy() != 0.0)
            delays[f"{signal}{'+' if sign > 0 else '-'}10"] = {"alarm": int(hits[0]) if len(hits) else None,
                                                               "corrected": int(fixed[0]) if len(fixed) else None}
    return delays


def false_alarms() -> dict:
    out = {}
    for name in ("cloudy-day", "paper-5.1", "paper-5.2"):
        s = run_experiment(SCENARIOS[name], "nmpc-oc", seed=0, diagnosis=True).signals
        out[name] = {"alarm_fraction": float(s["ctrl_diag_alarm"].mean()),
                     "sensor_alarm_fraction": float(s["ctrl_diag_class"].isin([1.0, 2.0]).mean())}
    return out


PAPER_5_3_METRICS = ("sensor_fault_true_mae_c", "iae_c_h", "settled_mae_c", "max_t_out_c", "reconnection_dip_c",
                     "reconnection_mix_dip_c", "reconnection_overshoot_c", "reconnection_iae_c_h")


def paper_5_3() -> dict:
    out = {}
    for diag in (False, True):
        m = run_experiment(SCENARIOS["paper-5.3"], "nmpc-oc", seed=0, diagnosis=diag).metrics
        out["on" if diag else "off"] = {k: m[k] for k in PAPER_5_3_METRICS}
    unannounced = dataclasses.replace(SCENARIOS["paper-5.3"], valve_plan=())
    m = run_experiment(unannounced, "nmpc-oc", seed=0, diagnosis=True).metrics
    out["unannounced_on"] = {k: m[k] for k in PAPER_5_3_METRICS}
    return out


def main() -> None:
    emit("diagnosis", {"classifiers": classifiers(), "supervisor_delay_samples": sensor_delays(),
                      "supervisor_false_alarms": false_alarms(), "paper_5_3_nmpc_oc": paper_5_3()})


if __name__ == "__main__":
    main()
