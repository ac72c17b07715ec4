"""Labelled fault sets from a simulation campaign.

Each case is a short closed-loop run (pi-ff) of a random July day with random clouds, with
one random fault (kind, onset, magnitude, duration) or none. After the run, the residual
generator replays the run's raw readings (:mod:`workbench.diagnosis.residual_batch`) and
the field-model residual (:mod:`workbench.diagnosis.field_model`) runs on them, both for a
batch of cases at once and with the field's nominal models; every sample becomes one row of
the table, holding the residuals (``res_*``) and readings with the ground-truth class of the fault active at that
sample. The classifiers' features (:func:`workbench.diagnosis.features.features`) are
computed from these rows per case when a set is loaded (:func:`load_faultset`), so a change
of features needs no new simulation. Cases run in parallel over a process pool; the set is
a parquet table plus a manifest (seed, cases, content hash); it is reproducible from its seed.

Examples
--------
>>> import numpy as np
>>> case = make_case(0, np.random.default_rng(2002))
>>> case.scenario["name"], case.scenario["end"] > case.scenario["start"]
('case-00000', True)
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from workbench.control.registry import ControllerContext, make_controller
from workbench.datasets.random_day import DayDistribution, draw_day
from workbench.datasets.random_fault import random_fault
from workbench.diagnosis.features import CLASSES, CLASSIFIER_RESIDUALS, FEATURES, LONG_WINDOW, RAW_COLUMNS, WINDOW
from workbench.diagnosis.features import table_features
from workbench.diagnosis.field_model import READINGS as FIELD_MODEL_READINGS
from workbench.diagnosis.field_model import field_model_residuals
from workbench.diagnosis.residual_batch import replay_residuals_batch
from workbench.errors import ConfigError, DataError
from workbench.io.atomic import atomic_directory
from workbench.io.manifest import file_sha256, read_manifest, write_manifest
from workbench.model.checkpoint import load_checkpoint
from workbench.parallel import torch_threads, worker_init
from workbench.physics.field import NOMINAL_FIELD
from workbench.progress import ProgressCallback, report
from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
from workbench.signals import SIGNALS
from workbench.sim.plant_spec import PLANT_PRESETS, PlantSpec
from workbench.sim.run_world import draw_for_run
from workbench.sim.runner import run_batch
from workbench.sim.scenarios import Scenario

__all__ = ["CASE_MINUTES", "CASE_DAYS", "EARLIEST_ONSET_S", "LOOPS_OPEN", "FaultSet", "Case", "make_case", "run_cases",
           "run_case", "load_faultset", "make_faultset"]

#: Length of a case [min].
CASE_MINUTES = 90
#: The days of the cases: 15 June to 15 August 2002, starting between 11:00 and 15:00.
CASE_DAYS = DayDistribution(date_from="2002-06-15", date_to="2002-08-15", start_minute=(11 * 60, 15 * 60),
                            duration_min=CASE_MINUTES, cloudiness_p=(0.4, 0.4, 0.2), t_in_start_c=(150.0, 185.0),
                            reference_level_c=(235.0, 275.0))
#: Earliest fault onset after a case's start [s]: the plant is still in its start transient.
EARLIEST_ONSET_S = 300.0
#: Column of the control room's count of open loops [-] (the valve states), beside the
#: readings: not a feature, but what the classifiers' decision takes as given
#: (:meth:`workbench.diagnosis.classifiers.Classifier.predict`, ``loops_out``).
LOOPS_OPEN = "loops_open"
_CASE_TEMPLATE = Scenario(name="case", description="fault-set case", date="2002-06-15", start="11:00", end="12:30",
                          reference=(("11:00", 250.0),))


@dataclass
class FaultSet:
    """A loaded fault set.

    Attributes
    ----------
    table : DataFrame
        One row per sample of each case (``case_id``, ``time_s``, ``label``, residuals, readings).
    x : (N, D) feature rows.
    y : (N,) class indices into ``classes``.
    features, classes : list of str
    content_hash : str or None
        The manifest's content hash (None without a manifest).
    loops_out : (N,) bool or None
        Where the valve states report fewer loops open than the field has (None: a set
        made before they were recorded).
    """

    table: pd.DataFrame
    x: np.ndarray
    y: np.ndarray
    features: list[str]
    classes: list[str]
    content_hash: str | None = None
    loops_out: np.ndarray | None = None


def load_faultset(directory: str | Path) -> FaultSet:
    """Read ``directory/faultset.parquet``, check it and compute the features.

    Raises
    ------
    FileNotFoundError
        No fault set there.
    DataError
        Missing columns, unknown labels or non-finite features, naming them.
    """
    path = Path(directory) / "faultset.parquet"
    if not path.exists():
        raise FileNotFoundError(f"no fault set at {path} (make one with `workbench make-faultset`)")
    table = pd.read_parquet(path)
    missing = [c for c in ("case_id", "label", *RAW_COLUMNS) if c not in table.columns]
    if missing:
        raise DataError(f"{path}: missing columns {missing} (a fault set from an older version? make it again)")
    unknown = sorted(set(table["label"]) - set(CLASSES))
    if unknown:
        raise DataError(f"{path}: unknown labels {unknown}")
    x = table_features(table).to_numpy()
    if not np.all(np.isfinite(x)):
        raise DataError(f"{path}: features hold non-finite values")
    y = table["label"].map({c: i for i, c in enumerate(CLASSES)}).to_numpy()
    digest = read_manifest(directory).get("content_hash") if (Path(directory) / "manifest.json").exists() else None
    loops_out = None
    if LOOPS_OPEN in table:
        loops_open = table[LOOPS_OPEN].to_numpy()
        bad = ~np.isin(loops_open, np.arange(NOMINAL_FIELD.n_loops + 1))
        if bad.any():
            raise DataError(f"{path}: {LOOPS_OPEN} must count open loops, 0 to {NOMINAL_FIELD.n_loops}; "
                            f"got {loops_open[bad][0].item()!r} in row {int(np.flatnonzero(bad)[0])}")
        loops_out = loops_open < NOMINAL_FIELD.n_loops
    return FaultSet(table, x, y, list(FEATURES), list(CLASSES), digest, loops_out)


@dataclass(frozen=True)
class Case:
    """One case of a fault set: its number, its run's seed, its scenario and its plant
    description (as dicts; the plant is drawn from the seed)."""

    case_id: int
    seed: int
    scenario: dict[str, Any]
    plant: dict[str, Any] = field(default_factory=lambda: PLANT_PRESETS["nominal"].to_dict())


def make_case(case_id: int, rng: np.random.Generator, plant: PlantSpec | None = None,
              earliest_onset_s: float = EARLIEST_ONSET_S) -> Case:
    """A random case: a day of :data:`CASE_DAYS`, then its fault (starting
    ``earliest_onset_s`` after the start at the earliest), then its run's seed."""
    day = draw_day(rng, CASE_DAYS, _CASE_TEMPLATE, name="case-{index:05d}", index=case_id)
    fault = random_fault(rng, day.start_s, day.end_s, earliest_onset_s=earliest_onset_s)
    day = replace(day, faults=(fault,) if fault else ())
    return Case(case_id, int(rng.integers(0, 2**31 - 1)), day.to_dict(), (plant or PLANT_PRESETS["nominal"]).to_dict())


