"""Smoke tests of every command, as a user calls them (in-process, short scenarios)."""

import json
from pathlib import Path

import pandas as pd
import pytest

from workbench.cli import main
from workbench.io.strict_json import loads_strict
from workbench.model.checkpoint import load_checkpoint


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    """Run a command in-process; its ``--json`` output must be strict JSON (no NaN/Infinity)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    if "--json" in argv and code == 0:
        loads_strict(out)
    return code, out, err


def assert_figures(directory: Path, *names: str) -> None:
    """Each figure NAME exists as a valid SVG (XML with an <svg> root) and a 200-dpi PNG."""
    import xml.etree.ElementTree as ET

    from PIL import Image

    for name in names:
        root = ET.parse(directory / f"{name}.svg").getroot()
        assert root.tag.endswith("svg"), name
        png = directory / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        with Image.open(png) as image:
            image.verify()
            assert image.info["dpi"] == pytest.approx((200, 200), abs=0.5), name


@pytest.fixture(autouse=True)
def every_json_file_written_is_strict(tmp_path):
    """After each test, every .json file the commands wrote parses with a strict parser."""
    yield
    for path in tmp_path.rglob("*.json"):
        loads_strict(path.read_text())


def test_help_on_every_command(capsys):
    for argv in ([], ["scenarios"], ["run"], ["log"], ["plant"], ["plant", "steady-state"], ["make-dataset"], ["train"], ["evaluate"], ["adapt"], ["compare"], ["make-faultset"], ["train-classifier"], ["eval-classifier"], ["campaign"], ["campaign-report"]):
        with pytest.raises(SystemExit) as exc:
            main([*argv, "--help"])
        assert exc.value.code == 0
        assert "usage:" in capsys.readouterr().out


def test_scenarios_json(capsys):
    code, out, _ = run_cli(capsys, "scenarios", "--json")
    assert code == 0 and {"paper-5.1", "paper-5.2", "paper-5.3"} <= {s["name"] for s in json.loads(out)}


def test_run_then_log(capsys, tmp_path):
    out_dir = tmp_path / "run"
    code, out, _ = run_cli(capsys, "run", "paper-5.3", "--controller", "pi-ff", "--start", "13:00", "--end", "13:20",
                           "--out", str(out_dir), "--seed", "4", "--json", "--no-progress")
    assert code == 0
    report = json.loads(out)
    assert report["metrics"]["n_samples"] == 80
    assert sorted(p.name for p in out_dir.iterdir()) == [".workbench-output.json", "config.json", "figure.png",
                                                        "figure.svg", "log.mcap", "metrics.json", "signals.parquet"]
    assert_figures(out_dir, "figure")
    assert json.loads((out_dir / "metrics.json").read_text())["n_samples"] == 80
    signals = pd.read_parquet(out_dir / "signals.parquet")
    assert "loop_disconnection" in set(signals["faults"])
    csv = tmp_path / "log.csv"
    code, out, _ = run_cli(capsys, "log", str(out_dir / "log.mcap"), "--csv", str(csv), "--json")
    assert code == 0 and json.loads(out)["samples"] == 80
    table = pd.read_csv(csv)
    assert len(table) == 80 and table["t_out_c"].to_numpy() == pytest.approx(signals["t_out_c"].to_numpy())


def test_steady_state_both_ways(capsys, lumped_calibration_point):
    code, out, _ = run_cli(capsys, "plant", "steady-state", "--irradiance", "920", "--t-in", "185", "--t-amb", "25",
                           "--t-out", "260", "--json")
    q = json.loads(out)["flow_total_l_s"]
    # the optical efficiency is calibrated to this point (to its four digits)
    assert code == 0 and q == pytest.approx(lumped_calibration_point["flow_total_l_s"], rel=1e-3)
    code, out, _ = run_cli(capsys, "plant", "steady-state", "--irradiance", "920", "--t-in", "185", "--t-amb", "25",
                           "--flow-l-s", str(q), "--json")
    assert code == 0 and json.loads(out)["t_out_c"] == pytest.approx(260.0, abs=1e-6)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "no-such-scenario"], "unknown scenario"),
        (["run", "paper-5.1", "--controller", "magic", "--no-progress"], "unknown controller"),
        (["plant", "steady-state", "--irradiance", "nan", "--t-in", "185", "--t-amb", "25", "--t-out", "260"], "--irradiance"),
        (["plant", "steady-state", "--irradiance", "900", "--t-in", "185", "--t-amb", "25", "--flow-l-s", "-3"], "--flow-l-s"),
        (["log", "missing.mcap"], "no such log"),
        (["train", "--data", "d.csv", "--inputs", "flow", "t_in_c", "--output", "t_out_c", "--level-shift", "-50",
          "--level-input", "t_amb_c", "--out", "m.pt"], "--level-input ['t_amb_c'] not among the --inputs"),
        (["train", "--data", "d.csv", "--inputs", "flow", "t_in_c", "--output", "t_out_c", "--level-shift", "-50",
          "--out", "m.pt"], "needs level_inputs"),
        (["train", "--data", "d.csv", "--inputs", "flow", "--output", "t_out_c", "--linear-warmup", "-5",
          "--out", "m.pt"], "linear_warmup must be an integer >= 0, got -5"),
        (["train", "--data", "d.csv", "--inputs", "flow", "--output", "t_out_c", "--linear-warmup", "5",
          "--nonlinear-lr", "0", "--out", "m.pt"], "nonlinear_lr must be positive or None, got 0.0"),
        (["train", "--data", "d.csv", "--inputs", "flow", "--output", "t_out_c", "--nonlinear-lr", "1e-3",
          "--out", "m.pt"], "nonlinear_lr needs linear_warmup > 0"),
        (["train", "--data", "d.csv", "--inputs", "flow", "t_in_c", "--output", "t_out_c", "--volume-step", "flow_l_s",
          "--out", "m.pt"], "--volume-step 'flow_l_s' not among the --inputs names ['flow', 't_in_c']"),
        (["adapt", "--checkpoint", "c.pt", "--data", "d.csv", "--settle", "-3"],
         "settle_samples must be an integer >= 0, got -3"),
        (["run", "paper-5.3", "--controller", "oracle", "--no-progress"], "needs a fault-free scenario"),
        (["run", "paper-5.1", "--plant", "dusty", "--no-progress"], "unknown plant 'dusty'"),
        (["run", "paper-5.1", "--controller", "oracle", "--plant", "realistic", "--no-progress"], "nominal plant only"),
        (["make-faultset", "--n", "2", "--plant", "nope.json", "--out", "fs"], "unknown plant 'nope.json'"),
        (["make-faultset", "--n", "2", "--onset-from-min", "nan", "--out", "fs"], "--onset-from-min"),
        (["plant", "show", "dusty"], "unknown plant 'dusty'"),
    ],
)
def test_bad_input_exit_code_and_message(capsys, tmp_path, argv, message):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and message in err and out == ""


def test_run_does_not_leave_half_written_directory(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,t_in_c\n1,2\n0,3\n")
    code, _, err = run_cli(capsys, "run", "paper-5.1", "--profile", str(bad), "--out", str(tmp_path / "r"), "--no-progress")
    assert code == 2 and "must increase" in err and not (tmp_path / "r").exists()


def test_make_dataset_train_evaluate(capsys, tmp_path):
    ds = tmp_path / "ds"
    code, out, _ = run_cli(capsys, "make-dataset", "--days", "1", "--seed", "5", "--out", str(ds), "--json", "--no-progress")
    assert code == 0
    report = json.loads(out)
    manifest = json.loads((ds / "manifest.json").read_text())
    assert manifest["seed"] == 5 and manifest["content_hash"] == report["content_hash"]
    assert {"day_000.mcap", "day_000.parquet"} <= set(manifest["files"])
    ckpt = tmp_path / "m.pt"
    code, out, _ = run_cli(capsys, "train", "--data", str(ds / "day_000.parquet"), "--inputs", "flow_cmd_l_s",
                           "irradiance_w_m2", "t_in_c", "--output", "t_out_c", "--iterations", "20", "--linear-warmup", "10",
                           "--nonlinear-lr", "0.005", "--out", str(ckpt), "--json", "--no-progress")
    assert code == 0 and ckpt.exists()
    train_info = load_checkpoint(ckpt).info["train"]
    assert train_info["config"]["linear_warmup"] == 10 and train_info["config"]["nonlinear_lr"] == 0.005
    assert train_info["history"][0]["iteration"] == 0  # the linear model's validation
    trained = json.loads(out)
    assert trained["n_weights"] == 2 * 2 + 2 * 3 + 2 + 4 + 4
    code, out, _ = run_cli(capsys, "evaluate", "--checkpoint", str(ckpt), "--data", str(ds / "day_000.mcap"),
                           "--out", str(tmp_path / "ev"), "--json")
    assert code == 0
    ev = json.loads(out)
    assert ev["unit"] == "°C" and ev["n_samples"] > 1000 and ev["horizon_rmse"] > 0
    assert_figures(tmp_path / "ev", "figure")
    predictions = pd.read_parquet(tmp_path / "ev" / "predictions.parquet")
    assert {"time_s", "y", "free_run", "pred_h"} <= set(predictions.columns)
    # the MCAP log and the table of the same day give the same free-run error
    assert ev["free_run_rmse"] == pytest.approx(trained["train_free_run_rmse"], rel=1e-6)
    # a volume-step model: its checkpoint and report hold the fitted step scale
    code, out, _ = run_cli(capsys, "train", "--data", str(ds / "day_000.parquet"), "--inputs", "irradiance_w_m2",
                           "flow_cmd_l_s", "--output", "t_out_c", "--iterations", "5", "--volume-step", "flow_cmd_l_s",
                           "--out", str(tmp_path / "v.pt"), "--json", "--no-progress")
    assert code == 0
    config = load_checkpoint(tmp_path / "v.pt").model.config
    assert config.volume_input == 1 and list(config.volume_scale) == json.loads(out)["model"]["volume_scale"]
    assert 0 < config.volume_scale[0] < 1 and config.volume_scale != (0.0, 1.0)


def test_train_and_evaluate_bad_input(capsys, tmp_path):
    csv = tmp_path / "d.csv"
    csv.write_text("time_s,a,b\n0,1,2\n15,1,2\n")
    code, _, err = run_cli(capsys, "train", "--data", str(csv), "--inputs", "a", "--output", "zz", "--out", str(tmp_path / "m.pt"))
    assert code == 2 and "missing column 'zz'" in err and not (tmp_path / "m.pt").exists()
    code, _, err = run_cli(capsys, "train", "--data", str(csv), "--inputs", "a", "--output", "b", "--out", str(tmp_path / "m.pt"))
    assert code == 2 and "too little data" in err
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"nope")
    code, _, err = run_cli(capsys, "evaluate", "--checkpoint", str(bad), "--data", str(csv))
    assert code == 2 and "not a readable checkpoint" in err


def test_adapt_replays_and_writes_outputs(capsys, tmp_path):
    root = Path(__file__).resolve().parents[1]
    data = root / "datasets" / "acurex-sim" / "day_005.parquet"
    short = tmp_path / "short.parquet"
    pd.read_parquet(data).iloc[:200].to_parquet(short)
    out = tmp_path / "adapt"
    code, stdout, _ = run_cli(capsys, "adapt", "--checkpoint", str(root / "checkpoints" / "acurex-paper.pt"), "--data",
                              str(short), "--preset", "paper-5.2", "--pww", "1e-4", "--horizon", "5", "--out", str(out),
                              "--json", "--no-progress")
    assert code == 0
    report = json.loads(stdout)
    assert report["config"]["mu"] == 0.9987 and report["config"]["p_ww0"] == 1e-4
    assert report["config"]["settle_samples"] == 20  # the unscored warm-up
    for mode in ("adapted", "frozen"):
        assert report[mode]["one_step_rmse"] > 0 and report[mode]["n_horizon_samples"] == 199 - 20 - 5 + 1
    assert sorted(p.name for p in out.iterdir()) == [".workbench-output.json", "figure.png", "figure.svg", "log.mcap",
                                                   "metrics.json", "replay.parquet"]
    assert_figures(out, "figure")
    code, _, err = run_cli(capsys, "adapt", "--checkpoint", str(root / "checkpoints" / "acurex-paper.pt"), "--data",
                           str(short), "--horizon", "0")
    assert code == 2 and "horizon" in err


def test_adapt_estimates_the_optical_factor_of_a_model_with_sun_inputs(capsys, tmp_path):
    root = Path(__file__).resolve().parents[1]
    short = tmp_path / "short.parquet"
    pd.read_parquet(root / "datasets" / "acurex-sim" / "day_005.parquet").iloc[:200].to_parquet(short)
    code, stdout, _ = run_cli(capsys, "adapt", "--checkpoint", str(root / "checkpoints" / "acurex-physics-volume.pt"),
                              "--data", str(short), "--adapted", "optics", "--pww", "1e-3", "--horizon", "5", "--json",
                              "--no-progress")
    report = json.loads(stdout)
    assert code == 0 and report["config"]["adapted"] == "optics" and report["config"]["p_ww0"] == 1e-3
    assert report["weight_projections"] == 0  # no weight moves
    assert report["adapted"]["horizon_rmse"] != report["frozen"]["horizon_rmse"]
    code, _, err = run_cli(capsys, "adapt", "--checkpoint", str(root / "checkpoints" / "acurex-paper.pt"), "--data",
                           str(short), "--adapted", "optics")
    assert code == 2 and "irradiance-proportional inputs" in err  # the paper's model sees the flow only


def test_compare_writes_table(capsys, tmp_path):
    short = tmp_path / "short.json"
    from workbench.sim.scenarios import SCENARIOS

    data = SCENARIOS["paper-5.2"].to_dict() | {"start": "12:00", "end": "12:15", "name": "short"}
    short.write_text(json.dumps(data))
    code, out, _ = run_cli(capsys, "compare", str(short), "--controllers", "pi-ff", "nmpc-fixed", "--out",
                           str(tmp_path / "cmp"), "--json", "--no-progress")
    assert code == 0
    rows = json.loads(out)["controllers"]
    assert [r["controller"] for r in rows] == ["pi-ff", "nmpc-fixed"]
    assert rows[1]["flagged_solves"] == 0 and rows[1]["solve_ms_median"] > 0
    table = (tmp_path / "cmp" / "comparison.md").read_text()
    assert "| nmpc-fixed |" in table and "iae_at_flow_limit_c_h" in table
    assert (tmp_path / "cmp" / "nmpc-fixed" / "log.mcap").exists()
    assert_figures(tmp_path / "cmp", "comparison", "comparison-metrics")
    assert_figures(tmp_path / "cmp" / "nmpc-fixed", "figure")
    # with --mpc paper the neural MPC is labelled with its preset; pi-ff has none
    code, out, _ = run_cli(capsys, "compare", str(short), "--controllers", "pi-ff", "nmpc-fixed", "--mpc", "paper",
                           "--out", str(tmp_path / "cmp-paper"), "--json", "--no-progress")
    assert code == 0
    assert [r["controller"] for r in json.loads(out)["controllers"]] == ["pi-ff", "nmpc-fixed+paper"]
    assert (tmp_path / "cmp-paper" / "nmpc-fixed-paper" / "log.mcap").exists()


def test_run_oracle_bound(capsys, tmp_path):
    """The performance bound runs like a controller and keeps its name in the report."""
    code, out, _ = run_cli(capsys, "run", "paper-5.2", "--controller", "oracle-no-forecast", "--end", "12:02",
                           "--out", str(tmp_path / "o"), "--json", "--no-progress")
    assert code == 0
    report = json.loads(out)
    assert report["controller"] == "oracle-no-forecast" and report["metrics"]["n_samples"] == 8
    signals = pd.read_parquet(tmp_path / "o" / "signals.parquet")
    assert signals["ctrl_oracle_twin_t_out_c"].to_numpy() == pytest.approx(signals["t_out_true_c"].to_numpy(), abs=1e-9)


def test_faultset_classifier_commands(capsys, tmp_path, monkeypatch):
    fs = tmp_path / "fs"
    code, out, _ = run_cli(capsys, "make-faultset", "--n", "3", "--seed", "4", "--out", str(fs), "--json", "--no-progress")
    assert code == 0 and (fs / "faultset.parquet").exists() and json.loads(out)["n"] == 3
    clf = tmp_path / "clf.pt"
    code, out, _ = run_cli(capsys, "train-classifier", "--data", str(fs), "--kind", "fuzzy", "--epochs", "2", "--out",
                           str(clf), "--json", "--no-progress")
    assert code == 0 and json.loads(out)["rules"]
    code, out, _ = run_cli(capsys, "make-faultset", "--n", "2", "--seed", "5", "--out", str(tmp_path / "fs2"), "--json",
                           "--no-progress")
    code, out, _ = run_cli(capsys, "train-classifier", "--data", str(fs), str(tmp_path / "fs2"), "--kind", "neural",
                           "--epochs", "1", "--out", str(tmp_path / "pooled.pt"), "--json", "--no-progress")
    assert code == 0 and json.loads(out)["samples"] == 5 * 360
    rec = tmp_path / "recurrent.pt"
    code, out, _ = run_cli(capsys, "train-classifier", "--data", str(fs), str(tmp_path / "fs2"), "--kind", "recurrent",
                           "--epochs", "1", "--hidden", "8", "--lr-schedule", "cosine", "--out", str(rec), "--json",
                           "--no-progress")
    assert code == 0 and json.loads(out)["samples"] == 5 * 360
    from workbench.diagnosis.classifiers import load_classifier

    stored = load_classifier(rec)
    assert (stored.config.hidden, stored.config.lr_schedule, stored.info["lr_final"]) == (8, "cosine", 0.0)
    ens = tmp_path / "ensemble.pt"
    code, out, _ = run_cli(capsys, "train-classifier", "--data", str(fs), "--kind", "recurrent", "--epochs", "1",
                           "--hidden", "4", "--members", "2", "--workers", "2", "--out", str(ens), "--json", "--no-progress")
    assert code == 0 and load_classifier(ens).config.members == 2
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(ens), "--data", str(fs), "--out",
                           str(tmp_path / "ev-ens"), "--json")
    assert code == 0 and 0 <= json.loads(out)["macro_f1"] <= 1
    for flag, value in (("--members", "0"), ("--workers", "0")):
        code, _, err = run_cli(capsys, "train-classifier", "--data", str(fs), "--kind", "neural", flag, value,
                               "--out", str(tmp_path / "bad.pt"))
        assert code == 2 and flag.strip("-") in err and not (tmp_path / "bad.pt").exists()
    code, _, err = run_cli(capsys, "train-classifier", "--data", str(fs), "--kind", "neural", "--hidden", "0",
                           "--out", str(tmp_path / "bad.pt"))
    assert code == 2 and "hidden" in err and not (tmp_path / "bad.pt").exists()
    data_files = sorted(p.name for p in fs.iterdir())
    monkeypatch.chdir(tmp_path)  # the default output folder is runs/eval-classifier-NAME, never the data's
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(rec), "--data", str(fs), "--json")
    assert code == 0 and 0 <= json.loads(out)["macro_f1"] <= 1
    assert sorted(p.name for p in fs.iterdir()) == data_files
    assert_figures(tmp_path / "runs" / "eval-classifier-recurrent", "confusion")
    png = tmp_path / "ev"
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(png), "--json")
    report = json.loads(out)
    assert code == 0 and 0 <= report["accuracy"] <= 1 and "macro_f1" in report
    assert_figures(png, "confusion")
    assert json.loads((png / "metrics.json").read_text())["macro_f1"] == report["macro_f1"]
    lo, hi = report["macro_f1_ci95"]
    assert 0 <= lo <= hi <= 1
    code, _, err = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(fs))
    assert code == 2 and "make-faultset" in err  # another command's output is not replaced unasked
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(png))
    assert code == 0 and "macro_f1_ci95 (cases resampled)" in out
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(png),
                           "--baseline", str(rec), "--json", "--overwrite")
    base = json.loads(out)["baseline"]
    lo, hi = base["macro_f1_difference_ci95"]
    assert code == 0 and base["macro_f1_difference"] == pytest.approx(report["macro_f1"] - base["macro_f1"])
    assert lo <= hi
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(png),
                           "--baseline", str(clf), "--overwrite")
    assert code == 0 and "difference +0.0000 (95 % interval +0.0000 to +0.0000" in out
    from workbench.diagnosis.classifiers import save_classifier

    alien = load_classifier(clf)
    alien.features[0] = "no_such_feature"
    save_classifier(alien, tmp_path / "alien.pt")
    code, _, err = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(png),
                           "--baseline", str(tmp_path / "alien.pt"), "--overwrite")
    assert code == 2 and "no_such_feature" in err
    code, _, err = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(tmp_path / "nothing"))
    assert code == 2 and "no fault set" in err
    assert report["valve_states"] is True  # a new set records them; off decides from the residuals alone
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(fs), "--out", str(png),
                           "--valve-states", "off", "--json", "--overwrite")
    assert code == 0 and json.loads(out)["valve_states"] is False
    old = tmp_path / "old-set"
    old.mkdir()
    pd.read_parquet(fs / "faultset.parquet").drop(columns="loops_open").to_parquet(old / "faultset.parquet")
    code, out, _ = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(old), "--out",
                           str(tmp_path / "ev-old"), "--json")
    assert code == 0 and json.loads(out)["valve_states"] is False
    code, _, err = run_cli(capsys, "eval-classifier", "--checkpoint", str(clf), "--data", str(old), "--out",
                           str(tmp_path / "ev-old2"), "--valve-states", "on")
    assert code == 2 and "valve states" in err and not (tmp_path / "ev-old2").exists()


def test_a_reader_that_closes_stdout_early_gets_no_traceback(tmp_path):
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "workbench", "scenarios", "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path)
    proc.stdout.close()  # as `| head -0` would
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err


def test_the_program_exits_with_the_commands_code_and_its_whole_output(tmp_path):
    """``python -m workbench`` (the console script's entry point too) exits with the
    command's code (0, 2 for a usage error, 0 for --help) and leaves none of its output
    behind, the interpreter's last collection skipped or not."""
    import subprocess
    import sys
    import tomllib

    def program(*args):
        return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True, text=True, cwd=tmp_path,
                              timeout=120)

    listed = program("scenarios", "--json")
    assert listed.returncode == 0 and "paper-5.3" in [s["name"] for s in json.loads(listed.stdout)]
    wrong = program("plant", "show", "no-such-plant")
    assert wrong.returncode == 2 and "unknown plant 'no-such-plant'" in wrong.stderr and not wrong.stdout
    helped = program("--help")
    assert helped.returncode == 0 and "COMMAND" in helped.stdout
    scripts = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"workbench": "workbench.cli:console_main"}


