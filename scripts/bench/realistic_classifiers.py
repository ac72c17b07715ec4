"""Benchmark: the shipped isolation classifiers on fault sets of ``realistic`` plants.

A held-out fault set of :data:`CASES` cases (seed 7, faults from minute 5) is generated twice,
on ``realistic`` plants and on the nominal one, by the user's ``make_faultset``; the shipped
recurrent classifier (trained on nominal plants) is scored on both: macro-F1 and its 95 %
interval over resampled cases (target ≥ 0.93 on realistic plants), false alarms (≤ 0.5 %),
pre-onset false alarms, detection and isolation delays. Prints one JSON object.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.datasets.faultset import load_faultset, make_faultset  # noqa: E402
from workbench.diagnosis.classifiers import load_classifier  # noqa: E402
from workbench.diagnosis.features import CLASSES  # noqa: E402
from workbench.diagnosis.metrics import classification_metrics, detection_metrics, macro_f1_interval  # noqa: E402
from workbench.sim.plant_spec import PLANT_PRESETS  # noqa: E402
from _common import emit  # noqa: E402

#: Cases of each held-out set.
CASES = 120


def score(plant: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        make_faultset(CASES, seed=7, out_dir=Path(tmp) / "set", workers=2, plant=PLANT_PRESETS[plant])
        fs = load_faultset(Path(tmp) / "set")
    clf = load_classifier(ROOT / "checkpoints" / "classifier-recurrent.pt")
    ids = fs.table["case_id"].to_numpy()
    pred = clf.predict(fs.x, case_ids=ids)
    m = classification_metrics(fs.y, pred, CLASSES)
    return {"cases": CASES, "macro_f1": m["macro_f1"], "macro_f1_ci95": list(macro_f1_interval(ids, fs.y, pred, len(CLASSES))),
            "per_class_f1": {k: v["f1"] for k, v in m["per_class"].items()}, **detection_metrics(fs.table, fs.y, pred)}


if __name__ == "__main__":
    emit("realistic_classifiers", {"recurrent": {"realistic": score("realistic"), "nominal": score("nominal")}})
