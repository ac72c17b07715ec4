"""Render the README's results table and its tour from ``bench.json`` (what ``make bench`` writes).

Usage: ``python scripts/bench_table.py [bench.json] [--update README.md]``. Without
``--update`` the table is printed; with it, the part of the README between the
``<!-- bench-table -->`` and ``<!-- /bench-table -->`` markers is replaced by it, and the
tour between ``<!-- tour -->`` and ``<!-- /tour -->`` by the ``tour`` benchmark's commands,
their wall times and what they printed. Every figure comes from the file; a benchmark of the
table that did not run shows as such, and without a ``tour`` result the tour is left as it is.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path
from typing import Any, Callable

START, END = "<!-- bench-table -->", "<!-- /bench-table -->"
TOUR_START, TOUR_END = "<!-- tour -->", "<!-- /tour -->"
#: Column of the comments in the tour (the width of its shorter commands).
TOUR_COMMENT_COLUMN = 53


def _get(data: dict, *keys: str) -> Any:
    for key in keys:
        if not isinstance(data, dict) or key not in data:
            return None
        data = data[key]
    return data


def _f(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    return f"{value:,.0f}" if abs(value) >= 10 ** digits else f"{value:.{digits}g}"


def _rows(bench: dict) -> list[tuple[str, Callable[[dict], str], str]]:
    """(what, figure of the benchmarks, target) per row."""
    def plant(b: dict) -> str:
        p = b["plant"]
        text = (f"{p.get('kernel', 'numpy')} integrator: "
                f"{_f(p['batch_256']['median_sim_s_per_wall_s_all_fields'])} field-s per s aggregate; "
                f"{_f(p['batch_speedup_per_field'])}× per field over one field alone "
                f"({_f(p['one_field']['median_sim_s_per_wall_s_per_field'])} sim-s per s)")
        if "numpy_array_program" in p:
            n = p["numpy_array_program"]
            text += (f"; numpy array program: {_f(n['batch_256']['median_sim_s_per_wall_s_all_fields'])} aggregate, "
                     f"{_f(n['batch_speedup_per_field'])}×, one field {_f(n['one_field']['median_sim_s_per_wall_s_per_field'])}"
                     f"; the batch per field over the numpy one field: "
                     f"{_f(p['batch_256']['median_sim_s_per_wall_s_all_fields'] / n['one_field']['median_sim_s_per_wall_s_per_field'])}×")
        if "torch_on_cpu" in p:
            t = p["torch_on_cpu"]
            text += (f"; torch on the CPU: {_f(t['batch_256']['median_sim_s_per_wall_s_all_fields'])} aggregate, "
                     f"one field {_f(t['one_field']['median_sim_s_per_wall_s_per_field'])}")
        return text

    def recipe(b: dict) -> str:
        r = b["train"]["readme_recipe"]
        return (f"{_f(r['command_cpu_s'])} s of CPU, {_f(r['command_wall_s'])} s wall; held-out free-run RMSE "
                f"{_f(r['heldout_free_run_rmse'])} °C")

    def startup(b: dict) -> str:
        s = b["startup"]
        deferred = s["deferred_loaded_at_start"]
        return (f"{_f(s['help_command']['cpu_s_median'])} s of CPU, {_f(s['help_command']['wall_s_median'])} s wall "
                f"(importing torch alone: {_f(s['import_torch']['cpu_s_median'])} s of CPU); loaded at start of "
                f"{', '.join(s['deferred_libraries'])}: {', '.join(deferred) if deferred else 'none'}")

    def float32(b: dict) -> str:
        r = b["train"]["float32_against_float64"]
        return (f"float32 {_f(r['float32']['wall_s'])} s, {_f(r['float32']['heldout_free_run_rmse'])} °C; "
                f"float64 {_f(r['float64']['wall_s'])} s, {_f(r['float64']['heldout_free_run_rmse'])} °C")

    def sample(b: dict) -> str:
        t = b["mpc"]["paper_5_2_nmpc_oc_timing"]
        d = t["sample_breakdown"]
        return (f"{_f(t['closed_loop_sample_ms_median'])} ms per sample, medians of its parts: controller "
                f"{_f(d['controller_step_ms_median'])} (dual UKF {_f(d['dual_ukf_ms_median'])}, linearisation "
                f"{_f(d['linearisation_ms_median'])}, prediction matrices {_f(d['prediction_matrices_ms_median'])}, "
                f"MPC solve {_f(d['mpc_solve_ms_median'])}), plant and the rest {_f(d['plant_and_rest_ms_median'])}; "
                f"{100 * t['closed_form_share']:.1f} % of the samples solved in closed form (no output bound binding); "
                f"on the same problems all solved by Clarabel, the re-solve "
                f"{_f(t['same_problems']['compiled']['resolve_over_clarabel_median'])} × Clarabel's own solve time")

    def gap(b: dict) -> str:
        cells = []
        for day in ("paper-5.2", "cloudy-day"):
            c = b["control"]["nominal"][day]
            oc, pi, bound = (c[k]["summary"] for k in ("nmpc-oc", "pi-ff", "oracle-no-forecast"))
            seed0 = c["nmpc-oc"]["runs"][0]
            cells.append(f"{day}: {100 * seed0['gap_closed']:.1f} % on seed 0, {100 * oc['gap_closed_of_means']:.1f} % "
                         f"of the seed means (IAE {_f(oc['iae_c_h']['mean'])} against pi-ff {_f(pi['iae_c_h']['mean'])} "
                         f"and the bound {_f(bound['iae_c_h']['mean'])} °C·h), flow variation "
                         f"{_f(oc['flow_tv_over_pi_ff_of_means'])} × pi-ff's, outlet ≤ {_f(oc['max_t_out_c']['max'], 4)} °C, "
                         f"{_f(oc['flagged_solves']['max'])} flagged solves; `--mpc paper` "
                         f"{100 * c['nmpc-oc:paper']['summary']['gap_closed_of_means']:.1f} %")
        return "; ".join(cells)

    def drifted(b: dict) -> str:
        cells = []
        for day in ("paper-5.2", "cloudy-day"):
            c = b["control"]["drifted"][day]
            t = c["targets"]
            resets = c["nmpc"]["summary"]["model_resets"]["max"]
            weights_resets = c["nmpc:weights"]["summary"]["model_resets"]["max"]
            reset_words = "no model reset" if resets == 0 else f"at most {_f(resets)} model resets per run"
            cells.append(f"{day}: nmpc (optical factor) ÷ nmpc-fixed {_f(t['nmpc_over_nmpc_fixed'])}, ÷ pi-ff "
                         f"{_f(t['nmpc_over_pi_ff'])} ({reset_words}); adapting the "
                         f"weights {_f(t['nmpc_weights_over_nmpc_fixed'])} and {_f(t['nmpc_weights_over_pi_ff'])} "
                         f"(at most {_f(weights_resets)} resets)"
                         + (f"; nmpc-oc ÷ nmpc-fixed-oc {_f(t['nmpc_oc_over_nmpc_fixed_oc'])}"
                            if "nmpc_oc_over_nmpc_fixed_oc" in t else ""))
        return "; ".join(cells) + f"; {b['control']['diverged_runs']} of {b['control']['runs']} runs diverged"

    def soiling(b: dict) -> str:
        s = b["control"]["soiling_event"]
        def minutes(values: list) -> str:
            return ", ".join("never" if r is None else f"{r / 60:.0f} min" for r in values)

        cells = []
        for ctrl in ("nmpc", "nmpc-fixed", "nmpc-oc", "nmpc-fixed-oc", "nmpc:weights", "pi-ff"):
            if ctrl not in s:
                continue
            cell = (f"{ctrl} {minutes(s[ctrl]['recovery_s'])} (mean error 30–90 min after it "
                    f"{_f(s[ctrl]['mae_30_to_90_min_after_event_c'])} °C)")
            if "recovery_before_preview_s" in s[ctrl]:
                cell += (f", before the preview {minutes(s[ctrl]['recovery_before_preview_s'])} "
                         f"({_f(s[ctrl]['mae_30_min_after_event_to_preview_c'])} °C)")
            cells.append(cell)
        return ("settled under 0.5 °C after the event up to the 13:30 step, and up to the step's entry into "
                "the MPC's set-point preview, seeds 0–2: " + "; ".join(cells))

    def campaigns(b: dict) -> str:
        c = b["campaign"]

        def split(run: dict) -> list[str]:
            """The command's wall time and its part outside the campaign's own run, when recorded."""
            if "median_outside_run_wall_s" not in run:
                return []
            return [f"the command {_f(run['median_command_wall_s'])} s, {_f(run['median_outside_run_wall_s'])} s "
                    "of it start, imports and exit"]

        def notes(parts: list[str]) -> str:
            return f" ({'; '.join(parts)})" if parts else ""

        n16, n64 = c["nmpc_oc_campaign"], c["nmpc_oc_campaign_64"]
        one_by_one = f"{_f(n16['speedup'])}× one by one"
        return (f"16 jobs: nmpc-oc {_f(n16['median_field_days_per_wall_min'])} batched{notes([one_by_one, *split(n16)])}"
                f", with diagnosis {_f(c['nmpc_oc_diagnosis_campaign']['median_field_days_per_wall_min'])}; pi-ff "
                f"{_f(c['pi_ff_campaign']['batched']['median_field_days_per_wall_min'])} batched "
                f"({_f(c['pi_ff_campaign']['speedup'])}× one by one); 64 jobs: nmpc-oc "
                f"{_f(n64['median_field_days_per_wall_min'])} batched{notes(split(n64))}")

    def faultset(b: dict) -> str:
        c = b["campaign"]
        f = c["faultset_generation_command"]
        ratio = c["faultset_generation"]["speedup"]
        return (f"{_f(f['median_field_days_per_wall_min'])} field-days per wall minute for {f['cases']} realistic "
                f"cases ({_f(f['median_cpu_s_per_case'])} s of CPU per 90-min case); batched {_f(ratio)}× one by one")

    def adapt(b: dict) -> str:
        s = b["adapt"]["structures"]
        key = next((k for k in s if "volume" in k), next(iter(s)))
        r = s[key]
        ratios = ", ".join(_f(a / f) for a, f in zip(r["heldout_adapted_horizon_rmse"], r["heldout_frozen_horizon_rmse"]))
        bias = ", ".join(_f(x) for x in r["heldout_causal_bias_ratio"])
        text = (f"{key}, {r['chosen_setting']} (chosen on the stopping day): adapted "
                f"{', '.join(_f(x) for x in r['heldout_adapted_horizon_rmse'])} against frozen "
                f"{', '.join(_f(x) for x in r['heldout_frozen_horizon_rmse'])} °C (seeds 0–2), {ratios} × frozen; "
                f"a causal bias tracker on the frozen errors: {bias} ×")
        lin = r.get("heldout_linear_correction_ratios")
        if lin:
            def seeds(name: str) -> str:
                return ", ".join(_f(x) for x in lin[name])
            text += (f"; a linear correction of them fitted on that day with hindsight, from the errors "
                     f"known 150 s late: {seeds('hindsight_past_errors')} ×, with the inputs too: "
                     f"{seeds('hindsight_all')} ×, the latter learnt causally (recursive least squares): "
                     f"{seeds('causal_rls')} ×, fitted on the stopping day: {seeds('fitted_on_stopping_day')} ×")
        return text

    def classifier(b: dict) -> str:
        c = b["diagnosis"]["classifiers"]["recurrent"]
        lo, hi = c["macro_f1_ci95"]
        ro = c["residuals_only"]
        return (f"with the valve states: macro-F1 {_f(c['macro_f1'])} (95 % interval {_f(lo)}–{_f(hi)}) on "
                f"{b['diagnosis']['classifiers']['heldout_samples']:,} samples, false alarms "
                f"{_f(100 * c['false_alarm_rate'], 2)} %; with the first minute after each onset excused when it "
                f"says no fault {_f(c['macro_f1_latency_excused']['4'])} (2.5 min: "
                f"{_f(c['macro_f1_latency_excused']['10'])}); from the residuals alone {_f(ro['macro_f1'])}")

    def sensor(b: dict) -> str:
        p = b["diagnosis"]["paper_5_3_nmpc_oc"]
        return (f"{_f(p['on']['sensor_fault_true_mae_c'])} °C with diagnosis, {_f(p['off']['sensor_fault_true_mae_c'])}"
                " °C without")

    def reconnection(b: dict) -> str:
        p, u = (b["diagnosis"]["paper_5_3_nmpc_oc"][k] for k in ("on", "unannounced_on"))
        return (f"announced (the supervisor heats the open loops ahead of it): dip {_f(p['reconnection_dip_c'])} °C "
                f"below the set point (the loops' mix as the valves open: {_f(p['reconnection_mix_dip_c'])} °C), "
                f"overshoot {_f(p['reconnection_overshoot_c'])} °C, {_f(p['reconnection_iae_c_h'])} °C·h over the 15 min "
                f"after it, outlet ≤ {_f(p['max_t_out_c'], 4)} °C, day IAE {_f(p['iae_c_h'])} °C·h; unannounced: dip "
                f"{_f(u['reconnection_dip_c'])} °C (mix {_f(u['reconnection_mix_dip_c'])} °C), day IAE {_f(u['iae_c_h'])} °C·h")

    def real_days(b: dict) -> str:
        r = b["realistic_diagnosis"]["real_days"]
        cells = []
        for ctrl in ("pi-ff", "nmpc-oc"):
            shares = [f"{_f(100 * r[f'day{d}/{ctrl}']['alarmed_share'], 2)} %" for d in (1, 2, 3)]
            cells.append(f"{ctrl}: {' / '.join(shares)}")
        ratios = " / ".join(_f(r[f"day{d}/nmpc-oc"]["iae_ratio"], 3) for d in (1, 2, 3))
        return f"alarmed on days 1 / 2 / 3, {'; '.join(cells)}; nmpc-oc IAE on ÷ off {ratios}"

    def realistic(b: dict) -> str:
        r = b["realistic_diagnosis"]
        ff, p = r["realistic_fault_free"], r["paper_5_3"]
        draws = [v for k, v in p.items() if k.startswith("realistic")]

        def each(key: str) -> str:
            return ", ".join(_f(v[key]) for v in draws)

        return (f"fault-free days alarmed {_f(100 * ff['alarmed_share_mean'], 2)} % on average, at most "
                f"{_f(100 * ff['alarmed_share_max'], 2)} % (9 runs); paper-5.3 on the nominal plant and on "
                f"{len(draws)} realistic draws: sensor-fault MAE {_f(p['nominal']['sensor_fault_true_mae_c'])} °C; "
                f"{each('sensor_fault_true_mae_c')} °C; announced reconnection's dip "
                f"{_f(p['nominal']['reconnection_dip_c'])} °C; {each('reconnection_dip_c')} °C (overshoot "
                f"{_f(p['nominal']['reconnection_overshoot_c'])}; {each('reconnection_overshoot_c')} °C, error over "
                f"the 15 min after it {_f(p['nominal']['reconnection_iae_c_h'])}; {each('reconnection_iae_c_h')} °C·h)")

    def realistic_classifier(b: dict) -> str:
        r = b["realistic_classifiers"]
        cells = []
        for kind in ("recurrent", "neural", "fuzzy"):
            c = r[kind]
            lo, hi = c["macro_f1_ci95"]
            cells.append(f"{kind}: macro-F1 {_f(c['macro_f1'])} ({_f(lo)}–{_f(hi)}), false alarms "
                         f"{_f(100 * c['false_alarm_rate'], 2)} %, {c['cases_alarmed_before_onset']} of "
                         f"{c['faulty_cases']} faulty cases alarmed before onset")
        rec = r["recurrent"]
        ro = rec["residuals_only"]
        gap = (f"; recurrent with the first minute after each onset excused when it says no fault: "
               f"{_f(rec['macro_f1_latency_excused']['4'])} (2.5 min: {_f(rec['macro_f1_latency_excused']['10'])}); "
               f"recurrent from the residuals alone (a disconnection the valve states do not report): "
               f"{_f(ro['macro_f1'])}, false alarms {_f(100 * ro['false_alarm_rate'], 2)} %")
        return f"{r['cases']} held-out cases, deciding with the valve states; " + "; ".join(cells) + gap

    def ukf(b: dict) -> str:
        u = b["ukf"]
        text = f"{_f(u['ours_dual_step_median_ms'])} ms per dual step"
        if "batch" in u:
            bt = u["batch"]
            text += (f"; {bt['filters']} filters stepped together (`step_many`): "
                     f"{_f(bt['step_many_ms_per_filter_median'])} ms per filter, {_f(bt['speedup'])}× one by one")
        return text

    return [
        ("batched plant, 256 fields (`plant`)", plant, "≥ 10× per field"),
        ("README training recipe, as commands (`train`)", recipe, "≤ 60 s CPU, ≤ 180 s wall"),
        ("the same model in float32 and float64 (`train`)", float32, "—"),
        ("a command's start, `workbench --help` (`startup`)", startup, "—"),
        ("closed-loop sample, nmpc-oc on paper-5.2 (`mpc`)", sample, "≤ 5 ms; ≤ 2×"),
        ("nmpc-oc: share of the pi-ff → oracle-no-forecast IAE gap closed, seeds 0–4 (`control`)", gap,
         "≥ 50 %, flow variation ≤ 1.5×, ≤ 305 °C, no flagged solve"),
        ("adaptation on the `drifted` plant, mean IAE over seeds 0–4 (`control`)", drifted, "nmpc ÷ nmpc-fixed ≤ 0.85, ÷ pi-ff ≤ 1"),
        ("`soiling-event`: optics −10 % at 12:00 (`control`)", soiling, "≤ 30 min with adaptation (nmpc), not without"),
        ("campaign jobs, field-days per wall minute on 2 workers (`campaign`)", campaigns, "nmpc-oc ≥ 20"),
        ("`make-faultset --workers 2`, as the command (`campaign`)", faultset, "≥ 20"),
        ("150-s prediction on the PSA day neither fitted nor stopped on (`adapt`)", adapt,
         "adapted ≤ 1.0 °C and ≤ 0.85 × frozen"),
        ("recurrent isolation classifier, held-out fault set of nominal plants (`diagnosis`)", classifier,
         "macro-F1 ≥ 0.95"),
        ("true outlet error during paper-5.3's sensor faults (`diagnosis`)", sensor, "≤ 0.5 °C"),
        ("paper-5.3, nmpc-oc with diagnosis: loops 4 and 6 reconnected (`diagnosis`)", reconnection,
         "dip ≤ 16 °C (half of 32.5)"),
        ("supervisor on the real fault-free ACUREX days (`realistic_diagnosis`)", real_days, "≤ 0.5 %; IAE ÷ ≤ 1.05"),
        ("supervisor on `realistic` plants (`realistic_diagnosis`)", realistic,
         "≤ 0.5 %; MAE ≤ 0.5 / 1.0 °C; dip ≤ 16 °C"),
        ("shipped isolation classifiers on realistic plants (`realistic_classifiers`)",
         realistic_classifier, "macro-F1 ≥ 0.93, false alarms ≤ 0.5 %"),
        ("dual UKF (`ukf`)", ukf, "—"),
    ]


def render(bench: dict) -> str:
    """The markdown table of the benchmarks' figures."""
    versions = sorted({b.get("code_version", "?") for b in bench.values() if isinstance(b, dict)})
    cores = sorted({str(_get(b, "machine", "cores")) for b in bench.values() if isinstance(b, dict)})
    lines = [f"Measured by `make bench` (code {', '.join(versions)}, {', '.join(cores)} cores):", "",
             "| what | measured | target |", "|---|---|---|"]
    for what, figure, target in _rows(bench):
        try:
            cell = figure(bench)
        except (KeyError, TypeError, IndexError, ZeroDivisionError):
            cell = "not measured (the benchmark did not run or failed)"
        lines.append(f"| {what} | {cell} | {target} |")
    return "\n".join(lines) + "\n"


