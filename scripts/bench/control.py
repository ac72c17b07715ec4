"""Benchmark: control quality, and the share of the achievable improvement each controller reaches.

Every run is ``run_experiment`` — what ``workbench run SCENARIO --controller NAME --seed N
[--plant P]`` runs — on two worker processes (the figures do not depend on the pool):

1. ``paper-5.2`` and ``cloudy-day`` on the nominal plant, seeds 0–4: pi-ff, nmpc-fixed, nmpc,
   nmpc-oc (the ``tuned`` MPC preset, the default), nmpc-oc with the paper's settings
   (``nmpc-oc:paper``) and the exact-model bound without forecast (``oracle-no-forecast``).
   Per run: IAE, settled MAE, flow total variation, max outlet, flagged solves, model resets
   and the share of the pi-ff → oracle-no-forecast IAE gap closed,
   ``(IAE_pi-ff − IAE) / (IAE_pi-ff − IAE_oracle)``; per controller the mean and range over the
   seeds, and the same ratios of the seed means.
2. The same two scenarios on the ``drifted`` plant (optics 0.87, heat loss 1.35, flow meter
   +3 %), seeds 0–4: pi-ff, nmpc-fixed, nmpc (which estimates the optical factor η), nmpc-oc
   and nmpc adapting the model's weights instead, as the paper's dual UKF
   (``nmpc:weights``; the bound models the nominal plant only). Targets: nmpc's IAE
   ≤ 0.85 × nmpc-fixed's and ≤ pi-ff's.
   With them nmpc-fixed-oc, nmpc-oc without adaptation: what adaptation adds to the offset
   compensator.
3. ``soiling-event`` (optics −10 % at 12:00), seeds 0–2: the same controllers; the time from
   the event until the 10-min mean error stays ≤ 0.5 °C up to the 13:30 step
   (``workbench.sim.metrics.recovery_time_s``), and the same up to the time the step enters
   the tuned MPC's set-point preview (one horizon, 3.75 min, before it: from then on a
   previewing controller leaves the set point on purpose; the same end for every
   controller). Target: ≤ 30 min with adaptation (nmpc), not without (nmpc-fixed).

Timing of the closed-loop sample is in the ``mpc`` benchmark (one process, no pool). Prints
one JSON object.
"""

from __future__ import annotations

import sys
from multiprocessing import get_context
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from workbench.control.mpc import DEFAULT_MPC_PRESET, mpc_preset  # noqa: E402
from workbench.experiments.closed_loop import run_experiment  # noqa: E402
from workbench.parallel import worker_init  # noqa: E402
from workbench.signals import clock_s  # noqa: E402
from workbench.sim.metrics import recovery_time_s  # noqa: E402
from workbench.sim.plant_spec import load_plant  # noqa: E402
from workbench.sim.scenarios import SCENARIOS  # noqa: E402
from _common import emit  # noqa: E402

SEEDS = (0, 1, 2, 3, 4)
SOILING_SEEDS = (0, 1, 2)
#: label → (registry name, settings): the defaults, the paper's MPC, and nmpc adapting the weights
VARIANTS = {"nmpc-oc:paper": ("nmpc-oc", {"mpc": "paper"}), "nmpc:weights": ("nmpc", {"adapted": "all"})}
NOMINAL = ("pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc", "nmpc-oc:paper", "oracle-no-forecast")
DRIFTED = ("pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc", "nmpc-fixed-oc", "nmpc:weights")
SOILING = ("pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc", "nmpc-fixed-oc", "nmpc:weights")
KEYS = ("iae_c_h", "settled_mae_c", "flow_total_variation_l_s", "max_t_out_c", "time_above_305_s")
EVENT, NEXT_CHANGE = clock_s("12:00"), clock_s("13:30")
#: When the 13:30 step enters the set-point preview of the default (tuned) MPC [s].
PREVIEW_START = NEXT_CHANGE - mpc_preset(DEFAULT_MPC_PRESET).horizon_p * SCENARIOS["soiling-event"].sample_time_s


def run_one(job: tuple[str, str, str, str, int]) -> dict:
    """One closed-loop run: (group, scenario, plant, controller label, seed) → its metrics."""
    group, scenario, plant, label, seed = job
    name, settings = VARIANTS.get(label, (label, None))
    result = run_experiment(SCENARIOS[scenario], name, seed=seed, settings=settings, plant=load_plant(plant))
    s = result.signals
    row = {k: float(result.metrics[k]) for k in KEYS}
    row["flagged_solves"] = int((s["ctrl_mpc_ok"] < 0.5).sum()) if "ctrl_mpc_ok" in s else 0
    row["model_resets"] = int(s["ctrl_model_resets"].iloc[-1]) if "ctrl_model_resets" in s else 0
    row["diverged"] = bool(not np.isfinite(s["t_out_true_c"]).all() or result.metrics["max_t_out_c"] > 350.0)
    if scenario == "soiling-event":
        t = s["time_s"].to_numpy()
        err = np.abs(s["reference_c"].to_numpy() - s["t_out_true_c"].to_numpy())
        rec = recovery_time_s(t, err, EVENT, NEXT_CHANGE)
        row["recovery_s"] = rec if np.isfinite(rec) else None
        after = (t >= EVENT + 1800.0) & (t < NEXT_CHANGE)
        row["mae_30_to_90_min_after_event_c"] = float(err[after].mean())
        rec = recovery_time_s(t, err, EVENT, PREVIEW_START)
        row["recovery_before_preview_s"] = rec if np.isfinite(rec) else None
        row["mae_30_min_after_event_to_preview_c"] = float(err[(t >= EVENT + 1800.0) & (t < PREVIEW_START)].mean())
    return {"group": group, "scenario": scenario, "plant": plant, "controller": label, "seed": seed, **row}


