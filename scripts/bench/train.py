"""Benchmark: offline BPTT training.

Wall time and final free-run RMSE of training
- on the shipped simulated ACUREX dataset (days 0–4 train, day 5 validation and score),
  paper configuration (flow only) and with measured disturbances;
- on the real PSA trough-loop days (``_common.REAL_DATA``, skipped when absent): train on
  30 June and 4 July 2016, score the held-out 1 July at 15 s over operating segments
  (focus > 0.5 and mass_flow_kg_s > 0.5), with the three measured inputs (mass flow,
  DNI·cos(incidence)·focus, inlet temperature) and with the same signals carrying the
  loop's physics (:mod:`workbench.model.trough_inputs`: the incidence-angle modifier and
  the steady-state rise term irradiance/(flow·c_p)), and these once more with the level
  augmentation (copies of the windows 50 and 100 °C colder, ``TrainConfig.level_shifts_c``),
  and these once more after a linear warm-up (1,500 Adam iterations on the linear part,
  ``TrainConfig.linear_warmup``, then the full model at a learning rate of 1e-3); last, the
  same recipe trained on the earlier day only, 30 June, with early stopping on the later,
  4 July (a day the model does not fit, so the validation sees what the fit does not carry
  over; without it the validation is the training days themselves); and that recipe with
  the volume step (``NSSNNConfig.volume_input`` = the mass flow: each sample advances the
  state by its pumped volume, :mod:`workbench.model.nssnn`); and that once more with only the
  three basic inputs and their rise term (no incidence-angle modifier,
  ``PSA_RISE_INPUTS``), so with functions of those three signals only.
  The PSA cases are trained from five seeds: the held-out figure depends on the seed (two
  days do not pin down how the model extrapolates to the held-out day's lower
  temperatures and flows), so each seed's figure and their median are reported; seed 0 is
  the one the adaptation benchmark uses.
Prints one JSON object.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from workbench.model.data import load_segments  # noqa: E402
from workbench.model.evaluate import evaluate  # noqa: E402
from workbench.model.nssnn import NSSNN, NSSNNConfig  # noqa: E402
from workbench.model.train import TrainConfig, fit_scaling, train  # noqa: E402
from workbench.model.trough_inputs import (  # noqa: E402
    PSA_INPUTS, PSA_LEVEL_SHIFTS_C, PSA_OPERATING, PSA_PHYSICS_INPUTS, PSA_PHYSICS_LEVEL_INPUTS, PSA_RISE_INPUTS,
)
from _common import REAL_DATA, emit  # noqa: E402

PSA = REAL_DATA / "psa_trough_loop_2016"
SEEDS = (0, 1, 2, 3, 4)
VOLUME_CASE = "psa real, the same with the volume step (the state advances by the pumped volume)"
RISE_CASE = "psa real, the volume-step recipe on the three inputs and their rise term only (no K(theta))"


def case(name, train_files, test_files, inputs, output, where, model, config, val_files=None) -> dict:
    tr, summary = load_segments(train_files, inputs, [output], where=where)
    te, _ = load_segments(test_files, inputs, [output], where=where)
    va = load_segments(val_files, inputs, [output], where=where)[0] if val_files else None
    t0 = time.perf_counter()
    result = train(tr, model, config, val_segments=va)
    wall = time.perf_counter() - t0
    score = evaluate(result.model, te)
    return {
        "case": name, "inputs": inputs, "model": model.to_dict(), "train_samples": summary.samples_kept,
        "wall_time_s": wall, "best_iteration": result.best_iteration,
        # free-run RMSE on the training days (without val_files, that is the early stopping's
        # validation) and on the validation days
        "train_free_run_rmse": result.best_val_rmse if not val_files else evaluate(result.model, tr)["free_run_rmse"],
        "val_free_run_rmse": result.best_val_rmse if val_files else None,
        "heldout_free_run_rmse": score["free_run_rmse"],
        "heldout_free_run_mae": score["free_run_mae"], "heldout_samples": score["n_samples"],
        "linear_warmup_val_rmse": result.history[0]["val_free_run_rmse"] if config.linear_warmup else None,
        "train_files": [f.name for f in train_files], "val_files": [f.name for f in val_files] if val_files else None,
    }


def _timed_command(argv: list[str]) -> tuple[float, float, dict]:
    """Wall and CPU seconds of one ``workbench`` command (its process), and its --json output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "workbench", *argv, "--json"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"workbench {argv[0]} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), json.loads(proc.stdout)


def readme_recipe() -> dict:
    """The README's training recipe as the user runs it: ``workbench train`` (volume step,
    level augmentation, linear warm-up, early stopping on 4 July) then ``workbench evaluate``
    on the held-out 1 July, timed as commands (process start and imports included)."""
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = str(Path(tmp) / "psa-volume.pt")
        train_wall, train_cpu, trained = _timed_command([
            "train", "--data", str(PSA / "2016_06_30.csv"), "--val-data", str(PSA / "2016_07_04.csv"),
            "--inputs", *PSA_PHYSICS_INPUTS, "--output", "t_out_c", "--where", PSA_OPERATING, "--window", "240",
            "--iterations", "1000", "--level-shift", *(str(d) for d in PSA_LEVEL_SHIFTS_C), "--level-input", "t_in_c",
            "--linear-warmup", "1500", "--nonlinear-lr", "1e-3", "--volume-step", "mass_flow_kg_s", "--out", ckpt,
            "--no-progress"])
        eval_wall, _, scored = _timed_command(["evaluate", "--checkpoint", ckpt, "--data", str(PSA / "2016_07_01.csv"),
                                               "--where", PSA_OPERATING])
    return {"command_wall_s": train_wall, "command_cpu_s": train_cpu, "evaluate_wall_s": eval_wall,
            "best_iteration": trained.get("best_iteration"), "val_free_run_rmse": trained.get("val_free_run_rmse"),
            "heldout_free_run_rmse": scored["free_run_rmse"], "heldout_free_run_mae": scored["free_run_mae"]}