def test_config_records_the_controller_that_ran_and_its_settings(capsys, tmp_path):
    """paper-5.3's default controller is pi-ff; the record names nmpc-oc, its settings
    (the --pww given) and, with diagnosis, the supervisor around it."""
    out_dir = tmp_path / "run"
    code, _, _ = run_cli(capsys, "run", "paper-5.3", "--controller", "nmpc-oc", "--pww", "2e-5", "--diagnosis", "on",
                         "--start", "13:00", "--end", "13:05", "--out", str(out_dir), "--no-progress")
    assert code == 0
    config = json.loads((out_dir / "config.json").read_text())
    assert "controller" not in config["scenario"]
    ran = config["controller"]
    assert ran["name"] == "nmpc-oc+diag" and ran["class"] == "Supervisor"
    assert ran["inner"]["name"] == "nmpc-oc" and ran["inner"]["class"] == "NeuralMPC"
    assert ran["inner"]["config"]["offset"] is True and ran["inner"]["config"]["filter"]["p_ww0"] == 2e-5
    assert ran["inner"]["model"]["inputs"]
    assert ran["inner"]["config"]["filter"]["adapted"] == "all"  # nmpc-oc adapts the weights
    code, _, _ = run_cli(capsys, "run", "paper-5.3", "--controller", "nmpc", "--adapted", "input-output",
                         "--start", "13:00", "--end", "13:05", "--out", str(tmp_path / "run2"), "--no-progress")
    filt = json.loads((tmp_path / "run2" / "config.json").read_text())["controller"]["config"]["filter"]
    assert code == 0 and filt["adapted"] == "input-output" and filt["p_ww0"] == 1e-6  # the weights' Pww(0)


