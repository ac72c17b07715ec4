"""Where the gap between nmpc-oc and the exact-model bound comes from (docs/control.md).

Usage: ``python scripts/control_gap.py [--out gap.json]``. Runs paper-5.2 and cloudy-day,
seed 0, on two worker processes, and prints a markdown table of IAE [°C·h] (flow total
variation [l/s]) for:

* the ends: pi-ff and the exact-model bound without forecast (``oracle-no-forecast``);
* (a) the MPC on the exact plant's predictions (``mpc-exact-plant``: the simulated plant's
  twin, its exact state, three linearisations per sample along the plan, disturbances held
  over the horizon as the neural MPC holds them), P ∈ {10, 15, 24, 40}, and M ∈ {3, 5} at P 24;
* (b) nmpc-oc on readings without noise (a plant with ``temperature_noise_c`` 0): the learned
  model with as good a state estimate as its filter gets;
* (c) nmpc-oc as it runs, with the learned model and the estimated state, P ∈ {10, 15, 24, 40},
  M ∈ {1, 3, 5};
* the presets: nmpc-oc with ``--mpc paper`` and the default ``tuned``.

Every row but the ends uses the ``tuned`` preset with the named fields changed; (a) without
the cooling-flow clip, which a model of the real transport does not need.
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import get_context
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tqdm import tqdm  # noqa: E402

from workbench.experiments.closed_loop import run_experiment  # noqa: E402
from workbench.parallel import worker_init  # noqa: E402
from workbench.sim.plant_spec import PlantSpec, load_plant  # noqa: E402
from workbench.sim.scenarios import SCENARIOS  # noqa: E402

DAYS = ("paper-5.2", "cloudy-day")
NOISELESS = PlantSpec.from_dict({"name": "noise-free readings", "parameters": {"temperature_noise_c": 0.0}})
EXACT = {"mpc.cooling_flow": False, "passes": 3}
ROWS: list[tuple[str, str, dict, PlantSpec | None]] = [
    ("pi-ff", "pi-ff", {}, None),
    ("oracle-no-forecast (the bound)", "oracle-no-forecast", {}, None),
    *[(f"(a) exact plant, P {p}, M 1", "mpc-exact-plant", {**EXACT, "mpc.horizon_p": p}, None) for p in (10, 15, 24, 40)],
    *[(f"(a) exact plant, P 24, M {m}", "mpc-exact-plant", {**EXACT, "mpc.horizon_p": 24, "mpc.control_m": m}, None)
      for m in (3, 5)],
    ("(b) learned model, noise-free readings, P 15, M 1", "nmpc-oc", {}, NOISELESS),
    *[(f"(c) learned model, estimated state, P {p}, M {m}", "nmpc-oc", {"mpc.horizon_p": p, "mpc.control_m": m}, None)
      for p in (10, 15, 24, 40) for m in (1, 3, 5)],
    ("nmpc-oc --mpc paper (P 10, M 1, no preview, no clip)", "nmpc-oc", {"mpc": "paper"}, None),
]


def run_one(job: tuple[int, str]) -> dict:
    """Row ``index`` of :data:`ROWS` on ``day``: its IAE, flow variation and largest outlet."""
    index, day = job
    label, name, settings, plant = ROWS[index]
    r = run_experiment(SCENARIOS[day], name, seed=0, settings=settings or None, plant=plant or load_plant("nominal"))
    return {"row": label, "day": day, "iae_c_h": r.metrics["iae_c_h"],
            "flow_total_variation_l_s": r.metrics["flow_total_variation_l_s"], "max_t_out_c": r.metrics["max_t_out_c"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="also write the results as JSON here")
    args = parser.parse_args()
    jobs = [(i, day) for i in range(len(ROWS)) for day in DAYS]
    jobs.sort(key=lambda j: ROWS[j[0]][1] == "nmpc-oc")  # the long bounds first
    with get_context("spawn").Pool(2, initializer=worker_init) as pool:
        results = []
        for r in tqdm(pool.imap_unordered(run_one, jobs, chunksize=1), total=len(jobs), desc="runs"):
            results.append(r)
    by = {(r["row"], r["day"]): r for r in results}
    print("| settings | " + " | ".join(DAYS) + " |")
    print("|---|" + "---|" * len(DAYS))
    for label, *_ in ROWS:
        cells = [f"{by[label, d]['iae_c_h']:.2f} ({by[label, d]['flow_total_variation_l_s']:.0f})"
                 + (f", {by[label, d]['max_t_out_c']:.0f} °C" if by[label, d]["max_t_out_c"] > 305 else "") for d in DAYS]
        print(f"| {label} | " + " | ".join(cells) + " |")
    if args.out:
        args.out.write_text(json.dumps(results, indent=2, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
