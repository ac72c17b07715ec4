"""The shipped simulated sets are reproducible from their manifests, and batching does not
change them: the reference values are the shipped files themselves (datasets/acurex-sim,
seed 2002; datasets/faultset-sim, seed 2002).

Batched and one-by-one runs agree exactly. Against the shipped files the comparison allows
1e-6 relative and 1e-5 absolute: the files were made with an adaptive integration of the
steady start (scipy's DOP853), whose outlet differs from the fixed-step one by up to 8e-7 °C,
and with the innovation residual's readings rounded to single precision (up to 8e-6 in its
value). Labels and readings' structure must agree exactly."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from workbench.datasets.faultset import Case, run_case, run_cases
from workbench.datasets.identification import make_dataset
from workbench.sim.runner import wall_time_columns

DATASETS = Path(__file__).resolve().parents[2] / "datasets"


def _without_timing(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=wall_time_columns(frame)).reset_index(drop=True)


def test_batched_identification_days_equal_the_shipped_ones(tmp_path):
    shipped = DATASETS / "acurex-sim"
    manifest = json.loads((shipped / "manifest.json").read_text())
    assert manifest["seed"] == 2002
    make_dataset(2, manifest["seed"], tmp_path / "ds", batch_size=2)  # the first two days of the same draw
    for stem in ("day_000", "day_001"):
        want = _without_timing(pd.read_parquet(shipped / f"{stem}.parquet"))
        got = _without_timing(pd.read_parquet(tmp_path / "ds" / f"{stem}.parquet"))
        pd.testing.assert_frame_equal(got, want, check_exact=False, rtol=1e-6, atol=1e-5)


def test_fault_cases_equal_the_shipped_rows():
    shipped = DATASETS / "faultset-sim"
    manifest = json.loads((shipped / "manifest.json").read_text())
    cases = [Case(c["case_id"], c["seed"], c["scenario"]) for c in manifest["cases"][:3]]
    frames = run_cases(cases)
    table = pd.read_parquet(shipped / "faultset.parquet")
    for case, got in zip(cases, frames):
        want = table[table["case_id"] == case.case_id].reset_index(drop=True)
        got = got.reset_index(drop=True)
        if "fault_sensor" not in want:  # a set made before labels named the failed sensor
            sensor = got.pop("fault_sensor")
            assert set(sensor[got["label"] == "none"]) <= {"none"}
        if "loops_open" not in want:  # a set made before the valve states were recorded
            assert (got.pop("loops_open")[got["label"] != "loop_disconnection"] == 10).all()
        pd.testing.assert_frame_equal(got, want, check_exact=False, rtol=1e-6, atol=1e-5)
        assert got["label"].tolist() == want["label"].tolist()


def test_batched_cases_equal_the_cases_run_alone():
    manifest = json.loads((DATASETS / "faultset-sim" / "manifest.json").read_text())
    cases = [Case(c["case_id"], c["seed"], c["scenario"]) for c in manifest["cases"][:3]]
    for batched, alone in zip(run_cases(cases), [run_case(c) for c in cases]):
        pd.testing.assert_frame_equal(batched.reset_index(drop=True), alone.reset_index(drop=True), check_exact=True)


def test_realistic_fault_cases_equal_the_shipped_rows_and_record_their_plants():
    """datasets/faultset-realistic (seed 3001): the cases' plants are drawn from the manifest's
    description and each case's seed, and the draws are recorded."""
    from workbench.physics.field import NOMINAL_FIELD
    from workbench.sim.plant_spec import PlantSpec
    from workbench.sim.run_world import draw_for_run

    shipped = DATASETS / "faultset-realistic"
    manifest = json.loads((shipped / "manifest.json").read_text())
    assert manifest["seed"] == 3001 and manifest["plant"]["name"] == "realistic"
    cases = [Case(c["case_id"], c["seed"], c["scenario"], manifest["plant"]) for c in manifest["cases"][:2]]
    for case, recorded in zip(cases, manifest["cases"]):
        draw = draw_for_run(PlantSpec.from_dict(manifest["plant"]), case.seed, NOMINAL_FIELD.n_loops)
        assert draw.to_dict() == recorded["plant"]
    table = pd.read_parquet(shipped / "faultset.parquet")
    for case, got in zip(cases, run_cases(cases)):
        want = table[table["case_id"] == case.case_id].reset_index(drop=True)
        got = got.reset_index(drop=True)
        if "loops_open" not in want:  # a set made before the valve states were recorded
            assert (got.pop("loops_open")[got["label"] != "loop_disconnection"] == 10).all()
        pd.testing.assert_frame_equal(got, want, check_exact=False, rtol=1e-6, atol=1e-5)