@pytest.mark.parametrize("checkpoint", ["acurex-physics-volume.pt", "acurex-disturbances.pt"])
def test_adapt_with_its_defaults_improves_on_the_frozen_model_on_the_shipped_data(capsys, checkpoint):
    """`workbench adapt` as a user first runs it (no settings): the adapted model predicts the
    held-out simulated day 150 s ahead better than the same model frozen."""
    root = Path(__file__).resolve().parents[1]
    code, out, _ = run_cli(capsys, "adapt", "--checkpoint", str(root / "checkpoints" / checkpoint), "--data",
                           str(root / "datasets" / "acurex-sim" / "day_005.parquet"), "--json", "--no-progress")
    report = json.loads(out)
    assert code == 0 and report["preset"] == "replay"
    assert report["adapted"]["horizon_rmse"] < report["frozen"]["horizon_rmse"]


def test_campaign_list_names_every_shipped_spec(capsys):
    from workbench.resources import builtin_campaigns

    code, out, _ = run_cli(capsys, "campaign", "--list", "--json")
    rows = json.loads(out)
    assert code == 0 and [r["name"] for r in rows] == sorted(builtin_campaigns())
    assert all(r["jobs"] > 0 and r["description"] for r in rows)
    code, _, err = run_cli(capsys, "campaign")
    assert code == 2 and "--list" in err


