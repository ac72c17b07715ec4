"""Benchmark: campaign throughput in simulated field-days per wall minute, of the commands.

A field-day is 24 h of simulated field time (so 16 fault-set cases of 90 min make one).
Each figure times the user's command itself, start to finish (the process start and its
imports included), in a subprocess, with 2 worker processes:

1. fault-set generation on ``realistic`` plants, as the shipped classifiers' sets are made:
   ``workbench make-faultset --n 320 --workers 2 --plant realistic`` (pi-ff, the residual
   generators replayed over each case), with its default batch of 32 cases on one batched
   plant; and, for the ratio, 32 cases batched against ``--batch-size 1``;
2. a pi-ff campaign of 16 random cloudy days (plant and PI only, where batching matters
   most), ``workbench campaign SPEC --workers 2``, batched against one by one;
3. a closed-loop ``nmpc-oc`` campaign of 16 random cloudy days (adaptive neural MPC), with
   and without diagnosis: each job has its own controller, and the jobs of a batch share one
   batched plant (without diagnosis also one by one, for the ratio); and one of 64 days, a
   Monte Carlo campaign's size, over which the command's start and each worker's first
   imports are spread.

The specs name no batch size, as a user's need not: the spec's default (32) applies, cut so
that each worker gets a batch (16 days: one batch of 8 per worker; 64 days: one of 32).

Medians of ``REPEATS`` repeats each (the host's speed wanders by tens of per cent within
minutes). The CPU time of the fault-set command and its workers is reported beside the
wall time.
"""

from __future__ import annotations

import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from workbench.experiments.campaign_spec import CampaignSpec

from _common import emit

WORKERS = 2
REPEATS = 3
MIN_PER_DAY = 24 * 60
CASE_MINUTES = 90
WORKBENCH = [sys.executable, "-m", "workbench"]
#: A campaign spec's batch size when it names none (the jobs of a batch share one batched plant).
DEFAULT_BATCH_SIZE = CampaignSpec.__dataclass_fields__["batch_size"].default


def timed(argv: list[str]) -> tuple[float, float, dict]:
    """Wall and CPU seconds (the command and its children) of one command, and its --json output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(proc.stdout)


def faultset(n: int, batch_size: int | None) -> dict:
    """``workbench make-faultset`` of ``n`` realistic cases (``batch_size`` None: its default)."""
    rates, cpus = [], []
    argv = ["make-faultset", "--n", str(n), "--seed", "11", "--workers", str(WORKERS), "--plant", "realistic"]
    if batch_size is not None:
        argv += ["--batch-size", str(batch_size)]
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmp:
            wall, cpu, _ = timed([*WORKBENCH, *argv, "--out", str(Path(tmp) / "set"), "--json", "--no-progress"])
        rates.append(n * CASE_MINUTES / MIN_PER_DAY / (wall / 60))
        cpus.append(cpu / n)
    return {"command": "workbench " + " ".join(argv[:1] + argv[3:]),
            "cases": n, "batch_size": batch_size or "default", "case_minutes": CASE_MINUTES,
            "median_field_days_per_wall_min": statistics.median(rates), "median_cpu_s_per_case": statistics.median(cpus),
            "repeats": REPEATS}


def campaign(spec: dict, repeats: int, hours: float) -> dict:
    """Field-days per wall minute of ``workbench campaign`` on ``spec``, and where its wall
    time goes: the command start to finish, and the run it reports itself (``wall_s``: the
    workers' start, the jobs and the results stored; the rest is the interpreter's start,
    the imports and the exit)."""
    rates, walls, runs, jobs = [], [], [], 0
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "spec.toml"
            path.write_text(spec["toml"])
            wall, _, out = timed([*WORKBENCH, "campaign", str(path), "--workers", str(WORKERS),
                                  "--out", str(Path(tmp) / "c"), "--json", "--no-progress"])
        if out["failed"]:
            raise RuntimeError(f"campaign jobs failed: {out}")
        jobs = out["jobs"]
        rates.append(jobs * hours * 60 / MIN_PER_DAY / (wall / 60))
        walls.append(wall)
        runs.append(out["wall_s"])
    return {"jobs": jobs, "batch_size": spec["batch_size"], "job_hours": hours,
            "median_field_days_per_wall_min": statistics.median(rates),
            "median_command_wall_s": statistics.median(walls),
            "median_campaign_run_wall_s": statistics.median(runs),
            "median_outside_run_wall_s": statistics.median(w - r for w, r in zip(walls, runs)),
            "repeats": repeats}


def days_spec(n: int, controller: str, batch_size: int | None = None, diagnosis: bool = False) -> dict:
    """A campaign of ``n`` random cloudy days (4 h each), fault-free, one controller, as TOML;
    ``batch_size`` None leaves the spec's default, as a user's spec does."""
    size = "" if batch_size is None else f"batch_size = {batch_size}\n"
    text = (f'name = "bench"\nseed = 3\nkeep_signals = false\n{size}'
            f'[scenarios]\nrandom_days = {n}\ntemplate = "cloudy-day"\n[faults]\ncases = ["none"]\n'
            f'[[controllers]]\nname = "{controller}"\ndiagnosis = {str(diagnosis).lower()}\n')
    return {"toml": text, "batch_size": DEFAULT_BATCH_SIZE if batch_size is None else batch_size}


def main() -> None:
    out: dict = {"workers": WORKERS, "field_day_h": 24}
    out["faultset_generation_command"] = faultset(320, batch_size=None)
    batched = faultset(32, batch_size=32)
    single = faultset(32, batch_size=1)
    out["faultset_generation"] = {"batched": batched, "one_by_one": single,
                                  "speedup": batched["median_field_days_per_wall_min"]
                                  / single["median_field_days_per_wall_min"]}
    b = campaign(days_spec(16, "pi-ff"), REPEATS, 4)
    s = campaign(days_spec(16, "pi-ff", batch_size=1), REPEATS, 4)
    out["pi_ff_campaign"] = {"batched": b, "one_by_one": s,
                             "speedup": b["median_field_days_per_wall_min"] / s["median_field_days_per_wall_min"]}
    b = campaign(days_spec(16, "nmpc-oc"), REPEATS, 4)
    s = campaign(days_spec(16, "nmpc-oc", batch_size=1), REPEATS, 4)
    out["nmpc_oc_campaign"] = {**b, "one_by_one": s,
                               "speedup": b["median_field_days_per_wall_min"] / s["median_field_days_per_wall_min"]}
    out["nmpc_oc_diagnosis_campaign"] = campaign(days_spec(16, "nmpc-oc", diagnosis=True), REPEATS, 4)
    out["nmpc_oc_campaign_64"] = campaign(days_spec(64, "nmpc-oc"), REPEATS, 4)
    emit("campaign", out)


if __name__ == "__main__":
    main()
