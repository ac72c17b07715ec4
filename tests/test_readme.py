"""The README's figures come from the committed benchmark results, and it reads on its own."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _bench_table():
    spec = importlib.util.spec_from_file_location("bench_table", ROOT / "scripts" / "bench_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(not (ROOT / "bench.json").exists(), reason="no bench.json (make bench writes it)")
def test_the_results_table_is_the_rendering_of_bench_json():
    module = _bench_table()
    table = README.split(module.START, 1)[1].split(module.END, 1)[0].strip()
    assert table == module.render(json.loads((ROOT / "bench.json").read_text())).strip()


@pytest.mark.skipif(not (ROOT / "bench.json").exists(), reason="no bench.json (make bench writes it)")
def test_the_tour_is_the_rendering_of_the_tour_benchmark():
    """Every wall time and printed figure of the tour comes from the ``tour`` benchmark."""
    module = _bench_table()
    bench = json.loads((ROOT / "bench.json").read_text())
    assert "tour" in bench, "bench.json has no tour result (python scripts/run_benchmarks.py --only tour --merge)"
    tour = README.split(module.TOUR_START, 1)[1].split(module.TOUR_END, 1)[0].strip()
    assert tour == module.render_tour(bench).strip()


def test_the_tour_renders_each_command_with_its_time_and_what_it_printed():
    module = _bench_table()
    bench = {"tour": {"code_version": "abc1234", "machine": {"cores": 2}, "commands": [
        {"lines": ["workbench scenarios"], "note": "the scenarios", "wall_s": 4.6, "printed": []},
        {"lines": ["workbench train --data a.parquet \\", "  --out m.pt"], "note": "", "wall_s": 12.2,
         "printed": ["val_free_run_rmse 4.8 °C"]}]}}
    lines = module.render_tour(bench).splitlines()
    assert lines[0].startswith("Each command with its wall time on a 2-core machine") and "abc1234" in lines[0]
    lines = lines[lines.index("```sh") - 2:]
    assert lines[3] == "workbench scenarios".ljust(module.TOUR_COMMENT_COLUMN) + "# 5 s: the scenarios"
    assert lines[4] == "workbench train --data a.parquet \\"
    assert lines[5] == "  --out m.pt".ljust(module.TOUR_COMMENT_COLUMN) + "# 12 s"
    assert lines[6] == " " * module.TOUR_COMMENT_COLUMN + "#   val_free_run_rmse 4.8 °C"
    assert lines[-1] == "```"
    assert module.render_tour({}) is None


def test_the_readme_names_no_tracker_issue_and_no_path_outside_the_project():
    assert not re.search(r"\bissues? #?\d+", README, re.I)
    assert "../shared" not in README


def test_benchmark_code_version_is_dirty_for_code_not_for_bench_json(tmp_path):
    # make bench rewrites bench.json after each benchmark: the later ones still measure the
    # committed code, but a change to any other tracked file is marked
    bench = tmp_path / "scripts" / "bench"
    bench.mkdir(parents=True)
    shutil.copy(ROOT / "scripts" / "bench" / "_common.py", bench / "_common.py")
    (tmp_path / "bench.json").write_text("{}")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(tmp_path)]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "c"], check=True)
    spec = importlib.util.spec_from_file_location("bench_common_copy", bench / "_common.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    (tmp_path / "bench.json").write_text('{"x": 1}')
    assert module.code_version() == head
    (bench / "_common.py").write_text((bench / "_common.py").read_text() + "\n")
    assert module.code_version() == head + "-dirty"


def test_the_campaign_cell_shows_the_commands_start_where_the_benchmark_recorded_it():
    module = _bench_table()
    row = next(fn for name, fn, _ in module._rows({}) if name.startswith("campaign jobs"))
    run = {"median_field_days_per_wall_min": 15.0, "speedup": 2.0}
    bench = {"campaign": {"nmpc_oc_campaign": dict(run), "nmpc_oc_campaign_64": dict(run),
                          "nmpc_oc_diagnosis_campaign": dict(run),
                          "pi_ff_campaign": {"batched": dict(run), "speedup": 1.5}}}
    assert "start, imports and exit" not in row(bench)
    bench["campaign"]["nmpc_oc_campaign"].update(median_command_wall_s=10.4, median_outside_run_wall_s=2.5)
    cell = row(bench)
    assert "(2× one by one; the command 10.4 s, 2.5 s of it start, imports and exit)" in cell
    assert cell.endswith("64 jobs: nmpc-oc 15 batched")
