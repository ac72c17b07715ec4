"""What every benchmark prints beside its figures: the code it measured and the machine.

Not a benchmark itself (the leading underscore keeps it out of ``make bench``).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
#: The logged real days: ``$WORKBENCH_REAL_DATA``, by default the ``shared/data`` folder
#: beside the checkout. A benchmark that needs them reports itself skipped, or its real-day
#: figures null, where they are absent.
REAL_DATA = Path(os.environ.get("WORKBENCH_REAL_DATA", ROOT.parent / "shared" / "data"))


def code_version() -> str:
    """``git describe --always --tags`` of the checkout, with ``-dirty`` when a tracked file
    other than ``bench.json`` (which ``make bench`` itself rewrites after each benchmark) has
    uncommitted changes; "unknown" outside a git tree."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--tags"], cwd=ROOT, capture_output=True,
                             text=True, timeout=30, check=True)
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                 ":(exclude)bench.json"], cwd=ROOT, capture_output=True, text=True, timeout=30,
                                check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    version = out.stdout.strip()
    if not version:
        return "unknown"
    return version + ("-dirty" if status.stdout.strip() else "")


def machine() -> dict:
    """Cores, CPU and library versions of this machine."""
    return {"cores": os.cpu_count(), "cpu": platform.processor() or platform.machine(),
            "platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__,
            "torch": torch.__version__, "torch_threads": torch.get_num_threads()}


def emit(name: str, result: dict) -> None:
    """Print one benchmark's result as strict JSON, with the code version and the machine."""
    out = {"benchmark": name, "code_version": code_version(), "machine": machine(), **result}
    print(json.dumps(out, indent=2, allow_nan=False))
    sys.stdout.flush()
