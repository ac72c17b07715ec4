"""Benchmark: the supervisor on plants that are not its model.

1. The three logged real ACUREX days (fault-free; irradiance, inlet and ambient as logged),
   under pi-ff and nmpc-oc, diagnosis on and off: share of samples alarmed (target ≤ 0.5 %)
   and IAE on against off (target within 5 % for nmpc-oc). The days are read from
   ``$WORKBENCH_REAL_DATA/acurex_disturbances/dayN.csv`` (default: the ``shared/data`` folder
   beside the checkout); without them the figures are null.
2. Fault-free days on ``realistic`` plants (three scenarios × three seeds, pi-ff): share of
   samples alarmed, and the classes alarmed.
3. paper-5.3 under nmpc-oc with diagnosis on, on the nominal plant and on four realistic
   draws: the true outlet's mean absolute error during the sensor faults (targets ≤ 0.5 °C
   nominal, ≤ 1.0 °C realistic) and the announced reconnection's dip below the set point
   (target ≤ 16 °C, half of the unprepared 32.5 °C), overshoot and 15-min error.
Prints one JSON object.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.diagnosis.events import CLASSES  # noqa: E402
from workbench.experiments.closed_loop import run_experiment  # noqa: E402
from workbench.sim.plant_spec import PLANT_PRESETS  # noqa: E402
from workbench.sim.scenarios import SCENARIOS, Scenario  # noqa: E402
from _common import REAL_DATA, emit  # noqa: E402

#: Each logged day's span inside its log (local clock).
REAL_DAYS = {"day1": ("10:20", "15:50"), "day2": ("11:25", "15:40"), "day3": ("10:05", "14:25")}


def _real_day(name: str) -> Scenario | None:
    path = REAL_DATA / "acurex_disturbances" / f"{name}.csv"
    if not path.exists():
        return None
    start, end = REAL_DAYS[name]
    base = SCENARIOS["paper-5.1"]
    return replace(base, name=f"real-{name}", start=start, end=end, reference=((start, 240.0),) + base.reference[1:],
                   weather=replace(base.weather, logged_profile=str(path)))


def _classes(signals) -> dict:
    return signals["ctrl_diag_class"].astype(int).map(lambda i: CLASSES[i]).value_counts().to_dict()


def real_days() -> dict:
    out: dict = {}
    for name in REAL_DAYS:
        scenario = _real_day(name)
        for ctrl in ("pi-ff", "nmpc-oc"):
            if scenario is None:
                out[f"{name}/{ctrl}"] = None
                continue
            on = run_experiment(scenario, ctrl, seed=0, diagnosis=True)
            off = run_experiment(scenario, ctrl, seed=0, diagnosis=False)
            out[f"{name}/{ctrl}"] = {"alarmed_share": float(on.signals["ctrl_diag_alarm"].mean()),
                                     "classes": _classes(on.signals), "iae_on_c_h": on.metrics["iae_c_h"],
                                     "iae_off_c_h": off.metrics["iae_c_h"],
                                     "iae_ratio": on.metrics["iae_c_h"] / off.metrics["iae_c_h"]}
    return out


def realistic_fault_free() -> dict:
    runs = {}
    for name in ("paper-5.1", "paper-5.2", "cloudy-day"):
        for seed in range(3):
            s = run_experiment(SCENARIOS[name], "pi-ff", seed=seed, diagnosis=True, plant=PLANT_PRESETS["realistic"]).signals
            runs[f"{name}/seed{seed}"] = {"alarmed_share": float(s["ctrl_diag_alarm"].mean()), "classes": _classes(s)}
    shares = [r["alarmed_share"] for r in runs.values()]
    return {"runs": runs, "alarmed_share_mean": sum(shares) / len(shares), "alarmed_share_max": max(shares)}


#: paper-5.3's metrics recorded per run: the sensor faults' error and the reconnection's.
PAPER_5_3_METRICS = ("sensor_fault_true_mae_c", "reconnection_dip_c", "reconnection_mix_dip_c",
                     "reconnection_overshoot_c", "reconnection_iae_c_h", "iae_c_h")


def paper_5_3() -> dict:
    """paper-5.3 (nmpc-oc, diagnosis on) on the nominal plant (seed 0) and on four realistic
    draws (seeds 0–3): each run's :data:`PAPER_5_3_METRICS`."""
    runs = {"nominal": run_experiment(SCENARIOS["paper-5.3"], "nmpc-oc", seed=0, diagnosis=True)}
    for seed in range(4):
        runs[f"realistic/seed{seed}"] = run_experiment(SCENARIOS["paper-5.3"], "nmpc-oc", seed=seed, diagnosis=True,
                                                       plant=PLANT_PRESETS["realistic"])
    return {name: {k: r.metrics[k] for k in PAPER_5_3_METRICS} for name, r in runs.items()}


if __name__ == "__main__":
    emit("realistic_diagnosis", {"real_days": real_days(), "realistic_fault_free": realistic_fault_free(),
                                 "paper_5_3": paper_5_3()})
