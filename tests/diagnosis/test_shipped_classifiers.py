"""The shipped isolation classifiers fit the present features and classes, and they
classify datasets/faultset-realistic and datasets/faultset-sim, two of the sets they were
trained on (checkpoints/README.md), as a trained classifier does: a change of the features
that leaves them stale fails here."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workbench.diagnosis.classifiers import load_classifier
from workbench.datasets.faultset import load_faultset
from workbench.diagnosis.features import CLASSES, FEATURES
from workbench.diagnosis.metrics import classification_metrics

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("kind", ["fuzzy", "neural", "recurrent"])
@pytest.mark.parametrize("name", ["faultset-realistic", "faultset-sim"])
def test_shipped_classifier_matches_the_features_and_its_training_set(name, kind):
    faultset = load_faultset(ROOT / "datasets" / name)
    clf = load_classifier(ROOT / "checkpoints" / f"classifier-{kind}.pt")
    assert clf.features == list(FEATURES) and clf.classes == list(CLASSES)
    manifest = json.loads((ROOT / "datasets" / name / "manifest.json").read_text())
    assert manifest["content_hash"] in [d["content_hash"] for d in clf.info["data"]]
    pred = clf.predict(faultset.x, case_ids=faultset.table["case_id"].to_numpy())
    # a uniform guess scores about 1/12; a stale checkpoint (features shifted) scores far below these
    assert classification_metrics(faultset.y, pred, CLASSES)["macro_f1"] > 0.75
