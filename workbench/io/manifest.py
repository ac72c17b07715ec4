"""Manifests: the JSON file that says what a generated folder holds and how it was made.

Every generated set (identification days, fault sets, campaigns) writes one, with its kind,
the workbench version, its own fields and, where its content is fixed, a content hash.

Examples
--------
>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> m = write_manifest(folder, "workbench-example", {"seed": 3}, content_hash="ab12")
>>> read_manifest(folder)["seed"], m["kind"]
(3, 'workbench-example')
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from workbench._version import __version__
from workbench.errors import DataError
from workbench.io.atomic import atomic_path
from workbench.io.strict_json import dumps

__all__ = ["MANIFEST", "file_sha256", "write_manifest", "read_manifest"]

#: File name of a folder's manifest.
MANIFEST = "manifest.json"


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_manifest(directory: str | Path, kind: str, fields: dict[str, Any], content_hash: str | None = None,
                   name: str = MANIFEST) -> dict[str, Any]:
    """Write ``directory/name`` atomically: ``kind``, the workbench version, ``fields`` and
    (if given) ``content_hash``; returns the manifest."""
    manifest: dict[str, Any] = {"kind": kind, "workbench_version": __version__, **fields}
    if content_hash is not None:
        manifest["content_hash"] = content_hash
    with atomic_path(Path(directory) / name) as tmp:
        tmp.write_text(dumps(manifest, indent=1) + "\n")
    return manifest


def read_manifest(directory: str | Path, name: str = MANIFEST) -> dict[str, Any]:
    """The manifest of a folder.

    Raises
    ------
    FileNotFoundError
        No manifest there.
    DataError
        The file is not a JSON object.
    """
    path = Path(directory) / name
    if not path.exists():
        raise FileNotFoundError(f"no manifest at {path}")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise DataError(f"{path}: a manifest must be a JSON object")
    return data
