"""Benchmark: MPC solve times, closed-loop sample time, and the controller comparison.

1. re-solve wall time against Clarabel's own solve time, per MPC solve, over the problems
   of a closed-loop nmpc-oc run of paper-5.2 (target: total ≤ 2 × Clarabel's), both ways:
   the controller's compiled re-solve (CVXPY's parameter map + Clarabel) and CVXPY's
   ``problem.solve``, on the same recorded problems;
2. wall time of one full closed-loop sample (plant PDE, sensors, dual UKF, linearisation,
   MPC), median over the same run (target ≤ 5 ms);
3. pi-ff, nmpc-fixed, nmpc, nmpc-oc and nmpc-oc with the reference preview (the known
   future set points over the horizon) on paper-5.2 and cloudy-day, same day and seed: the
   metrics and the targets (nmpc-oc IAE ≤ 0.6 × pi-ff, settled MAE ≤ 0.5 °C, outlet ≤ 305 °C);
   beside them, the share of pi-ff's IAE accrued while the flow sat at a pump limit and the
   IAE ratio over the other samples; and nmpc-oc, with and without the preview, on the other
   shipped models with the same inputs: the one trained from a random start (``@physics``:
   checkpoints/acurex-physics.pt, the default before the warm-up model) and the warm-up
   model with the volume step (``@volume``: checkpoints/acurex-physics-volume.pt). The
   default is acurex-physics-warm.pt.
Prints one JSON object.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from workbench.control.mpc import MPC, MPCConfig  # noqa: E402
from workbench.control.registry import make_controller  # noqa: E402
from workbench.experiments.closed_loop import run_experiment  # noqa: E402
from workbench.sim.scenarios import SCENARIOS  # noqa: E402
from _common import emit  # noqa: E402

CHECKPOINTS = {"": None, "physics": Path(__file__).resolve().parents[2] / "checkpoints" / "acurex-physics.pt",
               "volume": Path(__file__).resolve().parents[2] / "checkpoints" / "acurex-physics-volume.pt"}
CONTROLLERS = ("pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc", "nmpc-oc+preview",
               *(f"nmpc-oc{extra}@{tag}" for tag in CHECKPOINTS if tag for extra in ("", "+preview")))
KEYS = ("iae_c_h", "iae_at_flow_limit_c_h", "rmse_c", "settled_mae_c", "max_t_out_c", "time_above_305_s", "energy_mwh", "flow_total_variation_l_s")


def resolve_timing(problems: list[tuple]) -> dict:
    """Median re-solve and Clarabel times [ms] of the same problems, compiled and problem.solve."""
    out = {}
    for mode in ("compiled", "cvxpy"):
        mpc = MPC(MPCConfig(resolve=mode))
        total, solver, moves = [], [], []
        for args in problems:
            r = mpc.solve(*args)
            total.append(r.solve_time_s * 1e3)
            solver.append(r.solver_time_s * 1e3)
            moves.append(r.u)
        total, solver = np.array(total), np.array(solver)
        out[mode] = {"resolve_ms_median": float(np.median(total)), "clarabel_ms_median": float(np.median(solver)),
                     "resolve_over_clarabel_median": float(np.median(total / solver)), "failures": mpc.failures}
        out[mode]["_moves"] = moves
    out["max_abs_input_difference_l_s"] = float(np.max(np.abs(np.subtract(out["compiled"].pop("_moves"),
                                                                           out["cvxpy"].pop("_moves")))))
    out["problems"] = len(problems)
    return out


def _off_limit(row: dict) -> float:
    return row["iae_c_h"] - row["iae_at_flow_limit_c_h"]


def main() -> None:
    out: dict = {}
    recorded: list[tuple] = []
    comparison = {}
    for name in ("paper-5.2", "cloudy-day"):
        rows = {}
        for ctrl in CONTROLLERS:
            label, _, model = ctrl.partition("@")
            base, _, extra = label.partition("+")
            settings = {"checkpoint": CHECKPOINTS[model], "mpc.reference_preview": extra == "preview"}
            controller = make_controller(base, settings if base.startswith("nmpc") else {})
            if name == "paper-5.2" and ctrl == "nmpc-oc":
                solve = controller.mpc.solve

                def recording(lin, x0, target, u_prev, solve=solve):
                    recorded.append((lin, np.array(x0, dtype=float), target, u_prev))
                    return solve(lin, x0, target, u_prev)

                controller.mpc.solve = recording
            r = run_experiment(SCENARIOS[name], controller, seed=0)
            row = {k: r.metrics[k] for k in KEYS}
            s = r.signals
            row["sample_wall_ms_median"] = float(np.median(s["sample_wall_ms"]))
            if "ctrl_solve_ms" in s:
                row["solve_ms_median"] = float(np.median(s["ctrl_solve_ms"]))
                row["clarabel_ms_median"] = float(np.median(s["ctrl_solver_ms"]))
                row["solve_over_clarabel_median"] = float(np.median(s["ctrl_solve_ms"] / s["ctrl_solver_ms"]))
                row["flagged_solves"] = int((s["ctrl_mpc_ok"] < 0.5).sum())
            rows[ctrl] = row
        rows["targets"] = {
            "nmpc_oc_iae_over_pi_ff": rows["nmpc-oc"]["iae_c_h"] / rows["pi-ff"]["iae_c_h"],
            # the same ratio over the samples away from the pump's flow limits, where the
            # controllers could act (diagnostic, not the target)
            "nmpc_oc_iae_off_limit_over_pi_ff": _off_limit(rows["nmpc-oc"]) / _off_limit(rows["pi-ff"]),
            "pi_ff_iae_share_at_flow_limit": rows["pi-ff"]["iae_at_flow_limit_c_h"] / rows["pi-ff"]["iae_c_h"],
            "nmpc_oc_settled_mae_c": rows["nmpc-oc"]["settled_mae_c"],
            "nmpc_oc_max_t_out_c": rows["nmpc-oc"]["max_t_out_c"],
            # with the known future set points over the horizon (MPCConfig.reference_preview)
            "nmpc_oc_preview_iae_over_pi_ff": rows["nmpc-oc+preview"]["iae_c_h"] / rows["pi-ff"]["iae_c_h"],
            "nmpc_oc_preview_settled_mae_c": rows["nmpc-oc+preview"]["settled_mae_c"],
            "nmpc_oc_preview_max_t_out_c": rows["nmpc-oc+preview"]["max_t_out_c"],
        }
        # on the other shipped models: from a random start, and the warm-up model with the volume step
        for tag in (t for t in CHECKPOINTS if t):
            rows["targets"] |= {
                f"nmpc_oc_{tag}_iae_over_pi_ff": rows[f"nmpc-oc@{tag}"]["iae_c_h"] / rows["pi-ff"]["iae_c_h"],
                f"nmpc_oc_preview_{tag}_iae_over_pi_ff": rows[f"nmpc-oc+preview@{tag}"]["iae_c_h"] / rows["pi-ff"]["iae_c_h"],
                f"nmpc_oc_preview_{tag}_settled_mae_c": rows[f"nmpc-oc+preview@{tag}"]["settled_mae_c"],
                f"nmpc_oc_preview_{tag}_max_t_out_c": rows[f"nmpc-oc+preview@{tag}"]["max_t_out_c"],
            }
        comparison[name] = rows
    out["comparison"] = comparison
    oc = comparison["paper-5.2"]["nmpc-oc"]
    out["paper_5_2_nmpc_oc_timing"] = {
        "resolve_ms_median": oc["solve_ms_median"],
        "clarabel_solve_ms_median": oc["clarabel_ms_median"],
        "resolve_over_clarabel_median": oc["solve_over_clarabel_median"],
        "closed_loop_sample_ms_median": oc["sample_wall_ms_median"],
        "same_problems": resolve_timing(recorded),
    }
    emit("mpc", out)


if __name__ == "__main__":
    main()
