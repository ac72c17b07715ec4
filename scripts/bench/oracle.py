"""Benchmark: what is reachable on the MPC targets' days.

On paper-5.2 and cloudy-day (seed 0), beside pi-ff and the default nmpc-oc (the ``tuned``
MPC preset on checkpoints/acurex-physics-warm.pt), runs the exact-model bound
(workbench/control/exact_model_bound.py):
a controller that knows the plant exactly, with the day's disturbance forecast (``oracle``)
and without it (``oracle-no-forecast``). Reported per run: the metrics of the MPC targets
(IAE, its part at a pump limit, settled MAE, maximum outlet), the IAE over pi-ff's, the IAE
split by where it accrued (:func:`iae_split`), and the oracle's median wall time per sample.
The four oracle runs go two at a time, one per core.
Prints one JSON object.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.control.exact_model_bound import ExactModelBoundConfig  # noqa: E402
from workbench.control.registry import make_controller  # noqa: E402
from workbench.experiments.closed_loop import build_controller, run_experiment  # noqa: E402
from workbench.sim.scenarios import SCENARIOS  # noqa: E402
from _common import emit  # noqa: E402

SCENARIO_NAMES = ("paper-5.2", "cloudy-day")
SEED = 0
WARM = ROOT / "checkpoints" / "acurex-physics-warm.pt"
KEYS = ("iae_c_h", "iae_at_flow_limit_c_h", "settled_mae_c", "rmse_c", "max_t_out_c", "time_above_305_s",
        "flow_total_variation_l_s")


def iae_split(signals, scenario) -> dict:
    """The IAE [°C·h] accrued under clouds, after reference steps, and elsewhere.

    Cloud samples: irradiance below 90 % of its largest value within ±15 min, and the 10 min
    after such a sample (the heated oil still has to pass). Step samples: the 10 min after a
    reference step that are not cloud samples. The rest: elsewhere.
    """
    t = signals["time_s"].to_numpy()
    error = (signals["reference_c"] - signals["t_out_true_c"]).abs().to_numpy()
    irr = signals["irradiance_true_w_m2"]
    dimmed = (irr < 0.9 * irr.rolling(120, min_periods=1, center=True).max()).astype(float)
    cloud = dimmed.rolling(40, min_periods=1).max().to_numpy() > 0
    after_step = np.zeros(len(t), dtype=bool)
    for change in scenario.reference_step_times_s():
        after_step |= (t >= change) & (t < change + 600.0)
    after_step &= ~cloud
    h = scenario.sample_time_s / 3600.0
    return {"iae_clouds_c_h": float(error[cloud].sum() * h), "iae_after_steps_c_h": float(error[after_step].sum() * h),
            "iae_elsewhere_c_h": float(error[~cloud & ~after_step].sum() * h)}


def _metrics(result) -> dict:
    return {**{k: result.metrics[k] for k in KEYS}, **iae_split(result.signals, result.scenario)}


def oracle_run(job: tuple[str, bool]) -> dict:
    name, forecast = job
    scenario = SCENARIOS[name]
    t0 = time.perf_counter()
    bound = build_controller("oracle" if forecast else "oracle-no-forecast", scenario, SEED)
    result = run_experiment(scenario, bound, seed=SEED)
    s = result.signals
    return {
        **_metrics(result),
        "wall_s": time.perf_counter() - t0,
        "sample_ms_median": float(np.median(s["sample_wall_ms"])),
        "twin_max_error_c": float((s["ctrl_oracle_twin_t_out_c"] - s["t_out_true_c"]).abs().max()),
    }


def main() -> None:
    jobs = [(name, forecast) for name in SCENARIO_NAMES for forecast in (True, False)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        oracles = dict(zip(jobs, pool.map(oracle_run, jobs)))
    result: dict = {"seed": SEED, "config": ExactModelBoundConfig().__dict__, "scenarios": {}}
    for name in SCENARIO_NAMES:
        scenario = SCENARIOS[name]
        pi = _metrics(run_experiment(scenario, "pi-ff", seed=SEED))
        nmpc = make_controller("nmpc-oc", {"checkpoint": WARM})
        runs = {"pi-ff": pi, "nmpc-oc": _metrics(run_experiment(scenario, nmpc, seed=SEED)),
                "oracle": oracles[(name, True)], "oracle-no-forecast": oracles[(name, False)]}
        for row in runs.values():
            row["iae_over_pi_ff"] = row["iae_c_h"] / pi["iae_c_h"]
        result["scenarios"][name] = runs
    emit("oracle", result)


if __name__ == "__main__":
    main()
