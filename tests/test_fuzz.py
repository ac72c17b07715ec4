"""The fuzz suite: bad input of every command, file type and option type, as a careful user
and as an attacker would give it. Each case must end in exit code 2 with a one-line message
that names the culprit, no traceback, nothing left behind and nothing that existed changed."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
DAY = ROOT / "datasets" / "acurex-sim" / "day_000.parquet"
CKPT = ROOT / "checkpoints" / "acurex-physics.pt"
FAULTSET = ROOT / "datasets" / "faultset-sim"
CLF = ROOT / "checkpoints" / "classifier-fuzzy.pt"


def _files(tmp: Path) -> dict[str, Path]:
    """The bad files the cases refer to, made fresh in each case's folder."""
    f = {}
    (tmp / "notes.txt").write_text("not data\n")
    f["text_as_mcap"] = tmp / "broken.mcap"
    f["text_as_mcap"].write_text("not an mcap\n")
    f["text_as_pt"] = tmp / "broken.pt"
    f["text_as_pt"].write_bytes(b"\x80\x02not a checkpoint")
    f["text_as_parquet"] = tmp / "broken.parquet"
    f["text_as_parquet"].write_text("no")
    f["truncated_json"] = tmp / "truncated.json"
    f["truncated_json"].write_text('{"name": "x", "date": "2002-07-17", ')
    base = {"name": "s", "description": "", "date": "2002-07-17", "start": "12:00", "end": "12:10",
            "reference": [["12:00", 250.0]]}
    for key, bad in {"ts_word": ("sample_time_s", "fifteen"), "ts_negative": ("sample_time_s", -15.0),
                     "date_garbage": ("date", "yesterday"), "reference_text": ("reference", "hot"),
                     "unknown_key": ("colour", "red"), "tmax_text": ("t_out_max_c", "high"),
                     "weather_text": ("weather", "sunny"), "faults_text": ("faults", "many"),
                     "end_before_start": ("end", "11:00"), "reference_hot": ("reference", [["12:00", 900.0]]),
                     "huge_inlet": ("weather", {"t_in_start_c": 1e300})}.items():
        f[f"scenario_{key}"] = tmp / f"scenario_{key}.json"
        f[f"scenario_{key}"].write_text(json.dumps({**base, bad[0]: bad[1]}))
    f["scenario_fault_late"] = tmp / "fault_late.json"
    f["scenario_fault_late"].write_text(json.dumps({**base, "faults": [
        {"kind": "sensor_offset", "signal": "t_out_c", "offset": 10.0, "start_s": 80000.0, "duration_s": 60.0}]}))
    spec = 'name = "c"\n[scenarios]\nnames = ["paper-5.1"]\n[[controllers]]\nname = "pi-ff"\n'
    for key, text in {"toml_broken": "name = \n[[", "seeds_text": 'seeds = "abc"\n' + spec,
                      "name_escape": spec.replace('"c"', '"../../x"'), "name_absolute": spec.replace('"c"', '"/tmp/x"'),
                      "jobs_huge": spec.replace('names = ["paper-5.1"]', "random_days = 100000000"),
                      "controller_unknown": spec.replace('"pi-ff"', '"magic"'),
                      "option_unknown": spec + 'options = { gain = 1.0 }\n',
                      "option_text": spec + 'options = { kp = "high" }\n',
                      "key_unknown": 'colour = "red"\n' + spec, "batch_text": 'batch_size = "big"\n' + spec,
                      "sampling_unknown": 'sampling = "maybe"\n' + spec,
                      "replicates_negative": "replicates = -2\n" + spec}.items():
        f[key] = tmp / f"{key}.toml"
        f[key].write_text(text)
    frame = pd.read_parquet(DAY)
    for key, change in {"csv_kelvin": ("t_out_c", frame["t_out_c"] + 273.15),
                        "csv_huge": ("t_out_c", frame["t_out_c"].where(frame.index != 5, 1e300)),
                        "csv_minus_million": ("t_in_c", frame["t_in_c"].where(frame.index != 9, -1e6)),
                        "csv_sun_5000": ("irradiance_w_m2", frame["irradiance_w_m2"].where(frame.index != 3, 5000.0))}.items():
        f[key] = tmp / f"{key}.csv"
        frame.assign(**{change[0]: change[1]}).to_csv(f[key], index=False)
    f["csv_nan_rows"] = tmp / "nan_rows.csv"
    frame.assign(t_out_c=frame["t_out_c"].where(frame.index % 50 != 7)).to_csv(f["csv_nan_rows"], index=False)
    f["csv_short"] = tmp / "short.csv"
    frame.iloc[:30].to_csv(f["csv_short"], index=False)
    f["profile_hot"] = tmp / "profile_hot.csv"
    pd.DataFrame({"time_s": [43200.0, 43800.0], "irradiance_w_m2": [900.0, 5000.0]}).to_csv(f["profile_hot"], index=False)
    f["a_dir"] = tmp / "a_dir"
    f["a_dir"].mkdir()
    f["foreign"] = tmp / "foreign"
    f["foreign"].mkdir()
    (f["foreign"] / "mine.txt").write_text("keep")
    return f


