"""Nothing of the user's is lost: a command writes only where it may, and says so before it
computes (the destruction and path cases of a careful user)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from workbench.cli import main

RUN = ["run", "paper-5.1", "--controller", "pi-ff", "--end", "12:05", "--no-progress"]


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_folder_of_the_users_is_never_replaced(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("months of work")
    for argv in ([*RUN, "--out", str(mine)], [*RUN, "--out", str(mine), "--overwrite"],
                 ["make-dataset", "--days", "1", "--out", str(mine), "--no-progress"],
                 ["make-faultset", "--n", "1", "--out", str(mine), "--no-progress"]):
        code, _, err = _run(capsys, *argv)
        assert code == 2 and "holds files that no workbench command wrote (thesis.tex)" in err
    assert (mine / "thesis.tex").read_text() == "months of work" and len(list(mine.iterdir())) == 1


def test_a_previous_output_of_the_same_command_is_replaced_another_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "out"
    assert _run(capsys, *RUN, "--out", str(out))[0] == 0
    assert _run(capsys, *RUN, "--out", str(out), "--seed", "1")[0] == 0  # rerun: replaced
    assert json.loads((out / "config.json").read_text())["seed"] == 1
    code, _, err = _run(capsys, "make-faultset", "--n", "1", "--out", str(out), "--no-progress")
    assert code == 2 and "holds the output of `workbench run`; pass --overwrite" in err
    assert (out / "signals.parquet").exists()


def test_an_empty_folder_is_used(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert _run(capsys, *RUN, "--out", str(tmp_path / "empty"))[0] == 0


@pytest.mark.parametrize("where", [".", "..", ""])
def test_the_working_directory_and_its_parents_are_refused(tmp_path, capsys, monkeypatch, where):
    monkeypatch.chdir(tmp_path)
    before = sorted(os.listdir(tmp_path))
    code, _, err = _run(capsys, *RUN, "--out", where)
    assert code == 2 and "--out" in err and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == before  # no temporary folder left behind


def test_a_checkpoint_is_replaced_only_with_overwrite(tmp_path, capsys):
    data = Path(__file__).resolve().parents[1] / "datasets" / "acurex-sim" / "day_000.parquet"
    target = tmp_path / "m.pt"
    target.write_bytes(b"a model I trained for days")
    argv = ["train", "--data", str(data), "--inputs", "flow_cmd_l_s", "--output", "t_out_c", "--iterations", "1",
            "--out", str(target), "--no-progress"]
    code, _, err = _run(capsys, *argv)
    assert code == 2 and "exists; pass --overwrite" in err
    assert target.read_bytes() == b"a model I trained for days"
    assert _run(capsys, *argv, "--overwrite")[0] == 0 and target.read_bytes() != b"a model I trained for days"


def test_outputs_into_a_file_or_an_unwritable_folder_fail_before_computing(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    code, _, err = _run(capsys, *RUN, "--out", str(a_file))
    assert code == 2 and "is a file" in err
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user that writes anywhere (root)")
        code, _, err = _run(capsys, *RUN, "--out", str(locked / "run"))
        assert code == 2 and "not writable" in err
    finally:
        locked.chmod(0o700)


def test_campaign_names_cannot_escape_their_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("/abs/path", "../../x", "..", "a b"):
        spec = tmp_path / "spec.toml"
        spec.write_text(f'name = "{name}"\n[scenarios]\nnames = ["paper-5.1"]\n[[controllers]]\nname = "pi-ff"\n')
        code, _, err = _run(capsys, "campaign", str(spec), "--no-progress")
        assert code == 2 and "campaign name must be" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]