def float32_cost() -> dict:
    """The recipe's model (volume step, as in :func:`readme_recipe`) trained in float64 and in
    float32 from the same seed, with the API: wall time and held-out RMSE of each."""
    inputs = list(PSA_PHYSICS_INPUTS)
    tr, _ = load_segments([PSA / "2016_06_30.csv"], inputs, ["t_out_c"], where=PSA_OPERATING)
    va, _ = load_segments([PSA / "2016_07_04.csv"], inputs, ["t_out_c"], where=PSA_OPERATING)
    te, _ = load_segments([PSA / "2016_07_01.csv"], inputs, ["t_out_c"], where=PSA_OPERATING)
    config = TrainConfig(iterations=1000, window=240, level_shifts_c=PSA_LEVEL_SHIFTS_C,
                         level_inputs=PSA_PHYSICS_LEVEL_INPUTS, linear_warmup=1500, nonlinear_lr=1e-3)
    out = {}
    for dtype in (torch.float64, torch.float32):
        model = NSSNN(NSSNNConfig(n_inputs=len(inputs), n_states=2, volume_input=0), dtype=dtype, seed=0)
        fit_scaling(model, tr)
        t0 = time.perf_counter()
        result = train(tr, model.config, config, val_segments=va, model=model)
        out[str(dtype).removeprefix("torch.")] = {"wall_s": time.perf_counter() - t0,
                                                  "heldout_free_run_rmse": evaluate(result.model, te)["free_run_rmse"]}
    return out


def main() -> None:
    sim = ROOT / "datasets" / "acurex-sim"
    days = sorted(sim.glob("day_*.parquet"))
    cases = []
    cfg = TrainConfig(iterations=800, window=240, stride=60, eval_every=50, patience=6)
    cases.append(case("acurex-sim paper (flow only)", days[:5], days[5:], ["flow_cmd_l_s"], "t_out_c", None,
                      NSSNNConfig(n_inputs=1, n_states=2), cfg))
    cases.append(case("acurex-sim disturbances", days[:5], days[5:], ["flow_cmd_l_s", "irradiance_w_m2", "t_in_c"],
                      "t_out_c", None, NSSNNConfig(n_inputs=3, n_states=2), cfg))
    if PSA.exists():
        train_files = [PSA / "2016_06_30.csv", PSA / "2016_07_04.csv"]
        test_files = [PSA / "2016_07_01.csv"]
        cfg = TrainConfig(iterations=1000, window=240, stride=60, eval_every=50, patience=6)
        levelled = replace(cfg, level_shifts_c=PSA_LEVEL_SHIFTS_C, level_inputs=PSA_PHYSICS_LEVEL_INPUTS)
        warmed = replace(levelled, linear_warmup=1500, nonlinear_lr=1e-3)
        for name, inputs, config, fit_files, val_files in (
            ("psa real, 3 inputs", list(PSA_INPUTS), cfg, train_files, None),
            ("psa real, 3 signals with the loop's physics (IAM, rise term)", list(PSA_PHYSICS_INPUTS), cfg,
             train_files, None),
            ("psa real, the loop's physics + level augmentation (-50, -100 C)", list(PSA_PHYSICS_INPUTS), levelled,
             train_files, None),
            ("psa real, the loop's physics + level augmentation + linear warm-up", list(PSA_PHYSICS_INPUTS), warmed,
             train_files, None),
            ("psa real, the same, trained on 30 June, early stopping on 4 July", list(PSA_PHYSICS_INPUTS), warmed,
             train_files[:1], train_files[1:]),
            (VOLUME_CASE, list(PSA_PHYSICS_INPUTS), warmed, train_files[:1], train_files[1:]),
            (RISE_CASE, list(PSA_RISE_INPUTS), replace(warmed, level_inputs=(PSA_RISE_INPUTS.index("t_in_c"),)),
             train_files[:1], train_files[1:]),
        ):
            volume = inputs.index("mass_flow_kg_s") if name in (VOLUME_CASE, RISE_CASE) else None
            runs = [case(name, fit_files, test_files, inputs, "t_out_c", PSA_OPERATING,
                         NSSNNConfig(n_inputs=len(inputs), n_states=2, volume_input=volume), replace(config, seed=seed),
                         val_files)
                    for seed in SEEDS]
            cases.append({**runs[0], "seeds": list(SEEDS),
                          "heldout_free_run_rmse_per_seed": [r["heldout_free_run_rmse"] for r in runs],
                          "train_free_run_rmse_per_seed": [r["train_free_run_rmse"] for r in runs],
                          "val_free_run_rmse_per_seed": [r["val_free_run_rmse"] for r in runs],
                          "heldout_free_run_rmse_median": float(np.median([r["heldout_free_run_rmse"] for r in runs])),
                          "wall_time_s_median": float(np.median([r["wall_time_s"] for r in runs]))})
    result: dict = {"cases": cases}
    if PSA.exists():
        result["readme_recipe"] = readme_recipe()
        result["float32_against_float64"] = float32_cost()
    emit("train", result)


if __name__ == "__main__":
    main()
