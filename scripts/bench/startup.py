"""Benchmark: what a ``workbench`` command costs before it does anything.

Times ``python -m workbench --help`` as a user's shell runs it (a new process each time:
interpreter start, the package's imports, the parser), and beside it a process that only
imports torch, the floor every command that trains or filters pays. CPU seconds are the
process's user + system time (``getrusage`` of the child); medians of a few runs.
Prints one JSON object.
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import time

from _common import emit  # noqa: E402

REPEATS = 5
#: Libraries a command imports on first use, not at start (none of them should be loaded).
DEFERRED = ("cvxpy", "matplotlib", "pvlib", "scipy.optimize")


def timed(argv: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one process running ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    # interleaved, so that the host's drift over the run falls on both alike
    help_runs, torch_runs = [], []
    for _ in range(REPEATS):
        help_runs.append(timed([sys.executable, "-m", "workbench", "--help"]))
        torch_runs.append(timed([sys.executable, "-c", "import torch"]))
    probe = f"import sys, workbench.cli; print(','.join(m for m in {DEFERRED!r} if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True).stdout.strip()
    result = {
        "repeats": REPEATS,
        "help_command": {"command": "workbench --help",
                         "wall_s_median": statistics.median(w for w, _ in help_runs),
                         "cpu_s_median": statistics.median(c for _, c in help_runs)},
        "import_torch": {"command": "python -c 'import torch'",
                         "wall_s_median": statistics.median(w for w, _ in torch_runs),
                         "cpu_s_median": statistics.median(c for _, c in torch_runs)},
        "deferred_libraries": list(DEFERRED),
        "deferred_loaded_at_start": [m for m in loaded.split(",") if m],
    }
    emit("startup", result)


if __name__ == "__main__":
    main()
