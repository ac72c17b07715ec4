"""Campaigns: expansion, resumption, failure isolation, backends, batched runs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cli import main
from workbench.experiments import campaign as C
from workbench.experiments import campaign_spec as S
from workbench.experiments.report import campaign_report
from workbench.experiments.closed_loop import run_experiment
from workbench.control.registry import make_controller
from workbench.control.nmpc import NeuralMPC
from workbench.sim.runner import run_batch, run_scenario, wall_time_columns
from workbench.errors import ConfigError
from workbench.sim.plant_spec import PLANT_PRESETS
from workbench.sim.scenarios import SCENARIOS, Scenario
from workbench.sim.faults import SensorOffset

#: A day for building controllers outside a campaign.
DAY = SCENARIOS["paper-5.1"]


def _tiny_template(tmp_path: Path, minutes: int = 20) -> Path:
    end = f"12:{minutes:02d}"
    sc = dataclasses.replace(SCENARIOS["cloudy-day"], name="tiny", start="12:00", end=end,
                             reference=(("12:00", 250.0), ("12:10", 255.0)))
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(sc.to_dict()))
    return path


def _spec(tmp_path: Path, **over) -> dict:
    data = {
        "name": "tiny", "seed": 5, "batch_size": 3,
        "scenarios": {"random_days": 2, "template": str(_tiny_template(tmp_path))},
        "faults": {"cases": ["none", "random"], "random_kinds": ["sensor_offset", "actuator_bias"]},
        "controllers": [{"name": "pi-ff"}, {"label": "pi-ff-soft", "name": "pi-ff", "options": {"kp": 0.3}}],
    }
    data.update(over)
    return data


def _stored(out: Path) -> dict[str, tuple[dict, pd.DataFrame]]:
    res = {}
    for d in sorted((out / "jobs").iterdir()):
        r = json.loads((d / C.JOB_RESULT).read_text())
        s = pd.read_parquet(d / C.JOB_SIGNALS)
        res[d.name] = (r["metrics"], s.drop(columns=wall_time_columns(s)))
    return res


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k][0] == b[k][0], k
        pd.testing.assert_frame_equal(a[k][1], b[k][1], check_exact=True)


def test_expansion_is_deterministic_and_paired(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path))
    jobs = S.expand(spec)
    assert [j["job_id"] for j in jobs] == [j["job_id"] for j in S.expand(S.spec_from_dict(_spec(tmp_path)))]
    # 2 days x 2 fault entries x 1 seed = 4 cases, each run by both controllers
    assert len(jobs) == 8
    by_case: dict[int, list[dict]] = {}
    for j in jobs:
        by_case.setdefault(j["case"], []).append(j)
    for members in by_case.values():
        assert {m["controller"]["label"] for m in members} == {"pi-ff", "pi-ff-soft"}
        assert len({json.dumps(m["scenario"], sort_keys=True) for m in members}) == 1
        assert len({m["seed"] for m in members}) == 1
    kinds = {j["fault_kind"] for j in jobs}
    assert "none" in kinds and kinds <= {"none", "sensor_offset", "actuator_bias"}


def test_grid_and_random_sweeps(tmp_path):
    grid = S.spec_from_dict(_spec(tmp_path, controllers=[{"name": "pi-ff", "sweep": {"kp": [0.3, 0.5, 0.7]}}]))
    jobs = S.expand(grid)
    assert len(jobs) == 4 * 3
    assert sorted({j["controller"]["options"]["kp"] for j in jobs}) == [0.3, 0.5, 0.7]
    rand = S.spec_from_dict(_spec(tmp_path, sampling="random", n_jobs=3,
                                  controllers=[{"name": "pi-ff", "sweep": {"ti_s": {"log_uniform": [100.0, 400.0]}}}]))
    jobs = S.expand(rand)
    assert len(jobs) == 3
    assert all(100.0 <= j["controller"]["options"]["ti_s"] <= 400.0 for j in jobs)


@pytest.mark.parametrize("change, message", [
    ({"controllers": [{"name": "pid"}]}, "name must be one of"),
    ({"sampling": "sobol"}, "sampling must be"),
    ({"faults": {"cases": ["bogus"]}}, "faults.cases"),
    ({"faults": {"cases": ["random"], "random_kinds": ["meteor"]}}, "random_kinds"),
    ({"batch_size": 0}, "batch_size"),
    ({"colour": "red"}, "top level: unknown setting"),
    ({"controllers": [{"name": "pi-ff", "sweep": {"kp": {"uniform": [0.1, 0.9]}}}]}, "need sampling = 'random'"),
])
def test_bad_specs_name_the_field(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        S.spec_from_dict(_spec(tmp_path, **change))


def test_batched_runs_equal_one_by_one(tmp_path):
    """run_batch gives each scenario exactly what run_scenario gives it alone."""
    base = dataclasses.replace(SCENARIOS["cloudy-day"], start="12:00", end="12:30")
    scenarios = [
        base,
        dataclasses.replace(base, date="2002-08-02", faults=(SensorOffset(signal="t_out_c", offset=8.0,
                                                                          start_s=12 * 3600 + 600, duration_s=600),)),
        dataclasses.replace(base, date="2002-06-21", reference=(("12:00", 280.0),)),
    ]
    seeds = [1, 2, 3]
    batch = run_batch(scenarios, [make_controller("pi-ff") for _ in range(3)], seeds)
    for sc, seed, b in zip(scenarios, seeds, batch):
        alone = run_experiment(sc, "pi-ff", seed=seed)
        cols = wall_time_columns(alone.signals)
        pd.testing.assert_frame_equal(b.signals.drop(columns=cols), alone.signals.drop(columns=cols), check_exact=True)
        np.testing.assert_equal(b.metrics, alone.metrics)  # NaN equals NaN here


def test_batched_closed_loop_jobs_equal_one_by_one():
    """The adaptive MPC with diagnosis, batched with other controllers on one plant, gives each
    run what it gets alone (a faulted run beside a fault-free one)."""
    base = dataclasses.replace(SCENARIOS["cloudy-day"], start="12:00", end="12:20")
    faulted = dataclasses.replace(base, faults=(SensorOffset(signal="t_out_c", offset=8.0,
                                                             start_s=12 * 3600 + 300, duration_s=300),))
    variants = [{"name": "nmpc-oc", "diagnosis": True}, {"name": "nmpc-oc", "diagnosis": False},
                {"name": "pi-ff", "diagnosis": True}]
    scenarios, seeds = [faulted, base, faulted], [4, 5, 6]
    batch = run_batch(scenarios, [C.build_controller(v, sc, seed) for v, sc, seed in zip(variants, scenarios, seeds)],
                      seeds)
    for v, sc, seed, b in zip(variants, scenarios, seeds, batch):
        alone = run_batch([sc], [C.build_controller(v, sc, seed)], [seed])[0]
        cols = wall_time_columns(alone.signals)
        pd.testing.assert_frame_equal(b.signals.drop(columns=cols), alone.signals.drop(columns=cols), check_exact=True)


def test_batched_adaptive_controllers_step_together_and_equal_one_by_one(monkeypatch):
    """Adaptive MPCs of one checkpoint and configuration, batched on one plant, step their dual
    filters together (one step_batch call per sample) and give each run what it gets alone:
    different days, seeds and plants, one of them frozen (nmpc-fixed), the paper's Pww so
    that the weights and their projection move; two more inside diagnosing supervisors (one
    with a sensor fault), which step their controllers together too; and two nmpc, which
    estimate the optical factor, batched among themselves."""
    base = dataclasses.replace(SCENARIOS["cloudy-day"], start="12:00", end="12:20")
    faulted = dataclasses.replace(base, faults=(SensorOffset(signal="t_out_c", offset=8.0,
                                                             start_s=12 * 3600 + 300, duration_s=300),))
    scenarios = [base, dataclasses.replace(base, date="2002-08-02"), dataclasses.replace(base, reference=(("12:00", 270.0),)),
                 base, faulted, base, base, dataclasses.replace(base, date="2002-08-02")]
    variants = [{"name": "nmpc-oc", "options": {"p_ww0": 5e-3}}, {"name": "nmpc-oc", "options": {"p_ww0": 5e-3}},
                {"name": "nmpc-oc", "options": {"p_ww0": 5e-3}}, {"name": "nmpc-fixed"},
                {"name": "nmpc-oc", "diagnosis": True}, {"name": "nmpc-oc", "diagnosis": True},  # the supervisors' batch
                {"name": "nmpc"}, {"name": "nmpc"}]
    seeds = [4, 5, 6, 7, 8, 9, 10, 11]
    plants = [PLANT_PRESETS["drifted"], PLANT_PRESETS["nominal"], PLANT_PRESETS["drifted"], PLANT_PRESETS["nominal"],
              PLANT_PRESETS["nominal"], PLANT_PRESETS["drifted"], PLANT_PRESETS["drifted"], PLANT_PRESETS["nominal"]]
    calls = []
    original = NeuralMPC.step_batch.__func__
    monkeypatch.setattr(NeuralMPC, "step_batch",
                        classmethod(lambda cls, *a: calls.append(len(a[0])) or original(cls, *a)))
    batch = run_batch(scenarios, [C.build_controller(v, sc, seed) for v, sc, seed in zip(variants, scenarios, seeds)],
                      seeds, plant=plants)
    assert calls and set(calls) == {6, 2}  # the bare MPCs, and the two inside the supervisors
    for v, sc, seed, plant, b in zip(variants, scenarios, seeds, plants, batch):
        alone = run_scenario(sc, C.build_controller(v, sc, seed), seed, plant=plant)
        cols = wall_time_columns(alone.signals)
        pd.testing.assert_frame_equal(b.signals.drop(columns=cols), alone.signals.drop(columns=cols),
                                      check_exact=False, rtol=1e-9, atol=1e-9)
    assert batch[0].signals["ctrl_adapting"].iloc[1:].all()
    assert batch[6].signals["ctrl_optics_factor"].iloc[-1] < batch[7].signals["ctrl_optics_factor"].iloc[-1]


def test_batched_supervisors_prepare_and_follow_a_reconnection_as_each_does_alone():
    """paper-5.3 across its disconnection and announced reconnection, two diagnosing nmpc-oc
    runs on one batched plant (the nominal field and a `realistic` draw): each supervisor
    models its own returning loops, raises its own set point and solves its own open loops'
    outlet from the mix, as it does alone."""
    around = dataclasses.replace(SCENARIOS["paper-5.3"], start="12:55", end="14:10")
    plants, seeds = [PLANT_PRESETS["nominal"], PLANT_PRESETS["realistic"]], [0, 3]
    variant = {"name": "nmpc-oc", "diagnosis": True}
    batch = run_batch([around, around], [C.build_controller(variant, around, seed) for seed in seeds], seeds,
                      plant=plants)
    for seed, plant, b in zip(seeds, plants, batch):
        assert (b.signals["ctrl_diag_preheat_c"] > 0).any() and (b.signals["ctrl_diag_flushing"] > 0).any()
        alone = run_scenario(around, C.build_controller(variant, around, seed), seed, plant=plant)
        cols = wall_time_columns(alone.signals)
        pd.testing.assert_frame_equal(b.signals.drop(columns=cols), alone.signals.drop(columns=cols),
                                      check_exact=False, rtol=1e-9, atol=1e-9)


def test_chunks_group_jobs_of_equal_sample_time_and_length(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path))
    jobs = C.expand(spec)
    short = dataclasses.replace(Scenario.from_dict(jobs[0]["scenario"]), end="12:10")
    odd = {**jobs[0], "job_id": "odd", "scenario": short.to_dict()}
    tasks = C.chunks([*jobs, odd], batch_size=4, workers=2)
    assert sorted(j["job_id"] for t in tasks for j in t) == sorted([*(j["job_id"] for j in jobs), "odd"])
    assert all(len(t) <= 4 for t in tasks)
    for t in tasks:  # a task shares one plant: one sample time, one length
        assert len({(Scenario.from_dict(j["scenario"]).sample_time_s, len(Scenario.from_dict(j["scenario"]).times_s()))
                    for j in t}) == 1
    assert [j["job_id"] for t in tasks for j in t if len(t) == 1] == ["odd"]
    assert [len(t) for t in C.chunks(jobs, batch_size=1)] == [1] * len(jobs)


def test_batched_runs_reject_mismatched_lengths():
    a = dataclasses.replace(SCENARIOS["cloudy-day"], start="12:00", end="12:30")
    b = dataclasses.replace(a, end="12:45")
    with pytest.raises(ValueError, match="samples"):
        run_batch([a, b], [make_controller("pi-ff"), make_controller("pi-ff")], [0, 0])


def test_resumption_runs_only_what_is_missing(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path))
    out = tmp_path / "out"
    first = C.run_campaign(spec, out, workers=1)
    assert first["ok"] == first["jobs"] == 8 and first["skipped"] == 0
    before = _stored(out)
    again = C.run_campaign(spec, out, workers=1)
    assert again["ran"] == 0 and again["skipped"] == 8
    victims = sorted(before)[:2]
    for v in victims:
        for f in (out / "jobs" / v).iterdir():
            f.unlink()
        (out / "jobs" / v).rmdir()
    resumed = C.run_campaign(spec, out, workers=2)
    assert resumed["ran"] == 2 and resumed["skipped"] == 6
    _assert_same(before, _stored(out))


def test_a_directory_of_another_campaign_is_refused(tmp_path):
    out = tmp_path / "out"
    C.run_campaign(S.spec_from_dict(_spec(tmp_path, faults={"cases": ["none"]})), out, workers=1)
    with pytest.raises(ValueError, match="another campaign"):
        C.run_campaign(S.spec_from_dict(_spec(tmp_path, seed=6)), out, workers=1)


def test_a_failing_job_is_recorded_and_the_others_finish(tmp_path, monkeypatch):
    real = C.build_controller

    def build(variant, scenario, seed, plant=None):
        if variant["label"] == "pi-ff-soft" and variant["options"].get("kp") == 0.3:
            raise RuntimeError("injected controller failure")
        return real(variant, scenario, seed, plant)

    monkeypatch.setattr(C, "build_controller", build)
    spec = S.spec_from_dict(_spec(tmp_path))
    out = tmp_path / "out"
    counts = C.run_campaign(spec, out, workers=1)  # inline: the monkeypatch reaches the jobs
    assert counts["failed"] == 4 and counts["ok"] == 4
    table = C.load_results(out)
    failed = table[table["status"] == "failed"]
    assert set(failed["controller"]) == {"pi-ff-soft"}
    assert failed["error"].str.contains("injected controller failure").all()
    r = json.loads((out / "jobs" / failed["job_id"].iloc[0] / C.JOB_RESULT).read_text())
    assert "RuntimeError" in r["traceback"]
    # the batch that held a failing job was rerun job by job: its healthy members are stored
    assert (table[table["controller"] == "pi-ff"]["status"] == "ok").all()
    # a resume retries only the failed ones
    monkeypatch.setattr(C, "build_controller", real)
    again = C.run_campaign(spec, out, workers=1)
    assert again["ran"] == 4 and again["ok"] == 4


def test_batching_does_not_change_results(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path))
    C.run_campaign(spec, tmp_path / "batched", workers=1)
    C.run_campaign(dataclasses.replace(spec, batch_size=1), tmp_path / "single", workers=1)
    _assert_same(_stored(tmp_path / "batched"), _stored(tmp_path / "single"))


@pytest.mark.slow
def test_local_and_ray_give_the_same_results(tmp_path):
    pytest.importorskip("ray")
    spec = S.spec_from_dict(_spec(tmp_path))
    C.run_campaign(spec, tmp_path / "local", workers=2)
    C.run_campaign(spec, tmp_path / "ray", backend="ray", workers=2)
    _assert_same(_stored(tmp_path / "local"), _stored(tmp_path / "ray"))


def test_report_percentiles_match_numpy(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path, scenarios={"random_days": 5, "template": str(_tiny_template(tmp_path))},
                                  faults={"cases": ["none"]}, controllers=[{"name": "pi-ff"}]))
    out = tmp_path / "out"
    C.run_campaign(spec, out, workers=1)
    table = C.load_results(out)
    report = campaign_report(out)
    (row,) = [r for r in report["table"] if r["fault_kind"] == "all"]
    iae = table["iae_c_h"].to_numpy()
    assert row["jobs"] == 5
    assert row["metrics"]["iae_c_h"]["median"] == pytest.approx(np.median(iae), rel=1e-12)
    assert row["metrics"]["iae_c_h"]["p5"] == pytest.approx(np.percentile(iae, 5), rel=1e-12)
    assert row["metrics"]["iae_c_h"]["p95"] == pytest.approx(np.percentile(iae, 95), rel=1e-12)
    # no run had a sensor fault: the metric has no values rather than a made-up number
    assert row["metrics"]["sensor_fault_true_mae_c"]["n"] == 0


def test_cli_campaign_and_report(tmp_path, capsys, monkeypatch):
    data = _spec(tmp_path)
    # the template is named relative to the spec's folder, not the working directory
    lines = [f'name = "{data["name"]}"', f"seed = {data['seed']}", "[scenarios]", "random_days = 1",
             'template = "tiny.json"', "[faults]", 'cases = ["random"]',
             'random_kinds = ["sensor_offset"]', "[[controllers]]", 'name = "pi-ff"', "[[controllers]]",
             'label = "nmpc-oc+diag"', 'name = "nmpc-oc"', "diagnosis = true"]
    spec_path = tmp_path / "tiny.toml"
    spec_path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path.parent)
    assert main(["campaign", str(spec_path), "--out", str(out), "--workers", "1", "--no-progress", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["ok"] == 2 and summary["failed_total"] == 0
    assert main(["campaign-report", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert "rest on fewer than 10 jobs (as few as 1)" in captured.err  # one job per row
    labels = {r["controller"] for r in report["table"]}
    assert labels == {"pi-ff", "nmpc-oc+diag"}
    diag = next(r for r in report["table"] if r["controller"] == "nmpc-oc+diag" and r["fault_kind"] == "all")
    assert diag["metrics"]["fault_detected"]["n"] == 1
    for name in ("report.md", "report.json", "report.png", "report.svg"):
        assert (out / name).stat().st_size > 0
    assert "**Warning**: 4 of 4 rows rest on fewer than 10 jobs" in (out / "report.md").read_text()
    assert main(["campaign-report", str(tmp_path)]) == 2
    assert "not a campaign directory" in capsys.readouterr().err
    assert main(["campaign", "no-such-spec", "--out", str(out)]) == 2


def test_supervisor_settings_reach_the_supervisor():
    from workbench.diagnosis.supervisor import Supervisor

    ctrl = C.build_controller({"label": "d", "name": "pi-ff", "diagnosis": True,
                               "options": {"supervisor.energy.threshold": 50.0, "supervisor.transient_step_c": 3.0}}, DAY, 0)
    assert isinstance(ctrl, Supervisor)
    assert ctrl.config.energy.threshold == 50.0 and ctrl.config.transient_step_c == 3.0
    with pytest.raises(ValueError, match="need diagnosis = true"):
        C.build_controller({"label": "d", "name": "pi-ff", "options": {"supervisor.transient_step_c": 3.0}}, DAY, 0)
    with pytest.raises(ValueError, match="unknown setting 'gain'"):
        C.build_controller({"label": "d", "name": "pi-ff", "diagnosis": True, "options": {"supervisor.gain": 1.0}}, DAY, 0)
    with pytest.raises(ValueError, match="'energy' needs a field"):
        C.build_controller({"label": "d", "name": "pi-ff", "diagnosis": True, "options": {"supervisor.energy": 1.0}}, DAY, 0)
    with pytest.raises(ValueError, match="unknown setting 'kq'"):
        C.build_controller({"label": "d", "name": "pi-ff", "options": {"kq": 1.0}}, DAY, 0)


def test_report_names_swept_variants(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path, scenarios={"random_days": 1, "template": str(_tiny_template(tmp_path))},
                                  faults={"cases": ["none"]},
                                  controllers=[{"name": "pi-ff", "options": {"ti_s": 250.0}, "sweep": {"kp": [0.3, 0.6]}}]))
    C.run_campaign(spec, tmp_path / "out", workers=1)
    names = {r["controller"] for r in campaign_report(tmp_path / "out")["table"]}
    assert names == {"pi-ff [kp=0.3]", "pi-ff [kp=0.6]"}


def test_the_documented_example_and_the_shipped_specs_expand():
    import re

    tomllib = S.tomllib  # tomllib, or tomli on Python 3.10
    readme = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text()
    block = re.search(r"## Campaigns.*?```toml\n(.*?)```", readme, re.S).group(1)
    jobs = S.expand(S.spec_from_dict(tomllib.loads(block)))
    # 2 scenarios x 2 fault entries, each run by 3 pi-ff gains and the diagnosing nmpc-oc
    assert len(jobs) == 2 * 2 * 4
    C.build_controller(next(j for j in jobs if j["controller"]["label"] == "nmpc-oc+diag")["controller"], DAY, 0)
    for name in ("mc-robustness", "diagnosis-tuning", "actuator-accommodation", "parameter-faults", "mpc-settings"):
        spec, _ = S.load_spec(name)
        assert len(S.expand(spec)) > 0


def test_job_count_is_known_before_expansion_and_bounded(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path, seed=3))
    assert S.count_jobs(spec) == len(S.expand(spec))
    swept = S.spec_from_dict({"name": "big", "scenarios": {"names": ["paper-5.1"]}, "seeds": [0, 1, 2],
                              "controllers": [{"name": "pi-ff", "sweep": {"kp": [0.3, 0.5], "ti_s": [200.0, 250.0]}},
                                              {"name": "pi-ff", "label": "plain"}]})
    assert S.count_jobs(swept) == len(S.expand(swept)) == 3 * (4 + 1)
    with pytest.raises(ValueError, match="100,000,000 jobs, more than the limit of 100,000"):
        S.spec_from_dict({"name": "huge", "scenarios": {"random_days": 100_000_000}, "controllers": [{"name": "pi-ff"}]})


def test_a_second_campaign_in_the_same_folder_is_refused(tmp_path):
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    with open(out / C.LOCK, "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running campaign holds it
        with pytest.raises(ValueError, match="another campaign is running"):
            C.run_campaign(S.spec_from_dict(_spec(tmp_path, seed=6)), out, workers=1)
    assert not (out / C.MANIFEST).exists()


def test_plants_are_an_axis_of_the_cases_and_each_job_runs_on_its_draw(tmp_path):
    spec = S.spec_from_dict(_spec(tmp_path, plants=["nominal", "realistic"], faults={"cases": ["none"]}))
    jobs = S.expand(spec)
    assert len(jobs) == 2 * 2 * 2  # days x plants x controllers
    assert sum("plant" in j for j in jobs) == 4 and all(j["plant"]["name"] == "realistic" for j in jobs if "plant" in j)
    # a spec that names only the nominal plant expands to the jobs of a spec without plants
    assert (S.expand(S.spec_from_dict(_spec(tmp_path, plant="nominal", faults={"cases": ["none"]})))
            == S.expand(S.spec_from_dict(_spec(tmp_path, faults={"cases": ["none"]}))))
    out = tmp_path / "out"
    C.run_campaign(spec, out, workers=1)
    table = C.load_results(out)
    assert set(table["plant"]) == {"nominal", "realistic"} and (table["status"] == "ok").all()
    job = next(j for j in jobs if "plant" in j)
    alone = run_experiment(Scenario.from_dict(job["scenario"]), "pi-ff", seed=job["seed"],
                           plant=PLANT_PRESETS["realistic"])
    row = table[table["job_id"] == job["job_id"]].iloc[0]
    assert row["iae_c_h"] == pytest.approx(alone.metrics["iae_c_h"], rel=1e-12)


@pytest.mark.parametrize("over, message", [
    ({"plants": ["dusty"]}, "unknown plant 'dusty'"),
    ({"plants": []}, "at least one plant"),
    ({"plants": "realistic"}, "plants must be a list"),
    ({"plant": "realistic", "plants": ["nominal"]}, "either plant or plants"),
])
def test_bad_plants_in_a_spec(tmp_path, over, message):
    with pytest.raises(ConfigError, match=message):
        S.spec_from_dict(_spec(tmp_path, **over))