R = "run paper-5.1 --controller pi-ff --end 12:05 --no-progress".split()
T = f"train --data {DAY} --inputs flow_cmd_l_s irradiance_w_m2 t_in_c --output t_out_c --iterations 1 --no-progress".split()

#: (argv with {placeholders}, text the message must hold)
CASES = [
    # run: names, options, times, files
    (["run", "no-such-scenario"], "unknown scenario"),
    ([*R, "--controller", "magic"], "unknown controller"),
    ([*R, "--seed", "abc"], "--seed"),
    ([*R, "--seed", "-5"], "--seed"),
    ([*R, "--start", "25:00"], "25:00"),
    ([*R, "--end", "noon"], "noon"),
    ([*R, "--start", "12:30", "--end", "12:00"], "end"),
    ([*R, "--diagnosis", "maybe"], "--diagnosis"),
    ([*R, "--horizon-p", "0", "--controller", "nmpc"], "horizon_p"),
    ([*R, "--horizon-p", "x"], "--horizon-p"),
    ([*R, "--control-m", "20", "--controller", "nmpc"], "control_m"),
    ([*R, "--pww", "-1", "--controller", "nmpc"], "p_ww0"),
    ([*R, "--pww", "nan", "--controller", "nmpc"], "p_ww0"),
    ([*R, "--mu", "2", "--controller", "nmpc"], "mu"),
    ([*R, "--adapted", "mirrors", "--controller", "nmpc"], "--adapted"),
    ([*R, "--checkpoint", "{text_as_pt}", "--controller", "nmpc"], "broken.pt"),
    ([*R, "--checkpoint", "missing.pt", "--controller", "nmpc"], "missing.pt"),
    ([*R, "--profile", "missing.csv"], "missing.csv"),
    ([*R, "--profile", "{notes}"], "notes.txt"),
    ([*R, "--profile", "{profile_hot}"], "irradiance_w_m2"),
    (["run", "{truncated_json}", "--no-progress"], "truncated.json"),
    (["run", "{scenario_ts_word}", "--no-progress"], "sample_time_s"),
    (["run", "{scenario_ts_negative}", "--no-progress"], "sample_time_s"),
    (["run", "{scenario_date_garbage}", "--no-progress"], "date"),
    (["run", "{scenario_reference_text}", "--no-progress"], "reference"),
    (["run", "{scenario_unknown_key}", "--no-progress"], "colour"),
    (["run", "{scenario_tmax_text}", "--no-progress"], "t_out_max_c"),
    (["run", "{scenario_weather_text}", "--no-progress"], "weather"),
    (["run", "{scenario_faults_text}", "--no-progress"], "faults"),
    (["run", "{scenario_end_before_start}", "--no-progress"], "end"),
    (["run", "{scenario_reference_hot}", "--no-progress"], "reference"),
    (["run", "{scenario_huge_inlet}", "--no-progress"], "t_in_start_c"),
    (["run", "{scenario_fault_late}", "--no-progress"], "after the run"),
    (["run", "paper-5.3", "--controller", "oracle", "--no-progress"], "fault-free"),
    ([*R, "--out", "{foreign}"], "mine.txt"),
    ([*R, "--out", "{a_file}"], "is a file"),
    ([*R, "--out", "."], "--out"),
    ([*R, "--out", ".."], "--out"),
    # compare
    (["compare", "paper-5.1", "--controllers", "pi-ff", "magic", "--no-progress"], "magic"),
    (["compare", "nowhere", "--no-progress"], "unknown scenario"),
    (["compare", "paper-5.1", "--seed", "x"], "--seed"),
    # log
    (["log", "missing.mcap"], "missing.mcap"),
    (["log", "{text_as_mcap}"], "broken.mcap"),
    (["log", "{a_dir}"], "a_dir"),
    # plant steady-state
    (["plant", "steady-state", "--irradiance", "nan", "--t-in", "185", "--t-amb", "25", "--t-out", "260"], "--irradiance"),
    (["plant", "steady-state", "--irradiance", "-5", "--t-in", "185", "--t-amb", "25", "--t-out", "260"], "--irradiance"),
    (["plant", "steady-state", "--irradiance", "5000", "--t-in", "185", "--t-amb", "25", "--t-out", "260"], "--irradiance"),
    (["plant", "steady-state", "--irradiance", "900", "--t-in", "1e300", "--t-amb", "25", "--t-out", "260"], "--t-in"),
    (["plant", "steady-state", "--irradiance", "900", "--t-in", "185", "--t-amb", "25", "--flow-l-s", "0.01"], "--flow-l-s"),
    (["plant", "steady-state", "--irradiance", "900", "--t-in", "185", "--t-amb", "25", "--flow-l-s", "1e300"], "--flow-l-s"),
    (["plant", "steady-state", "--irradiance", "900", "--t-in", "185", "--t-amb", "25", "--flow-l-s", "40"], "--flow-l-s"),
    (["plant", "steady-state", "--irradiance", "900", "--t-in", "185", "--t-amb", "25", "--t-out", "150"], "t_out_c"),
    (["plant", "steady-state", "--irradiance", "900", "--t-in", "185", "--t-amb", "25", "--t-out", "1e6"], "--t-out"),
    (["plant", "steady-state", "--irradiance", "x", "--t-in", "185", "--t-amb", "25", "--t-out", "260"], "--irradiance"),
    # make-dataset
    (["make-dataset", "--days", "0", "--out", "{new}", "--no-progress"], "--days"),
    (["make-dataset", "--days", "x", "--out", "{new}"], "--days"),
    (["make-dataset", "--days", "1", "--batch-size", "0", "--out", "{new}", "--no-progress"], "batch_size"),
    (["make-dataset", "--days", "1", "--seed", "-1", "--out", "{new}", "--no-progress"], "--seed"),
    (["make-dataset", "--days", "1", "--out", "{foreign}", "--no-progress"], "mine.txt"),
    # train
    ([*T, "--out", "{new}.pt", "--iterations", "0"], "iterations"),
    ([*T, "--out", "{new}.pt", "--window", "0"], "window"),
    ([*T, "--out", "{new}.pt", "--lr", "-1"], "lr"),
    ([*T, "--out", "{new}.pt", "--ts", "0"], "ts"),
    ([*T, "--out", "{new}.pt", "--states", "0"], "n_states"),
    ([*T, "--out", "{new}.pt", "--bound", "loose"], "--bound"),
    ([*T, "--out", "{new}.pt", "--where", "focus >"], "focus >"),
    ([*T, "--out", "{new}.pt", "--where", "flow_cmd_l_s"], "--where"),
    ([*T, "--out", "{new}.pt", "--inputs", "x=nosuch*2"], "nosuch"),
    ([*T, "--out", "{new}.pt", "--output", "2x=t_out_c"], "NAME=EXPRESSION"),
    ([*T, "--out", "{new}.pt", "--time-col", "clock"], "clock"),
    ([*T, "--out", "{ckpt_copy}"], "--overwrite"),
    ([*T, "--out", "{a_dir}"], "is a folder"),
    (["train", "--data", "{csv_kelvin}", "--inputs", "flow_cmd_l_s", "--output", "t_out_c", "--out", "{new}.pt",
      "--no-progress"], "t_out_c"),
    (["train", "--data", "{csv_huge}", "--inputs", "flow_cmd_l_s", "--output", "t_out_c", "--out", "{new}.pt",
      "--no-progress"], "t_out_c"),
    (["train", "--data", "{csv_minus_million}", "--inputs", "flow_cmd_l_s", "t_in_c", "--output", "t_out_c", "--out",
      "{new}.pt", "--no-progress"], "t_in_c"),
    (["train", "--data", "{csv_sun_5000}", "--inputs", "flow_cmd_l_s", "irradiance_w_m2", "--output", "t_out_c",
      "--out", "{new}.pt", "--no-progress"], "irradiance_w_m2"),
    (["train", "--data", "{csv_nan_rows}", "--inputs", "flow_cmd_l_s", "--output", "t_out_c", "--out", "{new}.pt",
      "--on-nonfinite", "error", "--no-progress"], "non-finite"),
    (["train", "--data", "{csv_short}", "--inputs", "flow_cmd_l_s", "--output", "t_out_c", "--out", "{new}.pt",
      "--no-progress"], "too little data"),
    (["train", "--data", "{text_as_parquet}", "--inputs", "q", "--output", "y", "--out", "{new}.pt"], "broken.parquet"),
    # evaluate / adapt
    (["evaluate", "--checkpoint", "{text_as_pt}", "--data", str(DAY)], "broken.pt"),
    (["evaluate", "--checkpoint", str(CKPT), "--data", "missing.csv"], "missing.csv"),
    (["evaluate", "--checkpoint", str(CKPT), "--data", "{csv_short}"], "too little data"),
    (["adapt", "--checkpoint", str(CKPT), "--data", str(DAY), "--horizon", "0", "--no-progress"], "horizon"),
    (["adapt", "--checkpoint", str(CKPT), "--data", str(DAY), "--horizon", "100000", "--no-progress"], "horizon"),
    (["adapt", "--checkpoint", str(CKPT), "--data", str(DAY), "--pww", "-1", "--no-progress"], "p_ww0"),
    (["adapt", "--checkpoint", str(CKPT), "--data", str(DAY), "--preset", "paper-9", "--no-progress"], "--preset"),
    (["adapt", "--checkpoint", str(CKPT), "--data", str(DAY), "--out", "{foreign}", "--no-progress"], "mine.txt"),
    # fault sets and classifiers
    (["make-faultset", "--n", "0", "--out", "{new}", "--no-progress"], "n must be"),
    (["make-faultset", "--n", "2", "--workers", "0", "--out", "{new}", "--no-progress"], "workers"),
    (["make-faultset", "--n", "2", "--seed", "-3", "--out", "{new}", "--no-progress"], "--seed"),
    (["train-classifier", "--data", "{a_dir}", "--kind", "neural", "--out", "{new}.pt", "--no-progress"], "no fault set"),
    (["train-classifier", "--data", str(FAULTSET), "--kind", "magic", "--out", "{new}.pt"], "--kind"),
    (["train-classifier", "--data", str(FAULTSET), "--kind", "neural", "--epochs", "0", "--out", "{new}.pt",
      "--no-progress"], "epochs"),
    (["eval-classifier", "--checkpoint", "{text_as_pt}", "--data", str(FAULTSET)], "broken.pt"),
    (["eval-classifier", "--checkpoint", str(CLF), "--data", "{a_dir}"], "no fault set"),
    # campaigns
    (["campaign", "no-such-spec", "--no-progress"], "no-such-spec"),
    (["campaign", "{toml_broken}", "--no-progress"], "toml_broken.toml"),
    (["campaign", "{seeds_text}", "--no-progress"], "seeds"),
    (["campaign", "{name_escape}", "--no-progress"], "campaign name"),
    (["campaign", "{name_absolute}", "--no-progress"], "campaign name"),
    (["campaign", "{jobs_huge}", "--no-progress"], "100,000"),
    (["campaign", "{controller_unknown}", "--no-progress"], "magic"),
    (["campaign", "{option_unknown}", "--out", "{new}", "--no-progress"], "gain"),
    (["campaign", "{option_text}", "--out", "{new}", "--no-progress"], "kp"),
    (["campaign", "{key_unknown}", "--no-progress"], "colour"),
    (["campaign", "{batch_text}", "--no-progress"], "batch_size"),
    (["campaign", "{sampling_unknown}", "--no-progress"], "sampling"),
    (["campaign", "{replicates_negative}", "--no-progress"], "replicates"),
    (["campaign", "mc-robustness", "--workers", "0", "--out", "{new}", "--no-progress"], "workers"),
    (["campaign", "mc-robustness", "--out", "{foreign}", "--no-progress"], "mine.txt"),
    (["campaign-report", "{a_dir}"], "not a campaign directory"),
]


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("argv, culprit", CASES, ids=[" ".join(a)[:70] for a, _ in CASES])
def test_bad_input_is_named_and_harmless(argv, culprit, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    files = _files(tmp_path)
    (tmp_path / "ckpt_copy.pt").write_bytes(CKPT.read_bytes())
    (tmp_path / "a_file").write_text("x")
    names = {**{k: str(v) for k, v in files.items()}, "notes": str(tmp_path / "notes.txt"), "new": str(tmp_path / "new"),
             "ckpt_copy": str(tmp_path / "ckpt_copy.pt"), "a_file": str(tmp_path / "a_file")}
    args = [a.format(**names) for a in argv]
    before = _snapshot(tmp_path)
    with pytest.raises(SystemExit) as exited:
        raise SystemExit(main(args))
    out, err = capsys.readouterr()
    assert exited.value.code == 2, err
    lines = err.strip().splitlines()
    message = lines[-1]
    # one line of message; before it only argparse's usage of the command
    assert "Traceback" not in err and message.startswith("workbench") and "error:" in message, err
    assert all(line.startswith(("usage:", " ")) for line in lines[:-1]), err
    assert culprit.format(**names) in message, err
    after = _snapshot(tmp_path)
    assert after == before  # nothing left behind, nothing changed
    assert not (tmp_path / "new").exists() and not (tmp_path / "new.pt").exists() and not (tmp_path / "runs").exists()


def test_a_damaged_job_result_is_named(tmp_path, capsys):
    from workbench.experiments import campaign as C
    from workbench.experiments.campaign_spec import expand, spec_from_dict
    from workbench.io.manifest import write_manifest

    out = tmp_path / "c"
    spec = spec_from_dict({"name": "c", "scenarios": {"names": ["paper-5.1"]}, "controllers": [{"name": "pi-ff"}],
                           "keep_signals": False})
    write_manifest(out, "workbench-campaign", {"name": "c", "job_ids": [j["job_id"] for j in expand(spec)]},
                   name=C.MANIFEST)
    job = out / "jobs" / expand(spec)[0]["job_id"]
    job.mkdir(parents=True)
    (job / C.JOB_RESULT).write_text('{"status": "ok", "job": ')
    assert main(["campaign-report", str(out)]) == 2
    err = capsys.readouterr().err
    assert "damaged job result" in err and "Traceback" not in err


def test_a_training_window_longer_than_the_data_is_refused(tmp_path, capsys):
    code = main(["train", "--data", str(DAY), "--inputs", "flow_cmd_l_s", "--output", "t_out_c", "--window", "100000",
                 "--out", str(tmp_path / "m.pt"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "window of 100000 samples is longer than the data" in err
    assert not (tmp_path / "m.pt").exists()
