"""Benchmark: online adaptation on real data (issue 4 item 6).

A model is trained on two real PSA trough-loop days (30 June and 4 July 2016; inputs: flow,
irradiance and inlet temperature carrying the loop's physics,
:data:`~workbench.model.trough_inputs.PSA_PHYSICS_INPUTS`; the training benchmark's best
recipe: level augmentation and linear warm-up, fitted on 30 June with early stopping on
4 July) from seeds 0, 1 and 2, and the held-out
1 July is replayed at 15 s over operating segments through the dual UKF, adapted and frozen;
reported: one-step and 10-step (150 s) prediction RMSE from the filtered state with the
logged future inputs, for each filter setting twice: with the weights adapting from the
first sample of each segment, and held for its first 20 (``DualUKFConfig.settle_samples``,
the default of ``workbench adapt``). Target: adapted horizon RMSE ≤ 1.0 °C and below the frozen
model's.
Reference points (issue text): persistence ≈ 7.3 °C, a fitted lumped energy balance ≈ 2.2 °C.
Skipped (reported as such) when ../shared/data is absent. Prints one JSON object.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.estimation.dual_ukf import DualUKFConfig  # noqa: E402
from workbench.estimation.replay import replay  # noqa: E402
from workbench.model.data import load_segments  # noqa: E402
from workbench.model.nssnn import NSSNNConfig  # noqa: E402
from workbench.model.train import TrainConfig, train  # noqa: E402
from workbench.model.trough_inputs import (  # noqa: E402
    PSA_LEVEL_SHIFTS_C, PSA_OPERATING, PSA_PHYSICS_INPUTS, PSA_PHYSICS_LEVEL_INPUTS,
)

PSA = ROOT.parent / "shared" / "data" / "psa_trough_loop_2016"
INPUTS = list(PSA_PHYSICS_INPUTS)
WHERE = PSA_OPERATING
SETTINGS = {
    "paper-5.1 (Pww 5e-3)": DualUKFConfig(p_ww0=5e-3, mu=0.9986, r_output=1.0, q_x=1e-2),
    "workbench (Pww 1e-4)": DualUKFConfig(p_ww0=1e-4, mu=0.9986, r_output=1.0, q_x=1e-2),
    # with the model of an earlier recipe (both days fitted, no augmentation), replaying the two
    # training days, Pww 1e-4 ran away (10-step RMSE above 8 °C) in 7 of
    # 12 settings of q_x, mu and R tried; Pww 1e-5 stayed within 1.13-1.21 °C in all 12
    "workbench (Pww 1e-5)": DualUKFConfig(p_ww0=1e-5, mu=0.9986, r_output=1.0, q_x=1e-2),
}
SETTLE_SAMPLES = (0, 20)
SEEDS = (0, 1, 2)
TRAIN = TrainConfig(iterations=1000, window=240, stride=60, eval_every=50, patience=6,
                    level_shifts_c=PSA_LEVEL_SHIFTS_C, level_inputs=PSA_PHYSICS_LEVEL_INPUTS,
                    linear_warmup=1500, nonlinear_lr=1e-3)


def persistence_rmse(segments, horizon: int) -> float:
    e = np.concatenate([s.outputs[20 + horizon:, 0] - s.outputs[20:-horizon, 0] for s in segments])
    return float(np.sqrt(np.mean(e**2)))


def main() -> None:
    if not PSA.exists():
        print(json.dumps({"benchmark": "adapt", "skipped": f"{PSA} is absent"}))
        return
    tr, _ = load_segments([PSA / "2016_06_30.csv"], INPUTS, ["t_out_c"], where=WHERE)
    va, _ = load_segments([PSA / "2016_07_04.csv"], INPUTS, ["t_out_c"], where=WHERE)
    te, _ = load_segments([PSA / "2016_07_01.csv"], INPUTS, ["t_out_c"], where=WHERE)
    result = {"benchmark": "adapt", "horizon_samples": 10, "persistence_horizon_rmse": persistence_rmse(te, 10),
              "seeds": {}}
    for seed in SEEDS:
        t0 = time.perf_counter()
        model = train(tr, NSSNNConfig(n_inputs=4, n_states=2), replace(TRAIN, seed=seed), val_segments=va).model
        runs = {"train_wall_s": time.perf_counter() - t0, "settings": {}}
        for name, cfg in SETTINGS.items():
            for settle in SETTLE_SAMPLES:
                t0 = time.perf_counter()
                r = replay(model, te, replace(cfg, settle_samples=settle), horizon=10)
                runs["settings"][f"{name}, settle {settle}"] = {**r.metrics, "wall_s": time.perf_counter() - t0}
        result["seeds"][str(seed)] = runs
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
