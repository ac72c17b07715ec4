"""The README's figures come from the committed benchmark results, and it reads on its own."""

from __future__ import annotations

import importlib.util
import json
import re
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


def test_the_readme_names_no_tracker_issue_and_no_path_outside_the_project():
    assert not re.search(r"\bissues? #?\d+", README, re.I)
    assert "../shared" not in README
