"""Benchmark: campaign throughput in simulated field-days per wall minute.

A field-day is 24 h of simulated field time (so 16 fault-set cases of 90 min make one).
Measured in one run on this machine, with 2 worker processes unless said otherwise:

1. fault-set generation (``make_faultset``: pi-ff plus the residual generator), cases
   simulated ``batch_size`` at a time on one batched plant, against one by one;
2. a pi-ff campaign (plant and PI only, where batching matters most), batched against
   one by one;
3. closed-loop ``nmpc-oc`` campaign jobs (adaptive neural MPC, not batchable), with and
   without diagnosis.

Medians of ``REPEATS`` repeats for 1 and 2; 3 runs once (its jobs are long). Prints one
JSON object.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.datasets.faultset import CASE_MINUTES, make_faultset  # noqa: E402
from workbench.experiments.campaign import run_campaign  # noqa: E402
from workbench.experiments.campaign_spec import spec_from_dict  # noqa: E402

WORKERS = 2
REPEATS = 3
MIN_PER_DAY = 24 * 60


def faultset(n: int, batch_size: int) -> dict:
    rates = []
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            make_faultset(n, seed=11, out_dir=Path(tmp) / "set", workers=WORKERS, batch_size=batch_size)
            wall_min = (time.perf_counter() - t0) / 60
        rates.append(n * CASE_MINUTES / MIN_PER_DAY / wall_min)
    return {"cases": n, "batch_size": batch_size, "case_minutes": CASE_MINUTES,
            "median_field_days_per_wall_min": statistics.median(rates), "repeats": REPEATS}


def campaign(spec: dict, repeats: int, batch_size: int | None = None) -> dict:
    s = spec_from_dict(spec)
    if batch_size is not None:
        s = dataclasses.replace(s, batch_size=batch_size)
    rates, jobs = [], 0
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            counts = run_campaign(s, Path(tmp) / "c", workers=WORKERS)
        assert counts["failed"] == 0, counts
        jobs = counts["jobs"]
        rates.append(jobs * 4 * 60 / MIN_PER_DAY / (counts["wall_s"] / 60))  # 4-h cloudy days
    return {"jobs": jobs, "batch_size": s.batch_size, "job_hours": 4,
            "median_field_days_per_wall_min": statistics.median(rates), "repeats": repeats}


def days_spec(n: int, controllers: list[dict]) -> dict:
    return {"name": "bench", "seed": 3, "keep_signals": False, "batch_size": 16,
            "scenarios": {"random_days": n, "template": "cloudy-day"}, "faults": {"cases": ["none"]},
            "controllers": controllers}


def main() -> None:
    out: dict = {"workers": WORKERS, "field_day_h": 24}
    batched = faultset(32, batch_size=16)
    single = faultset(32, batch_size=1)
    out["faultset_generation"] = {"batched": batched, "one_by_one": single,
                                  "speedup": batched["median_field_days_per_wall_min"]
                                  / single["median_field_days_per_wall_min"]}
    pi = days_spec(16, [{"name": "pi-ff"}])
    b = campaign(pi, REPEATS)
    s = campaign(pi, REPEATS, batch_size=1)
    out["pi_ff_campaign"] = {"batched": b, "one_by_one": s,
                             "speedup": b["median_field_days_per_wall_min"] / s["median_field_days_per_wall_min"]}
    out["nmpc_oc_campaign"] = campaign(days_spec(4, [{"name": "nmpc-oc"}]), 1)
    out["nmpc_oc_diagnosis_campaign"] = campaign(days_spec(4, [{"name": "nmpc-oc", "diagnosis": True}]), 1)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
