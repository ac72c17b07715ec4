"""One-file torch payloads (checkpoints, classifiers): atomic writes, validated reads.

Examples
--------
>>> import tempfile, pathlib
>>> path = save_payload({"format": "example", "x": 1}, pathlib.Path(tempfile.mkdtemp()) / "p.pt")
>>> load_payload(path, "example", "example file")["x"]
1
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from workbench.errors import DataError
from workbench.io.atomic import atomic_path

__all__ = ["save_payload", "load_payload"]



def _first_line(exc: BaseException) -> str:
    """An exception as one line: its type and the first line of its message."""
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0] if text else repr(exc)}"

def save_payload(payload: dict[str, Any], path: str | Path) -> Path:
    """``torch.save`` of a dict to ``path`` through a temporary file (never half-written)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_payload(path: str | Path, fmt: str, what: str) -> dict[str, Any]:
    """Read a payload saved by :func:`save_payload` whose ``format`` is ``fmt``.

    Only tensors and plain Python data are unpickled (``weights_only``). Raises
    FileNotFoundError for a missing file and ValueError naming the file for a corrupt,
    truncated or foreign one; ``what`` names the kind of file in the messages.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such {what}: {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for damaged files
        raise DataError(f"{path}: not a readable {what} ({_first_line(exc)})") from exc
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        raise DataError(f"{path}: not a {fmt} {what}")
    return payload
