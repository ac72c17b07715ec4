"""Fault-diagnosis metrics, as public fault-diagnosis benchmarks report them.

Per sample: accuracy, per-class precision and recall, macro-F1 (over the classes present in
the labels), confusion matrix. Per case: detection delay (samples from fault onset to the
first alarm raised at or after it: an alarm that was already on before the onset is a false
alarm, not a detection), isolation delay (onset to the first sample from which the correct
class is held for ``hold`` samples), missed-detection rate (faulty cases never detected while
the fault is active); false-alarm rate on the fault-free samples, and on its own the rate on
the samples before the onset of faulty cases (and how many such cases alarm before onset). And a confidence
interval of the macro-F1 from resampling whole cases (:func:`macro_f1_interval`): a
case's samples are not independent, so the spread between sets of cases is what tells
whether two classifiers differ. And what the macro-F1 would be if a causal classifier's
first samples after each onset were excused (:func:`latency_excused_macro_f1`): how much of
a per-sample score is the latency a fault needs to show in the residuals at all.

Examples
--------
>>> import numpy as np
>>> m = classification_metrics(np.array([0, 0, 1, 1]), np.array([0, 1, 1, 1]), ["none", "fault"])
>>> m["accuracy"], round(m["macro_f1"], 3)
(0.75, 0.733)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

__all__ = ["macro_f1_interval", "classification_metrics", "detection_metrics", "latency_excused_macro_f1"]


def _macro_f1(cm: np.ndarray) -> np.ndarray:
    """Macro-F1 of confusion matrices (..., K, K) (true class by row), over the classes with
    support; a class never predicted has F1 0."""
    tp = np.diagonal(cm, axis1=-2, axis2=-1).astype(float)
    support, predicted = cm.sum(-1), cm.sum(-2)
    with np.errstate(invalid="ignore", divide="ignore"):
        f1 = np.where(support + predicted > 0, 2 * tp / (support + predicted), 0.0)
    present = support > 0
    return (f1 * present).sum(-1) / present.sum(-1)


def macro_f1_interval(case_ids: np.ndarray, y_true: np.ndarray, y_pred: np.ndarray, n_classes: int,
                      level: float = 0.95, n_resamples: int = 2000, seed: int = 0,
                      y_pred_baseline: np.ndarray | None = None) -> tuple[float, float]:
    """Percentile bootstrap interval of the macro-F1 over cases (Efron and Tibshirani, *An
    Introduction to the Bootstrap*, 1993, §13.3): the cases are drawn with replacement, all
    samples of a drawn case together, ``n_resamples`` times; returns the (1 − level)/2 and
    (1 + level)/2 quantiles.

    With ``y_pred_baseline`` (another classifier's predictions of the same samples), the
    interval of the difference macro-F1(y_pred) − macro-F1(y_pred_baseline), both on each
    resample's cases (a paired comparison: far narrower than the two intervals, since the
    cases that are hard for one are mostly hard for the other). An interval above 0 says
    the first classifier is better on cases like these.

    Raises
    ------
    ValueError
        No samples, arrays of different lengths, classes outside 0 … ``n_classes`` − 1,
        ``level`` outside (0, 1) or ``n_resamples`` < 1.
    """
    case_ids, y_true, y_pred = (np.asarray(a) for a in (case_ids, y_true, y_pred))
    lengths = [len(case_ids), len(y_true), len(y_pred)] + ([] if y_pred_baseline is None else [len(y_pred_baseline)])
    if len(set(lengths)) != 1:
        raise ValueError(f"macro_f1_interval: case_ids, y_true, y_pred and y_pred_baseline differ in length {lengths}")
    if len(y_true) == 0:
        raise ValueError("macro_f1_interval: no samples")
    for name, a in (("y_true", y_true), ("y_pred", y_pred), ("y_pred_baseline", y_pred_baseline)):
        if a is not None and not (np.min(a) >= 0 and np.max(a) < n_classes):
            raise ValueError(f"macro_f1_interval: {name} holds classes outside 0..{n_classes - 1} "
                             f"(from {np.min(a)} to {np.max(a)})")
    if not 0 < level < 1:
        raise ValueError(f"macro_f1_interval: level must be in (0, 1), got {level!r}")
    if n_resamples < 1:
        raise ValueError(f"macro_f1_interval: n_resamples must be >= 1, got {n_resamples!r}")
    _, case = np.unique(case_ids, return_inverse=True)
    n_cases = int(case.max()) + 1
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(n_cases, np.full(n_cases, 1.0 / n_cases), size=n_resamples)  # (resamples, cases)

    def resampled(pred: np.ndarray) -> np.ndarray:
        # one confusion matrix per case, flattened (cases, K·K); summed over each resample's cases
        per_case = np.zeros((n_cases, n_classes * n_classes))
        np.add.at(per_case, (case, y_true * n_classes + np.asarray(pred)), 1)
        return _macro_f1((counts @ per_case).reshape(n_resamples, n_classes, n_classes))

    scores = resampled(y_pred)
    if y_pred_baseline is not None:
        scores = scores - resampled(y_pred_baseline)
    lo, hi = np.quantile(scores, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def classification_metrics(y_true: np.ndarray, y_pred: np.ndarray, classes: Sequence[str]) -> dict:
    """Accuracy, macro-F1, per-class precision, recall and F1, and the confusion matrix."""
    k = len(classes)
    cm = np.zeros((k, k), dtype=np.int64)
    np.add.at(cm, (y_true, y_pred), 1)
    per_class = {}
    f1s = []
    for i, name in enumerate(classes):
        tp = cm[i, i]
        support = cm[i].sum()
        predicted = cm[:, i].sum()
        precision = tp / predicted if predicted else 0.0
        recall = tp / support if support else float("nan")
        if support:
            f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
            f1s.append(f1)
            per_class[name] = {"precision": float(precision), "recall": float(recall), "f1": float(f1), "support": int(support)}
    return {
        "accuracy": float(np.trace(cm) / cm.sum()),
        "macro_f1": float(np.mean(f1s)),
        "per_class": per_class,
        "confusion_matrix": cm.tolist(),
        "classes": list(classes),
    }


def _first_new_alarm(pred: np.ndarray, onset: int, end: int, none_index: int) -> int | None:
    """Samples from ``onset`` to the first alarm raised in [onset, end] — a fault class that the
    sample before did not hold: an alarm that was already on before the onset does not count."""
    window = pred[onset:end + 1]
    previous = pred[onset - 1:end] if onset > 0 else np.concatenate([[none_index], pred[:end]])
    hits = np.flatnonzero((window != none_index) & (window != previous))
    return int(hits[0]) if len(hits) else None


def _isolation_delay(true: np.ndarray, pred: np.ndarray, onset: int, end: int, hold: int) -> int | None:
    """Samples from ``onset`` to the first sample from which ``pred`` holds the true class for
    ``hold`` samples (within the fault), or None."""
    correct = (pred[onset:end + 1] == true[onset:end + 1]).astype(int)
    if len(correct) < hold:
        return None
    runs = np.convolve(correct, np.ones(hold, dtype=int), mode="valid")
    hits = np.flatnonzero(runs == hold)
    return int(hits[0]) if len(hits) else None


def _stats(values: list[int]) -> tuple[float, int | None]:
    return (float(np.mean(values)) if values else float("nan")), (int(np.max(values)) if values else None)


def detection_metrics(table: pd.DataFrame, y_true: np.ndarray, y_pred: np.ndarray, none_index: int = 0,
                      hold: int = 4) -> dict:
    """Detection and isolation delays, missed detections and false alarms; ``table`` needs
    ``case_id``.

    Examples
    --------
    >>> t = pd.DataFrame({"case_id": [0] * 8})
    >>> m = detection_metrics(t, np.array([0, 0, 0, 2, 2, 2, 2, 2]), np.array([0, 1, 1, 1, 2, 2, 2, 2]), hold=3)
    >>> m["detection_delay_mean_samples"], m["isolation_delay_mean_samples"], m["cases_alarmed_before_onset"]
    (1.0, 1.0, 1)
    """
    delays, isolation, missed, faulty_cases, early_cases = [], [], 0, 0, 0
    pre_onset_alarms = pre_onset_samples = 0
    frame = pd.DataFrame({"case": table["case_id"].to_numpy(), "true": y_true, "pred": y_pred})
    for _, g in frame.groupby("case", sort=False):
        true, pred = g["true"].to_numpy(), g["pred"].to_numpy()
        active = np.flatnonzero(true != none_index)
        if len(active) == 0:
            continue
        faulty_cases += 1
        onset, end = int(active[0]), int(active[-1])
        before = pred[:onset] != none_index
        pre_onset_alarms += int(before.sum())
        pre_onset_samples += onset
        early_cases += int(before.any())
        first = _first_new_alarm(pred, onset, end, none_index)
        if first is None:
            missed += 1
        else:
            delays.append(first)
        held = _isolation_delay(true, pred, onset, end, hold)
        if held is not None:
            isolation.append(held)
    fault_free = y_true == none_index
    detection_mean, detection_max = _stats(delays)
    isolation_mean, isolation_max = _stats(isolation)
    return {
        "detection_delay_mean_samples": detection_mean,
        "detection_delay_max_samples": detection_max,
        "isolation_delay_mean_samples": isolation_mean,
        "isolation_delay_max_samples": isolation_max,
        "isolation_hold_samples": hold,
        "isolated_share": len(isolation) / faulty_cases if faulty_cases else float("nan"),
        "missed_detection_rate": missed / faulty_cases if faulty_cases else float("nan"),
        "false_alarm_rate": float(np.mean(y_pred[fault_free] != none_index)) if fault_free.any() else float("nan"),
        "pre_onset_false_alarm_rate": pre_onset_alarms / pre_onset_samples if pre_onset_samples else float("nan"),
        "cases_alarmed_before_onset": early_cases,
        "faulty_cases": faulty_cases,
    }


def latency_excused_macro_f1(table: pd.DataFrame, y_true: np.ndarray, y_pred: np.ndarray, classes: Sequence[str],
                             latency_samples: int, none_index: int = 0) -> float:
    """Macro-F1 with each case's first ``latency_samples`` faulty samples excused when they are
    classified as no fault: those are counted as their true class. ``table`` needs ``case_id``.

    Per-sample labels switch to the fault at its onset, while a causal classifier can name
    it only once the residuals show it; the difference to :func:`classification_metrics`'
    macro-F1 is what that latency costs (a wrong fault class is never excused).

    Examples
    --------
    >>> t = pd.DataFrame({"case_id": [0] * 6})
    >>> y, p = np.array([0, 0, 1, 1, 1, 1]), np.array([0, 0, 0, 0, 1, 1])
    >>> round(classification_metrics(y, p, ["none", "fault"])["macro_f1"], 3)
    0.667
    >>> latency_excused_macro_f1(t, y, p, ["none", "fault"], 2)
    1.0
    """
    if isinstance(latency_samples, bool) or not isinstance(latency_samples, (int, np.integer)) or latency_samples < 0:
        raise ValueError(f"latency_samples must be an integer >= 0, got {latency_samples!r}")
    excused = np.asarray(y_pred).copy()
    true = np.asarray(y_true)
    cases = table["case_id"].to_numpy()
    for case in pd.unique(cases):
        rows = np.flatnonzero(cases == case)
        active = rows[true[rows] != none_index]
        if len(active):
            first = active[:latency_samples]
            late = first[excused[first] == none_index]
            excused[late] = true[late]
    return classification_metrics(true, excused, classes)["macro_f1"]
