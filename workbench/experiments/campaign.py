"""Campaigns: many closed-loop runs described as data, run in parallel, resumable.

The spec and its expansion into jobs live in :mod:`workbench.experiments.campaign_spec`:
every job is a pure function of its configuration and seed, so the
same campaign gives the same results on any backend, in any order.

:func:`run_campaign` executes the jobs on a backend (a local process pool by default, or
Ray) and stores each in its own directory ``jobs/<job_id>/`` (``result.json``, and
``signals.parquet`` when the spec keeps signals), written atomically by the driver only.
Jobs whose ``result.json`` says ``ok`` are skipped on a rerun (resumption); a job that
raises is stored with its error and traceback and does not stop the others; failed jobs
run again on the next resume. Jobs of equal sample time and length are simulated
``batch_size`` at a time on one batched plant (:func:`~workbench.sim.runner.run_batch`;
each job keeps its own controller, diagnosis, weather and instruments), with identical
results: the plant's PDE is the one part of a sample that vectorises across jobs.

Examples
--------
>>> from workbench.experiments.campaign_spec import spec_from_dict
>>> spec = spec_from_dict({"name": "demo", "scenarios": {"names": ["paper-5.1"]},
...                        "controllers": [{"name": "pi-ff"}]})
>>> [len(task) for task in chunks(expand(spec), batch_size=8)]
[1]
"""

from __future__ import annotations

import fcntl
import io
import json
import logging
import math
import os
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np
import pandas as pd
import torch

from workbench._version import __version__
from workbench.errors import ConfigError, DataError, WorkbenchError
from workbench.experiments.campaign_spec import CampaignSpec, expand
from workbench.experiments.closed_loop import build_controller as build_experiment_controller
from workbench.io.atomic import atomic_directory
from workbench.io.manifest import read_manifest, write_manifest
from workbench.loop import Controller
from workbench.parallel import one_torch_thread, worker_init
from workbench.progress import ProgressCallback, report
from workbench.sim.plant_spec import PLANT_PRESETS, PlantSpec
from workbench.sim.runner import run_batch
from workbench.sim.scenarios import Scenario, get_scenario
from workbench.validation import split_settings
from workbench.io.strict_json import dumps

__all__ = ["BACKENDS", "JOB_RESULT", "JOB_SIGNALS", "MANIFEST", "LOCK", "build_controller", "check_variants", "JobOutcome",
           "run_jobs", "chunks", "job_status", "run_campaign", "load_results"]

BACKENDS = ("local", "ray")
JOB_RESULT = "result.json"
JOB_SIGNALS = "signals.parquet"
MANIFEST = "campaign.json"
#: Lock file of a running campaign, in its folder.
LOCK = ".campaign.lock"


# Running one job ----------------------------------------------------------------------------
def build_controller(variant: dict[str, Any], scenario: Scenario, seed: int,
                     plant: PlantSpec | None = None) -> Controller:
    """The controller of a job's ``controller`` entry for its scenario, seed and plant, wrapped
    in the diagnosing supervisor when ``diagnosis`` is set (``supervisor.*`` options go to it;
    errors name the option)."""
    name = variant["name"]
    where = f"controllers[{variant.get('label', name)!r}].options"
    supervisor, options = split_settings(dict(variant.get("options", {})), "supervisor")
    return build_experiment_controller(name, scenario, seed, options, bool(variant.get("diagnosis")),
                                       supervisor, where=where, plant=plant)


def job_plant(job: dict[str, Any]) -> PlantSpec:
    """The plant description of a job (nominal when the job names none)."""
    return PlantSpec.from_dict(job["plant"]) if "plant" in job else PLANT_PRESETS["nominal"]


def check_variants(spec: CampaignSpec) -> None:
    """Build each controller variant once, with its options and the first value of each of its
    sweeps, so that a bad setting is refused before any job runs (naming the variant). Other
    failures are left to the jobs, which record them one by one."""
    day = get_scenario(spec.scenarios[0] if spec.scenarios else spec.random_days.template)  # type: ignore[union-attr]
    for variant in spec.controllers:
        first = {k: v[0] for k, v in variant.sweep.items() if isinstance(v, list)}
        try:
            build_controller({"label": variant.label, "name": variant.name, "diagnosis": variant.diagnosis,
                              "options": {**variant.options, **first}}, replace(day, faults=()), 0)
        except WorkbenchError:
            raise
        except Exception:  # noqa: BLE001 - not a setting's fault: the jobs will record it
            continue


@dataclass
class JobOutcome:
    """What a worker returns for one job (the driver stores it)."""

    job_id: str
    result: dict[str, Any]
    signals_parquet: bytes | None = None


def _outcome(job: dict[str, Any], run: Any, wall_s: float, keep_signals: bool) -> JobOutcome:
    metrics = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in run.metrics.items()}
    result = {"status": "ok", "job": job, "metrics": metrics, "wall_s": wall_s,
              "workbench_version": __version__}
    blob = None
    if keep_signals:
        buf = io.BytesIO()
        run.signals.to_parquet(buf, index=False)
        blob = buf.getvalue()
    return JobOutcome(job["job_id"], result, blob)