def test_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "Adam iterations at most (default: 1000)" in text and "(default: time_s)" in text
    with pytest.raises(SystemExit):
        main(["adapt", "--help"])
    assert "(default: replay)" in " ".join(capsys.readouterr().out.split())


def test_progress_bars_show_an_eta_on_a_terminal_and_nothing_elsewhere(monkeypatch):
    import io

    from workbench.cli.common import progress_bar

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    for stream, expect_bar in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr("sys.stderr", stream)
        with progress_bar(True, "replay", "sample") as progress:
            assert (progress is not None) is expect_bar
            if progress:
                progress(5, 20)
        assert ("<" in stream.getvalue() and "5/20" in stream.getvalue()) is expect_bar  # "elapsed<remaining"
    with progress_bar(False, "replay", "sample") as progress:  # --no-progress
        assert progress is None


@pytest.mark.parametrize("parameters, message", [
    ({"optical_efficiency_factor": -0.2}, "'optical_efficiency_factor': -0.2 is outside its physical range"),
    ({"heat_loss_factor": {"normal": [1.0, -1.0]}}, "'heat_loss_factor': the standard deviation must be >= 0"),
    ({"mirror_factor": 1.0}, "unknown plant parameter 'mirror_factor'"),
    ({"flow_meter_gain": {"uniform": [1.0]}}, "'flow_meter_gain': uniform needs two numbers"),
])
def test_a_bad_plant_file_is_refused_before_anything_is_written(capsys, tmp_path, parameters, message):
    plant = tmp_path / "plant.json"
    plant.write_text(json.dumps({"name": "bad", "parameters": parameters}))
    for argv in (["run", "paper-5.1", "--end", "12:05", "--out", str(tmp_path / "r")],
                 ["make-faultset", "--n", "1", "--out", str(tmp_path / "fs")],
                 ["make-dataset", "--days", "1", "--out", str(tmp_path / "ds")]):
        code, out, err = run_cli(capsys, *argv, "--plant", str(plant), "--no-progress")
        assert code == 2 and message in err and out == "", argv
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plant.json"]


