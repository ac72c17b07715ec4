"""Benchmark: MPC solve times and the closed-loop sample time of nmpc-oc.

1. re-solve wall time against Clarabel's own solve time, per MPC solve, over the problems
   of a closed-loop nmpc-oc run of paper-5.2 (seed 0, the default ``tuned`` MPC preset;
   target: total ≤ 2 × Clarabel's), over the samples Clarabel solves and, on the same
   recorded problems all solved by Clarabel, both ways: the compiled re-solve (CVXPY's
   parameter map + Clarabel) and CVXPY's ``problem.solve``; beside them the share of
   samples solved in closed form without Clarabel, where no output bound binds
   (``MPCConfig.unconstrained_first``), the median solve time with it and its largest
   input difference to Clarabel's;
2. wall time of one full closed-loop sample (plant PDE, sensors, dual UKF, linearisation,
   MPC), median over the same run (target ≤ 5 ms), with the paper's settings
   (``--mpc paper``) beside it;
3. where a sample's time goes, medians over the same run: the controller's dual UKF step,
   linearisation, prediction matrices and MPC solve (CVXPY's parameter update + Clarabel),
   its whole step, and the rest of the sample (plant PDE, instruments, pump, logging).

Control quality (IAE, the share of the oracle gap closed) is in the ``control`` benchmark.
Prints one JSON object.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from workbench.control.mpc import MPC, MPCConfig  # noqa: E402
from workbench.control.registry import make_controller  # noqa: E402
from workbench.experiments.closed_loop import run_experiment  # noqa: E402
from workbench.sim.scenarios import SCENARIOS  # noqa: E402
from _common import emit  # noqa: E402


def resolve_timing(config: MPCConfig, problems: list[tuple]) -> dict:
    """Median re-solve and Clarabel times [ms] of the same problems, every one solved by
    Clarabel, compiled and by problem.solve; and, as the controller solves them (the closed
    form first), the median time, the share solved without Clarabel and the largest input
    difference to the compiled Clarabel solves [l/s]."""
    out = {}
    first = MPC(config)
    results = [first.solve_affine(*args) for args in problems]
    out["unconstrained_first"] = {"solve_ms_median": float(np.median([r.solve_time_s * 1e3 for r in results])),
                                  "closed_form_share": float(np.mean([r.closed_form for r in results]))}
    for mode in ("compiled", "cvxpy"):
        mpc = MPC(replace(config, resolve=mode, unconstrained_first=False))
        total, solver, moves = [], [], []
        for args in problems:
            r = mpc.solve_affine(*args)
            total.append(r.solve_time_s * 1e3)
            solver.append(r.solver_time_s * 1e3)
            moves.append(r.u)
        total, solver = np.array(total), np.array(solver)
        out[mode] = {"resolve_ms_median": float(np.median(total)), "clarabel_ms_median": float(np.median(solver)),
                     "resolve_over_clarabel_median": float(np.median(total / solver)), "failures": mpc.failures}
        out[mode]["_moves"] = moves
    compiled = out["compiled"].pop("_moves")
    out["max_abs_input_difference_l_s"] = float(np.max(np.abs(np.subtract(compiled, out["cvxpy"].pop("_moves")))))
    out["unconstrained_first"]["max_abs_input_difference_to_clarabel_l_s"] = float(
        np.max(np.abs(np.subtract([r.u for r in results], compiled))))
    out["problems"] = len(problems)
    return out


PARTS = {"dual_ukf": ("filter", "step"), "linearisation": (None, "_linearize"),
         "prediction_matrices": (None, "_predictions"), "mpc_solve": ("mpc", "solve_affine")}


def _time_parts(controller) -> list[dict[str, float]]:
    """Wrap the controller's step and its parts with timers: one dict of wall times [ms] per
    sample (a part called twice in a sample, as after a model reset, counts both calls)."""
    samples: list[dict[str, float]] = []

    def timed(owner, method: str, part: str) -> None:
        inner = getattr(owner, method)

        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                samples[-1][part] = samples[-1].get(part, 0.0) + (time.perf_counter() - t0) * 1e3

        setattr(owner, method, wrapper)

    for part, (attribute, method) in PARTS.items():
        timed(getattr(controller, attribute) if attribute else controller, method, part)
    step = controller.step

    def whole(*args, **kwargs):
        samples.append({})
        t0 = time.perf_counter()
        action = step(*args, **kwargs)
        samples[-1]["controller_step"] = (time.perf_counter() - t0) * 1e3
        return action

    controller.step = whole
    return samples


def timed_run(settings: dict | None, recorded: list[tuple] | None = None) -> dict:
    """One closed-loop nmpc-oc run of paper-5.2: sample and solve times, and where a sample's
    time goes; ``recorded`` collects the MPC problems it solved."""
    controller = make_controller("nmpc-oc", settings)
    if recorded is not None:
        solve = controller.mpc.solve_affine

        def recording(F, G, target, u_prev, solve=solve):
            recorded.append((np.array(F), np.array(G), np.array(target, dtype=float), u_prev))
            return solve(F, G, target, u_prev)

        controller.mpc.solve_affine = recording
    parts = _time_parts(controller)
    s = run_experiment(SCENARIOS["paper-5.2"], controller, seed=0).signals
    sample_ms = s["sample_wall_ms"].to_numpy()
    step_ms = np.array([p["controller_step"] for p in parts])
    if len(step_ms) != len(sample_ms):
        raise RuntimeError(f"{len(step_ms)} controller steps timed for {len(sample_ms)} samples")
    breakdown = {f"{part}_ms_median": float(np.median([p.get(part, 0.0) for p in parts])) for part in PARTS}
    breakdown["controller_step_ms_median"] = float(np.median(step_ms))
    breakdown["plant_and_rest_ms_median"] = float(np.median(sample_ms - step_ms))
    solved = s[s["ctrl_mpc_closed_form"] < 0.5]  # the samples Clarabel solved (None: it solved none)
    clarabel = {"resolve_ms_median": float(np.median(solved["ctrl_solve_ms"])),
                "clarabel_solve_ms_median": float(np.median(solved["ctrl_solver_ms"])),
                "resolve_over_clarabel_median": float(np.median(solved["ctrl_solve_ms"] / solved["ctrl_solver_ms"]))
                } if len(solved) else dict.fromkeys(("resolve_ms_median", "clarabel_solve_ms_median",
                                                     "resolve_over_clarabel_median"))
    return {"closed_loop_sample_ms_median": float(np.median(sample_ms)), "sample_breakdown": breakdown,
            "solve_ms_median": float(np.median(s["ctrl_solve_ms"])),
            "closed_form_share": float(s["ctrl_mpc_closed_form"].mean()), "clarabel_solves": int(len(solved)),
            **clarabel, "flagged_solves": int((s["ctrl_mpc_ok"] < 0.5).sum()), "config": controller.config.mpc.__dict__}


def main() -> None:
    recorded: list[tuple] = []
    tuned = timed_run(None, recorded)
    paper = timed_run({"mpc": "paper"})
    tuned["same_problems"] = resolve_timing(make_controller("nmpc-oc").config.mpc, recorded)
    emit("mpc", {"paper_5_2_nmpc_oc_timing": tuned, "paper_5_2_nmpc_oc_paper_settings_timing": paper})


if __name__ == "__main__":
    main()
