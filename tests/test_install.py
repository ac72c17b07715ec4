"""The package works outside its checkout: a non-editable install into a fresh virtual
environment finds its shipped checkpoints as package data and runs the demo from another
directory."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_non_editable_install_runs_the_demo_from_another_directory(tmp_path):
    # a copy of the project (the build writes into its tree), as a user's download would be
    source = tmp_path / "source"
    top_level = {".venv", ".git", "runs", "datasets", "tests", "scripts", "build", ".pytest_cache"}

    def ignore(folder: str, names: list[str]) -> set[str]:
        skip = {n for n in names if n == "__pycache__" or n.endswith(".egg-info")}
        return skip | (top_level & set(names) if Path(folder) == ROOT else set())

    shutil.copytree(ROOT, source, symlinks=True, ignore=ignore)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    target = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                 check=True, capture_output=True, text=True).stdout.strip())
    # the dependencies come from this environment (nothing is downloaded); its own editable
    # install of the workbench is not among them, since a path listed in a .pth file is not a
    # site directory whose .pth files run
    deps = [p for p in [*site.getsitepackages(), sysconfig.get_paths()["purelib"]] if Path(p).is_dir()]
    (target / "dependencies.pth").write_text("\n".join(dict.fromkeys(deps)) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--no-index", "--ignore-installed", "--target", str(target), str(source)], check=True)
    shutil.rmtree(source)  # nothing may come from the tree it was built from
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    where = subprocess.run([str(python), "-c", "import workbench, workbench.resources as r; "
                            "print(workbench.__file__); print(r.shipped_checkpoint(r.DEFAULT_CONTROL_MODEL))"],
                           cwd=elsewhere, env=env, capture_output=True, text=True)
    assert where.returncode == 0, where.stderr[-2000:]
    where = where.stdout.split()
    assert all(Path(p).is_relative_to(target) for p in where), where
    result = subprocess.run([str(python), "-m", "workbench", "run", "paper-5.3", "--controller", "nmpc-oc",
                             "--out", "demo", "--no-progress", "--json"],
                            cwd=elsewhere, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout)
    assert report["controller"] == "nmpc-oc" and report["metrics"]["n_samples"] == 960
    assert (elsewhere / "demo" / "metrics.json").exists()
