"""Pandas-readable tables of the same signals as the logs (parquet or CSV), written atomically.

Examples
--------
>>> import tempfile, pathlib, pandas as pd
>>> path = pathlib.Path(tempfile.mkdtemp()) / "table.csv"
>>> write_table(pd.DataFrame({"a": [1.0]}), path)
>>> path.read_text().splitlines()
['a', '1.0']
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from workbench.io.atomic import atomic_path

__all__ = ["write_table"]


def write_table(frame: pd.DataFrame, path: str | Path) -> None:
    """Write ``frame`` as parquet (``.parquet``) or CSV (anything else), atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix.lower() in (".parquet", ".pq"):
            frame.to_parquet(tmp, index=False)
        else:
            frame.to_csv(tmp, index=False)