def _failure(job: dict[str, Any], exc: BaseException, wall_s: float) -> JobOutcome:
    return JobOutcome(job["job_id"], {
        "status": "failed", "job": job, "error": f"{type(exc).__name__}: {exc}",
        "traceback": "".join(traceback.format_exception(exc)), "wall_s": wall_s,
        "workbench_version": __version__,
    })


def run_jobs(jobs: Sequence[dict[str, Any]], keep_signals: bool = True) -> list[JobOutcome]:
    """Run a chunk of jobs (pure: results depend only on the jobs); never raises for a job.

    A chunk of several jobs is simulated on one batched plant; if that raises, every job of
    the chunk is rerun alone, so the failure stays with the job that caused it.
    """
    if len(jobs) > 1:
        started = time.perf_counter()
        try:
            scenarios = [Scenario.from_dict(j["scenario"]) for j in jobs]
            plants = [job_plant(j) for j in jobs]
            ctrls = [build_controller(j["controller"], sc, j["seed"], pl) for j, sc, pl in zip(jobs, scenarios, plants)]
            runs = run_batch(scenarios, ctrls, [j["seed"] for j in jobs], plant=plants)
        except Exception:  # noqa: BLE001 - isolate the failure below
            return [o for j in jobs for o in run_jobs([j], keep_signals)]
        wall = (time.perf_counter() - started) / len(jobs)
        return [_outcome(j, r, wall, keep_signals) for j, r in zip(jobs, runs)]
    job = jobs[0]
    started = time.perf_counter()
    try:
        scenario = Scenario.from_dict(job["scenario"])
        plant = job_plant(job)
        ctrl = build_controller(job["controller"], scenario, job["seed"], plant)
        run = run_batch([scenario], [ctrl], [job["seed"]], plant=plant)[0]
    except Exception as exc:  # noqa: BLE001 - a failed job is recorded, not raised
        return [_failure(job, exc, time.perf_counter() - started)]
    return [_outcome(job, run, time.perf_counter() - started, keep_signals)]


def chunks(jobs: Sequence[dict[str, Any]], batch_size: int, workers: int = 1) -> list[list[dict[str, Any]]]:
    """Tasks for the backend: jobs of equal sample time and length grouped.

    A group is cut into batches of at most ``batch_size``, and into at least ``workers``
    batches when it has the jobs for it, so that batching never idles a worker.
    """
    groups: dict[tuple[float, int], list[dict[str, Any]]] = {}
    for job in jobs:
        scenario = Scenario.from_dict(job["scenario"])
        groups.setdefault((scenario.sample_time_s, len(scenario.times_s())), []).append(job)
    tasks: list[tuple[int, list[dict[str, Any]]]] = []  # (samples per job, jobs)
    for (_, n_samples), members in groups.items():
        size = max(1, min(batch_size, math.ceil(len(members) / workers)))
        tasks += [(n_samples, members[i:i + size]) for i in range(0, len(members), size)]
    # the longest tasks first keeps the pool busy to the end
    return [task for _, task in sorted(tasks, key=lambda t: -t[0] * len(t[1]))]


# Backends -----------------------------------------------------------------------------------
def _local_backend(tasks: list[list[dict]], keep: bool, workers: int) -> Iterable[list[JobOutcome]]:
    if workers == 1:
        threads = torch.get_num_threads()
        one_torch_thread()  # as in the workers, so the results do not depend on the backend
        try:
            for t in tasks:
                yield run_jobs(t, keep)
        finally:
            torch.set_num_threads(threads)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers, initializer=worker_init) as pool:
        futures = [pool.submit(run_jobs, t, keep) for t in tasks]
        for fut in as_completed(futures):
            yield fut.result()


def _ray_backend(tasks: list[list[dict]], keep: bool, workers: int, address: str | None) -> Iterable[list[JobOutcome]]:
    try:
        import ray
    except ModuleNotFoundError as exc:
        raise ConfigError("the ray backend needs Ray: pip install 'workbench[ray]'") from exc
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
    try:
        remote = ray.remote(num_cpus=1)(_ray_task)
        pending = [remote.remote(t, keep) for t in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started_here:
            ray.shutdown()


def _ray_task(jobs: Sequence[dict[str, Any]], keep_signals: bool) -> list[JobOutcome]:
    one_torch_thread()
    return run_jobs(jobs, keep_signals)


# Driver -------------------------------------------------------------------------------------
def job_status(out_dir: Path, job_id: str) -> str | None:
    """``ok``, ``failed`` or None (not run) for a stored job."""
    path = out_dir / "jobs" / job_id / JOB_RESULT
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text()).get("status")
    except json.JSONDecodeError:
        return None