def _fault_sensor(labels: str) -> str:
    """The reading a sensor fault hits (``t_out_c``, ``t_in_c``, ``irradiance_w_m2``,
    ``flow_l_s``) from the active-fault labels of a sample, or ``none``."""
    first = labels.split("|")[0] if labels else ""
    kind, _, signal = first.partition(":")
    return signal if kind.startswith("sensor_") and signal else "none"


def run_cases(cases: Sequence[Case]) -> list[pd.DataFrame]:
    """Simulate cases of equal length together on one batched plant; rows of residuals and
    readings (:data:`~workbench.diagnosis.features.RAW_COLUMNS`) with labels.

    Each case's rows equal those of simulating it alone (see
    :func:`~workbench.sim.runner.run_batch`).
    """
    scenarios = [Scenario.from_dict(c.scenario) for c in cases]
    controllers = [make_controller("pi-ff", context=ControllerContext(sample_time_s=sc.sample_time_s))
                   for sc in scenarios]
    plants = [PlantSpec.from_dict(c.plant) for c in cases]
    results = run_batch(scenarios, controllers, [c.seed for c in cases], plant=plants)
    # the residuals of all cases at once (they have the same length), on the nominal models
    readings = {name: np.stack([r.signals[name].to_numpy() for r in results])
                for name in {*SIGNALS, *FIELD_MODEL_READINGS}}
    field_res = field_model_residuals(NOMINAL_FIELD, {name: readings[name] for name in FIELD_MODEL_READINGS})
    with torch_threads(1):  # a recurrence of small tensor operations: a second thread only costs
        residuals = replay_residuals_batch(load_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL)), readings,
                                           np.stack([r.signals["flow_total_cmd_l_s"].to_numpy() for r in results]))
    frames = []
    for i, (case, result) in enumerate(zip(cases, results)):
        s = result.signals
        frame = pd.DataFrame({**{f"res_{r}": residuals[r][i] for r in CLASSIFIER_RESIDUALS if r in residuals},
                              "res_field_model_c": field_res[i]})
        for name in RAW_COLUMNS:
            if name not in frame:
                frame[name] = s[name].to_numpy()
        rows = frame[list(RAW_COLUMNS)].reset_index(drop=True)
        rows[LOOPS_OPEN] = s["loops_open"].to_numpy(dtype=np.int64)
        labels = s["faults"].astype(str).map(lambda v: v.split("|")[0].split(":")[0] if v else "none")
        rows.insert(0, "fault_sensor", s["faults"].astype(str).map(_fault_sensor).to_numpy())
        rows.insert(0, "label", labels.to_numpy())
        rows.insert(0, "time_s", s["time_s"].to_numpy())
        rows.insert(0, "case_id", case.case_id)
        rows["fault_kind"] = case.scenario["faults"][0]["kind"] if case.scenario["faults"] else "none"
        frames.append(rows)
    return frames