def _jobs() -> list[tuple[str, str, str, str, int]]:
    jobs = [("nominal", sc, "nominal", c, seed) for sc in ("paper-5.2", "cloudy-day") for c in NOMINAL for seed in SEEDS]
    jobs += [("drifted", sc, "drifted", c, seed) for sc in ("paper-5.2", "cloudy-day") for c in DRIFTED for seed in SEEDS]
    jobs += [("soiling", "soiling-event", "nominal", c, seed) for c in SOILING for seed in SOILING_SEEDS]
    # the bound's runs are the longest: start them first so the pool ends together
    return sorted(jobs, key=lambda j: not j[3].startswith("oracle"))


def _summary(rows: list[dict]) -> dict:
    """Mean, min and max over the seeds of each numeric metric."""
    out: dict = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            arr = np.asarray(values, dtype=float)
            out[key] = {"mean": float(arr.mean()), "min": float(arr.min()), "max": float(arr.max())}
    out["diverged_runs"] = int(sum(r["diverged"] for r in rows))
    return out


def _gap_closed(iae: float, pi_ff: float, bound: float) -> float:
    return (pi_ff - iae) / (pi_ff - bound)


def nominal_tables(rows: list[dict]) -> dict:
    """Per scenario and controller: the runs, the summary over seeds and the gap closed."""
    out: dict = {}
    for scenario in ("paper-5.2", "cloudy-day"):
        by = {c: sorted((r for r in rows if r["scenario"] == scenario and r["controller"] == c), key=lambda r: r["seed"])
              for c in NOMINAL}
        pi, bound = by["pi-ff"], by["oracle-no-forecast"]
        table = {}
        for c, runs in by.items():
            for r, p, b in zip(runs, pi, bound):
                r["gap_closed"] = _gap_closed(r["iae_c_h"], p["iae_c_h"], b["iae_c_h"])
                r["flow_tv_over_pi_ff"] = r["flow_total_variation_l_s"] / p["flow_total_variation_l_s"]
            summary = _summary([{k: v for k, v in r.items() if k not in ("group", "scenario", "plant", "controller")}
                                for r in runs])
            mean = {k: float(np.mean([r[k] for r in runs])) for k in ("iae_c_h", "flow_total_variation_l_s")}
            mean_pi = {k: float(np.mean([r[k] for r in pi])) for k in mean}
            summary["gap_closed_of_means"] = _gap_closed(mean["iae_c_h"], mean_pi["iae_c_h"],
                                                         float(np.mean([r["iae_c_h"] for r in bound])))
            summary["flow_tv_over_pi_ff_of_means"] = mean["flow_total_variation_l_s"] / mean_pi["flow_total_variation_l_s"]
            table[c] = {"runs": runs, "summary": summary}
        out[scenario] = table
    return out


def drifted_tables(rows: list[dict]) -> dict:
    out: dict = {}
    for scenario in ("paper-5.2", "cloudy-day"):
        table = {}
        for c in DRIFTED:
            runs = sorted((r for r in rows if r["scenario"] == scenario and r["controller"] == c), key=lambda r: r["seed"])
            table[c] = {"runs": runs, "summary": _summary([{k: v for k, v in r.items() if k not in (
                "group", "scenario", "plant", "controller")} for r in runs])}
        iae = {c: table[c]["summary"]["iae_c_h"]["mean"] for c in DRIFTED}
        table["targets"] = {"nmpc_over_nmpc_fixed": iae["nmpc"] / iae["nmpc-fixed"], "nmpc_over_pi_ff": iae["nmpc"] / iae["pi-ff"],
                            "nmpc_oc_over_pi_ff": iae["nmpc-oc"] / iae["pi-ff"],
                            "nmpc_oc_over_nmpc_fixed_oc": iae["nmpc-oc"] / iae["nmpc-fixed-oc"],
                            "nmpc_weights_over_nmpc_fixed": iae["nmpc:weights"] / iae["nmpc-fixed"],
                            "nmpc_weights_over_pi_ff": iae["nmpc:weights"] / iae["pi-ff"]}
        out[scenario] = table
    return out


def soiling_table(rows: list[dict]) -> dict:
    out: dict = {}
    for c in SOILING:
        runs = sorted((r for r in rows if r["controller"] == c), key=lambda r: r["seed"])
        out[c] = {"runs": runs, "recovery_s": [r["recovery_s"] for r in runs],
                  "mae_30_to_90_min_after_event_c": float(np.mean([r["mae_30_to_90_min_after_event_c"] for r in runs])),
                  "recovery_before_preview_s": [r["recovery_before_preview_s"] for r in runs],
                  "mae_30_min_after_event_to_preview_c":
                      float(np.mean([r["mae_30_min_after_event_to_preview_c"] for r in runs])),
                  "iae_c_h": float(np.mean([r["iae_c_h"] for r in runs]))}
    return out


def main() -> None:
    jobs = _jobs()
    with get_context("spawn").Pool(2, initializer=worker_init) as pool:
        rows = pool.map(run_one, jobs, chunksize=1)
    out = {
        "seeds": list(SEEDS),
        "nominal": nominal_tables([r for r in rows if r["group"] == "nominal"]),
        "drifted": drifted_tables([r for r in rows if r["group"] == "drifted"]),
        "soiling_event": soiling_table([r for r in rows if r["group"] == "soiling"]),
        "diverged_runs": int(sum(r["diverged"] for r in rows)),
        "runs": len(rows),
    }
    emit("control", out)


if __name__ == "__main__":
    main()