def _store(out_dir: Path, outcome: JobOutcome) -> None:
    with atomic_directory(out_dir / "jobs" / outcome.job_id) as tmp:
        if outcome.signals_parquet is not None:
            (tmp / JOB_SIGNALS).write_bytes(outcome.signals_parquet)
        (tmp / JOB_RESULT).write_text(dumps(outcome.result, indent=1) + "\n")


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    raw_spec: dict[str, Any] | None = None,
    on_outcome: Callable[[JobOutcome], None] | None = None,
    progress: ProgressCallback | None = None,
) -> dict[str, Any]:
    """Run (or resume) a campaign into ``out_dir``; returns counts of what happened.

    Parameters
    ----------
    spec : CampaignSpec
    out_dir : path
        Holds ``campaign.json`` (the spec and its job list) and ``jobs/<job_id>/``. A
        directory holding another campaign is refused.
    backend : 'local' or 'ray'
    workers : int, optional
        Processes (local) or CPUs of a locally started Ray (default: all cores).
    address : str, optional
        Ray cluster address (``ray://host:10001`` or ``auto``); without it a local Ray starts.
    on_outcome : callable, optional
        Called with each job's outcome as it is stored.
    progress : callable, optional
        ``progress(jobs done, jobs to run)``.

    Returns
    -------
    dict with ``jobs``, ``skipped`` (already done), ``ran``, ``ok``, ``failed``, ``wall_s``.

    Notes
    -----
    Jobs are identified by their configuration, not by the code that ran them: after
    changing the workbench, run into a new ``out_dir`` rather than resuming an old one.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    out_dir = Path(out_dir)
    check_variants(spec)
    jobs = expand(spec)
    with _campaign_lock(out_dir):
        _claim(out_dir, spec, jobs, raw_spec)
        todo = [j for j in jobs if job_status(out_dir, j["job_id"]) != "ok"]
        tasks = chunks(todo, spec.batch_size, workers)
        counts = {"jobs": len(jobs), "skipped": len(jobs) - len(todo), "ran": 0, "ok": 0, "failed": 0}
        started = time.perf_counter()
        stream = (_local_backend(tasks, spec.keep_signals, workers) if backend == "local"
                  else _ray_backend(tasks, spec.keep_signals, workers, address))
        for outcomes in stream:
            for o in outcomes:
                _store(out_dir, o)
                counts["ran"] += 1
                counts[o.result["status"]] += 1
                if on_outcome is not None:
                    on_outcome(o)
                report(progress, counts["ran"], len(todo))
        counts["wall_s"] = time.perf_counter() - started
    return counts


@contextmanager
def _campaign_lock(out_dir: Path) -> Iterator[None]:
    """Hold the campaign folder's lock file: a second campaign in the same folder is refused."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / LOCK, "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise ConfigError(f"another campaign is running in {out_dir} (its lock {out_dir / LOCK} is held); "
                              "wait for it or choose another --out") from exc
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _claim(out_dir: Path, spec: CampaignSpec, jobs: Sequence[dict[str, Any]], raw_spec: dict[str, Any] | None) -> None:
    """Write the campaign's manifest, or check that the folder holds this same campaign."""
    job_ids = [j["job_id"] for j in jobs]
    if (out_dir / MANIFEST).exists():
        old = read_manifest(out_dir, MANIFEST)
        if old.get("job_ids") != job_ids:
            raise ConfigError(f"{out_dir} holds another campaign ({old.get('name')!r}, {len(old.get('job_ids', []))} "
                              "jobs, different configurations); choose another --out")
        return
    write_manifest(out_dir, "workbench-campaign", {
        "name": spec.name, "description": spec.description, "spec": raw_spec if raw_spec is not None else {},
        "job_ids": job_ids, "keep_signals": spec.keep_signals}, name=MANIFEST)


def load_results(out_dir: str | Path) -> pd.DataFrame:
    """One row per stored job: ids, controller label, fault kind, status, error and metrics."""
    out_dir = Path(out_dir)
    if not (out_dir / MANIFEST).exists():
        raise ConfigError(f"{out_dir} is not a campaign directory (no {MANIFEST})")
    manifest = read_manifest(out_dir, MANIFEST)
    rows = []
    for job_id in manifest["job_ids"]:
        path = out_dir / "jobs" / job_id / JOB_RESULT
        if not path.exists():
            rows.append({"job_id": job_id, "status": "pending"})
            continue
        try:
            r = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise DataError(f"{path}: a damaged job result ({exc}); delete it and resume the campaign to run the "
                            "job again") from exc
        job = r["job"]
        rows.append({
            "job_id": job_id, "status": r["status"], "case": job["case"], "controller": job["controller"]["label"],
            "fault_kind": job["fault_kind"], "plant": job.get("plant", {}).get("name", "nominal"),
            "seed": job["seed"], "date": job["scenario"]["date"],
            "options": json.dumps(job["controller"]["options"], sort_keys=True), "wall_s": r.get("wall_s"),
            "error": r.get("error"), **{k: (np.nan if v is None else v) for k, v in r.get("metrics", {}).items()},
        })
    return pd.DataFrame(rows)
