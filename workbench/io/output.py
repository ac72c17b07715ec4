"""Outputs that never destroy: where a command may write, checked before it computes.

Every folder a command writes carries a marker (:data:`MARKER`) naming the command. A
command writes into a folder only when it does not exist, is empty, or is a previous
output of the same command; ``--overwrite`` also lets it replace a previous output of
another workbench command — never a folder of anything else. A file (a checkpoint, a table,
a figure) is replaced only with ``overwrite``. The location must be writable and may not be
the working directory or one of its parents.

Examples
--------
>>> import tempfile, pathlib
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> out = check_output_dir(root / "run", "run")       # a new folder: fine
>>> out.mkdir(); write_marker(out, "run")
>>> check_output_dir(out, "run") == out               # a previous run: replaced
True
>>> (root / "mine").mkdir(); _ = (root / "mine" / "notes.txt").write_text("keep")
>>> check_output_dir(root / "mine", "run")
Traceback (most recent call last):
...
workbench.errors.ConfigError: --out ... holds files that no workbench command wrote (notes.txt); choose another folder
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from workbench.errors import ConfigError
from workbench.io.strict_json import dumps

__all__ = ["MARKER", "write_marker", "output_command", "check_output_dir", "check_output_file"]

#: The file that marks a folder as a workbench command's output.
MARKER = ".workbench-output.json"


def write_marker(directory: str | Path, command: str) -> None:
    """Mark ``directory`` as the output of ``command``."""
    (Path(directory) / MARKER).write_text(dumps({"command": command}) + "\n")


def output_command(directory: str | Path) -> str | None:
    """The command whose output ``directory`` is, or None (no marker, or an unreadable one)."""
    try:
        return str(json.loads((Path(directory) / MARKER).read_text())["command"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _check_location(path: Path, option: str) -> Path:
    if str(path).strip() == "" or path.name in ("", ".", ".."):
        raise ConfigError(f"{option} {str(path)!r} must name a new folder or file, not '.' or '..'")
    resolved = path.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise ConfigError(f"{option} {path} is the working directory or one of its parents")
    ancestor = resolved.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"{option} {path}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: {ancestor} is not writable")
    return resolved


def check_output_dir(path: str | Path, command: str, overwrite: bool = False, option: str = "--out") -> Path:
    """``path`` if ``command`` may write its folder there (see the module docstring).

    Raises
    ------
    ConfigError
        The folder holds other files, another command's output (without ``overwrite``), is a
        file, is not writable, or is the working directory or one of its parents.
    """
    path = Path(path)
    _check_location(path, option)
    if not path.exists():
        return path
    if not path.is_dir():
        raise ConfigError(f"{option} {path} is a file, not a folder")
    try:
        entries = sorted(p.name for p in path.iterdir())
    except OSError as exc:
        raise ConfigError(f"{option} {path} cannot be read ({exc.strerror})") from exc
    if not entries:
        return path
    previous = output_command(path)
    if previous is None:
        shown = ", ".join(entries[:3]) + (", …" if len(entries) > 3 else "")
        raise ConfigError(f"{option} {path} holds files that no workbench command wrote ({shown}); "
                          "choose another folder")
    if previous != command and not overwrite:
        raise ConfigError(f"{option} {path} holds the output of `workbench {previous}`; pass --overwrite to "
                          f"replace it with this command's")
    return path


def check_output_file(path: str | Path, overwrite: bool = False, option: str = "--out") -> Path:
    """``path`` if a file may be written there: new, or replaced with ``overwrite``.

    Raises
    ------
    ConfigError
        The file exists (without ``overwrite``), is a folder, or its folder is not writable.
    """
    path = Path(path)
    _check_location(path, option)
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a folder, not a file")
    if path.exists() and not overwrite:
        raise ConfigError(f"{option} {path} exists; pass --overwrite to replace it")
    return path
