"""Benchmark: simulated seconds per wall second of the ACUREX field PDE.

One field, and a batch of 256 independent fields (the batched plant, its work shared among
the machine's cores), each stepped through 15 s samples at a mid-day operating point with a
flow drawn per field and sample (so the fields of a batch need different sub-step counts);
median of several repeats measured in one run. The three integrators of the sub-steps are
timed: the compiled kernel the plant uses where a C compiler is found, the numpy array program
(``WORKBENCH_FIELD_KERNEL=numpy``) and, fewer samples, the torch integrator on the CPU
(``WORKBENCH_FIELD_KERNEL=torch``, made for a GPU). The batch's figure per field over the one
field's is the speed-up of batching.
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np
from _common import emit

from workbench.parallel import array_threads
from workbench.physics import field_kernel, field_torch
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


def both_sizes(samples: int = 400, repeats: int = 9) -> dict:
    one = sim_rate(1, samples, repeats)
    many = sim_rate(256, samples // 10, max(3, repeats - 2))
    return {"one_field": one, "batch_256": many,
            "batch_speedup_per_field": many["median_sim_s_per_wall_s_all_fields"]
            / one["median_sim_s_per_wall_s_per_field"]}


def main() -> None:
    out = {"array_threads": array_threads(), "kernel": field_kernel.selected()}
    out.update(both_sizes())
    os.environ[field_kernel.KERNEL_ENV] = "numpy"
    out["numpy_array_program"] = both_sizes()
    os.environ[field_kernel.KERNEL_ENV] = "torch"
    os.environ[field_torch.DEVICE_ENV] = "cpu"
    out["torch_on_cpu"] = both_sizes(100, 5)
    out["kernel_over_numpy"] = {
        size: out[size]["median_sim_s_per_wall_s_per_field"]
        / out["numpy_array_program"][size]["median_sim_s_per_wall_s_per_field"] for size in ("one_field", "batch_256")}
    emit("plant", out)


if __name__ == "__main__":
    main()
