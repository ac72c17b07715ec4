"""Benchmark: simulated seconds per wall second of the ACUREX field PDE.

One field, and a batch of 256 independent fields (the batched plant: one array program,
its blocks shared among the machine's cores), each stepped through 15 s samples at a
mid-day operating point with a flow drawn per field and sample (so the fields of a batch
need different sub-step counts); median of several repeats measured in one run. The
batch's figure per field over the one field's is the speed-up of batching.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from _common import emit

from workbench.parallel import array_threads
from workbench.sim.field import AcurexField


def sim_rate(batch: int, samples: int, repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    flows = rng.uniform(3.0, 10.0, size=(samples, batch))
    rates = []
    for _ in range(repeats):
        field = AcurexField(batch_size=batch, t_init_c=200.0)
        t0 = time.perf_counter()
        for k in range(samples):
            field.step(flows[k], 900.0, 180.0, 25.0, dt_s=15.0)
        wall = time.perf_counter() - t0
        rates.append(samples * 15.0 / wall)
    med = statistics.median(rates)
    return {
        "batch": batch,
        "samples_per_repeat": samples,
        "repeats": repeats,
        "median_sim_s_per_wall_s_per_field": med,
        "median_sim_s_per_wall_s_all_fields": med * batch,
        "median_wall_ms_per_sample": 15.0 / med * 1000.0,
    }


def main() -> None:
    one = sim_rate(1, 400, 9)
    many = sim_rate(256, 40, 7)
    emit("plant", {
        "array_threads": array_threads(),
        "one_field": one,
        "batch_256": many,
        "batch_speedup_per_field": many["median_sim_s_per_wall_s_all_fields"] / one["median_sim_s_per_wall_s_per_field"],
    })


if __name__ == "__main__":
    main()