def test_plant_show_prints_an_editable_file_that_runs(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "plant", "show", "realistic", "--json")
    data = json.loads(out)
    assert code == 0 and data["inlet"] == "real" and data["parameters"]["heat_loss_factor"] == {"normal": [1.0, 0.2]}
    data["name"], data["parameters"]["flow_meter_gain"] = "my-field", 1.03
    plant = tmp_path / "my-field.json"
    plant.write_text(json.dumps(data))
    code, out, _ = run_cli(capsys, "run", "paper-5.1", "--end", "12:05", "--plant", str(plant), "--seed", "4",
                           "--out", str(tmp_path / "r"), "--no-progress", "--json")
    assert code == 0 and json.loads(out)["plant"] == "my-field"
    config = json.loads((tmp_path / "r" / "config.json").read_text())
    assert config["plant"]["name"] == "my-field" and config["plant"]["values"]["flow_meter_gain"] == 1.03
    assert len(config["plant"]["values"]["heat_loss_factor"]) == 10
    code, out, _ = run_cli(capsys, "plant", "show", "nominal")
    assert code == 0 and "flow_meter_gain" in out


def test_the_command_loads_no_solver_plotting_or_sun_library_until_used():
    """``workbench`` starts without CVXPY, matplotlib, pvlib or scipy.optimize (seconds of
    import on a small machine); the commands that need them import them on first use."""
    import subprocess
    import sys

    heavy = ("cvxpy", "matplotlib", "pvlib", "scipy.optimize")
    probe = f"import sys, workbench.cli; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