def render_tour(bench: dict) -> str | None:
    """The tour's shell block: each command, its wall time and note, what it printed (None
    without a ``tour`` result)."""
    commands = _get(bench, "tour", "commands")
    if not commands:
        return None
    intro = (f"Each command with its wall time on a {_get(bench, 'tour', 'machine', 'cores')}-core machine "
             f"(process start included; code {bench['tour']['code_version']}, the `tour` benchmark) and what it "
             "printed; `--help` on any of them lists every option with its default.")
    lines = [*textwrap.wrap(intro, width=92), "", "```sh"]
    pad = " " * TOUR_COMMENT_COLUMN
    for c in commands:
        *head, last = c["lines"]
        lines += head
        comment = f"# {c['wall_s']:.0f} s" + (f": {c['note']}" if c["note"] else "")
        lines.append((last.ljust(TOUR_COMMENT_COLUMN) if len(last) < TOUR_COMMENT_COLUMN else last + "    ") + comment)
        lines += [f"{pad}#   {text}" for text in c["printed"]]
    lines.append("```")
    return "\n".join(lines) + "\n"


def _replace_between(text: str, start: str, end: str, body: str) -> str | None:
    if start not in text or end not in text:
        return None
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}{end}{tail}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("bench", type=Path, nargs="?", default=Path("bench.json"), help="results of make bench")
    parser.add_argument("--update", type=Path, metavar="README", help="replace the table and the tour between their markers")
    args = parser.parse_args()
    bench = json.loads(args.bench.read_text())
    table, tour = render(bench), render_tour(bench)
    if not args.update:
        print(table, end="")
        return 0
    text = args.update.read_text()
    for start, end, body in ((START, END, table), (TOUR_START, TOUR_END, tour)):
        if body is None:
            print(f"bench_table: no {start.strip('<!-> ')} result in {args.bench}; left as it is", file=sys.stderr)
            continue
        replaced = _replace_between(text, start, end, body)
        if replaced is None:
            print(f"bench_table: {args.update} has no {start} … {end} markers", file=sys.stderr)
            return 2
        text = replaced
    args.update.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
