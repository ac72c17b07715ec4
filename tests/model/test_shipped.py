"""The shipped dataset and checkpoints are what their manifests and metadata say."""

import hashlib
import json
from pathlib import Path

import pytest

from workbench.model.checkpoint import load_checkpoint
from workbench.model.data import load_segments
from workbench.model.evaluate import evaluate
from workbench.model.stability import is_stable

ROOT = Path(__file__).resolve().parents[2]
DATASET = ROOT / "datasets" / "acurex-sim"


def test_dataset_files_match_manifest():
    manifest = json.loads((DATASET / "manifest.json").read_text())
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((DATASET / name).read_bytes()).hexdigest() == digest, name
    assert manifest["days"] == 6 and manifest["seed"] == 2002


@pytest.mark.parametrize("name", ["acurex-paper.pt", "acurex-disturbances.pt", "acurex-physics.pt", "acurex-physics-warm.pt",
                                  "acurex-physics-volume.pt"])
def test_shipped_checkpoints_reproduce_their_recorded_validation(name):
    ckpt = load_checkpoint(ROOT / "checkpoints" / name)
    assert is_stable(ckpt.model)
    assert ckpt.outputs == ["t_out_c"] and ckpt.sample_time_s == 15.0
    segments, _ = load_segments([DATASET / "day_005.parquet"], ckpt.inputs, ckpt.outputs)
    rmse = evaluate(ckpt.model, segments)["free_run_rmse"]
    assert rmse == pytest.approx(ckpt.info["val_free_run_rmse"], rel=1e-6)