def run_case(case: Case) -> pd.DataFrame:
    """Simulate one case; rows of residuals and readings with labels."""
    return run_cases([case])[0]


def make_faultset(n: int, seed: int, out_dir: str | Path, workers: int = 1, batch_size: int = 32,
                  progress: ProgressCallback | None = None, plant: PlantSpec | None = None,
                  earliest_onset_s: float = EARLIEST_ONSET_S) -> dict[str, Any]:
    """Generate ``n`` cases into ``out_dir`` (faultset.parquet + manifest.json); returns the manifest.

    Cases run ``batch_size`` at a time on one batched plant, the batches spread over
    ``workers`` processes; the set does not depend on either. Each case draws its plant from
    ``plant`` (default nominal) and its seed; the draws are in the manifest.
    ``progress(cases done, n)``.
    """
    for name, value in (("n", n), ("workers", workers), ("batch_size", batch_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
    plant = plant or PLANT_PRESETS["nominal"]
    rng = np.random.default_rng(seed)
    cases = [make_case(i, rng, plant, earliest_onset_s) for i in range(n)]
    # enough batches to keep every worker busy, none larger than batch_size
    size = max(1, min(batch_size, math.ceil(n / workers)))
    batches = [cases[i:i + size] for i in range(0, n, size)]
    frames: list[pd.DataFrame] = []
    if workers == 1:
        for b in batches:
            frames += run_cases(b)
            report(progress, len(frames), n)
    else:
        with ProcessPoolExecutor(max_workers=min(workers, os.cpu_count() or 1), initializer=worker_init) as pool:
            for out in pool.map(run_cases, batches):
                frames += out
                report(progress, len(frames), n)
    table = pd.concat(frames, ignore_index=True)
    with atomic_directory(out_dir, marker="make-faultset") as tmp:
        table.to_parquet(tmp / "faultset.parquet", index=False)
        manifest = write_manifest(tmp, "workbench-faultset", {
            "seed": seed, "n": n, "classes": list(CLASSES), "columns": [*RAW_COLUMNS, LOOPS_OPEN],
            "features": list(FEATURES),
            "window": WINDOW, "long_window": LONG_WINDOW, "plant": plant.to_dict(), "earliest_onset_s": earliest_onset_s,
            "cases": [{"case_id": c.case_id, "seed": c.seed, "scenario": c.scenario,
                       "plant": draw_for_run(plant, c.seed, NOMINAL_FIELD.n_loops).to_dict()} for c in cases],
        }, content_hash=file_sha256(tmp / "faultset.parquet"))
    return manifest
