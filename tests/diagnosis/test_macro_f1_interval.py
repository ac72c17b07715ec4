"""The macro-F1's interval over resampled cases (workbench.diagnosis.metrics)."""

import numpy as np
import pytest

from workbench.diagnosis.metrics import classification_metrics, macro_f1_interval

CLASSES = ["none", "a", "b", "c"]


def _cases(n_cases: int, seed: int, length: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cases of ``length`` samples: fault-free, then one fault from sample 20; the
    prediction right with probability 0.8 per sample."""
    rng = np.random.default_rng(seed)
    ids, y, p = [], [], []
    for c in range(n_cases):
        yc = np.zeros(length, dtype=int)
        yc[20:] = rng.integers(1, len(CLASSES))
        pc = np.where(rng.random(length) < 0.8, yc, rng.integers(0, len(CLASSES), length))
        ids.append(np.full(length, c))
        y.append(yc)
        p.append(pc)
    return np.concatenate(ids), np.concatenate(y), np.concatenate(p)


def test_interval_of_identical_cases_is_the_point_estimate():
    # every resample holds copies of one case, so its macro-F1 is that case's, exactly
    ids, y, p = _cases(1, seed=0)
    copies = 30
    ids_n = np.concatenate([ids + 1000 * i for i in range(copies)])
    y_n, p_n = np.tile(y, copies), np.tile(p, copies)
    point = classification_metrics(y_n, p_n, CLASSES)["macro_f1"]
    lo, hi = macro_f1_interval(ids_n, y_n, p_n, len(CLASSES))
    assert lo == pytest.approx(point, abs=1e-12) and hi == pytest.approx(point, abs=1e-12)


def test_interval_holds_the_estimate_and_narrows_as_one_over_root_n():
    ids, y, p = _cases(50, seed=1)
    point = classification_metrics(y, p, CLASSES)["macro_f1"]
    lo, hi = macro_f1_interval(ids, y, p, len(CLASSES), seed=2)
    assert lo < point < hi
    ids4, y4, p4 = _cases(800, seed=3)
    lo4, hi4 = macro_f1_interval(ids4, y4, p4, len(CLASSES), seed=2)
    # 16 times the cases: the width falls by about 4 (the bootstrap's spread ~ 1/sqrt(n))
    assert 0.1 < (hi4 - lo4) / (hi - lo) < 0.4


def test_interval_is_reproducible_and_rejects_bad_input():
    ids, y, p = _cases(20, seed=4)
    assert macro_f1_interval(ids, y, p, len(CLASSES), seed=5) == macro_f1_interval(ids, y, p, len(CLASSES), seed=5)
    with pytest.raises(ValueError, match="differ in length"):
        macro_f1_interval(ids[:-1], y, p, len(CLASSES))
    with pytest.raises(ValueError, match="level"):
        macro_f1_interval(ids, y, p, len(CLASSES), level=1.0)
    with pytest.raises(ValueError, match="n_resamples"):
        macro_f1_interval(ids, y, p, len(CLASSES), n_resamples=0)
    with pytest.raises(ValueError, match="y_pred holds classes outside 0..3"):
        macro_f1_interval(ids, y, p + 1, len(CLASSES))
    with pytest.raises(ValueError, match="no samples"):
        macro_f1_interval(ids[:0], y[:0], p[:0], len(CLASSES))


def test_paired_difference_of_a_classifier_with_itself_is_zero():
    ids, y, p = _cases(30, seed=6)
    assert macro_f1_interval(ids, y, p, len(CLASSES), y_pred_baseline=p) == (0.0, 0.0)


def test_paired_difference_sees_a_small_uniform_gain_the_two_intervals_do_not():
    # the baseline errs on a further 3 % of the samples of every case
    ids, y, p = _cases(100, seed=7)
    rng = np.random.default_rng(8)
    worse = np.where(rng.random(len(y)) < 0.03, (y + 1) % len(CLASSES), p)
    gain = classification_metrics(y, p, CLASSES)["macro_f1"] - classification_metrics(y, worse, CLASSES)["macro_f1"]
    lo, hi = macro_f1_interval(ids, y, p, len(CLASSES), y_pred_baseline=worse)
    assert 0 < lo < gain < hi
    # alone, the two classifiers' intervals overlap
    a, b = macro_f1_interval(ids, y, p, len(CLASSES)), macro_f1_interval(ids, y, worse, len(CLASSES))
    assert a[0] < b[1]
    with pytest.raises(ValueError, match="differ in length"):
        macro_f1_interval(ids, y, p, len(CLASSES), y_pred_baseline=worse[:-1])
