"""Nothing from a file or an option runs: the code-execution payloads of column expressions
(a checkpoint's stored specs, ``--where``, ``--inputs``, ``--output``) end in exit code 2 and
leave no marker behind."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from workbench.cli import main
from workbench.io.torchfile import load_payload, save_payload
from workbench.model.checkpoint import Checkpoint, save_checkpoint
from workbench.model.nssnn import NSSNN, NSSNNConfig

DATA = Path(__file__).resolve().parents[1] / "datasets" / "acurex-sim" / "day_000.parquet"


def _payload(marker: Path) -> str:
    return f"@pd.io.common.os.system('touch {marker}') + t_out_c"


def _poisoned_checkpoint(tmp_path: Path, marker: Path, where: str) -> Path:
    """A checkpoint file whose stored spec is a payload (written past the workbench's checks)."""
    path = save_checkpoint(Checkpoint(NSSNN(NSSNNConfig(n_inputs=1), dtype=torch.float64), ["flow_cmd_l_s"],
                                      ["t_out_c"], 15.0), tmp_path / "poisoned.pt")
    payload = load_payload(path, "workbench-nssnn", "checkpoint")
    payload[where] = [f"{'t_out_c' if where == 'outputs' else 'flow_cmd_l_s'}={_payload(marker)}"]
    save_payload(payload, path)
    return path


@pytest.mark.parametrize("where", ["inputs", "outputs"])
@pytest.mark.parametrize("command", ["evaluate", "adapt"])
def test_a_checkpoints_stored_expression_never_runs(tmp_path, capsys, where, command):
    marker = tmp_path / "pwned"
    path = _poisoned_checkpoint(tmp_path, marker, where)
    code = main([command, "--checkpoint", str(path), "--data", str(DATA), *(["--no-progress"] if command == "adapt" else [])])
    err = capsys.readouterr().err
    assert code == 2 and "not allowed" in err and "Traceback" not in err
    assert not marker.exists()


def test_a_poisoned_checkpoint_is_refused_by_the_controller(tmp_path, capsys):
    marker = tmp_path / "pwned"
    path = _poisoned_checkpoint(tmp_path, marker, "inputs")
    code = main(["run", "paper-5.1", "--controller", "nmpc", "--checkpoint", str(path), "--end", "12:05",
                 "--out", str(tmp_path / "run"), "--no-progress"])
    assert code == 2 and "not allowed" in capsys.readouterr().err
    assert not marker.exists() and not (tmp_path / "run").exists()


@pytest.mark.parametrize("option", ["--where", "--inputs", "--output"])
def test_option_expressions_never_run(tmp_path, capsys, option):
    marker = tmp_path / "pwned"
    args = {"--where": None, "--inputs": ["flow_cmd_l_s"], "--output": "t_out_c"}
    payload = _payload(marker)
    argv = ["train", "--data", str(DATA), "--iterations", "1", "--out", str(tmp_path / "m.pt"), "--no-progress"]
    argv += ["--inputs", *( [f"x={payload}"] if option == "--inputs" else args["--inputs"])]
    argv += ["--output", f"t_out_c={payload}" if option == "--output" else args["--output"]]
    if option == "--where":
        argv += ["--where", payload]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "expression" in err
    assert not marker.exists() and not (tmp_path / "m.pt").exists()
