"""Strict JSON: what every file and every ``--json`` the workbench writes is made of.

Python's ``json`` writes ``NaN`` and ``Infinity`` for non-finite floats, which are not JSON:
strict parsers (jq, JavaScript's ``JSON.parse``, ``json.loads`` with ``parse_constant``)
reject them. Here a missing or undefined value (a metric with nothing to average, an
infinite bound) is ``null``; numpy scalars and arrays become plain numbers and lists.

Examples
--------
>>> import numpy as np
>>> dumps({"rmse_c": float("nan"), "n": np.int64(3), "x": np.array([1.0, np.inf])})
'{"rmse_c": null, "n": 3, "x": [1.0, null]}'
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_strict", "dumps", "loads_strict"]


def to_strict(value: Any) -> Any:
    """``value`` with non-finite floats as None and numpy values as plain Python ones.

    Examples
    --------
    >>> to_strict([1.5, float("-inf"), (2, float("nan"))])
    [1.5, None, [2, None]]
    """
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return to_strict(value.tolist())
    if isinstance(value, dict):
        return {str(k): to_strict(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_strict(x) for x in value]
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value: Any, indent: int | None = None, sort_keys: bool = False) -> str:
    """Strict JSON text of ``value`` (see :func:`to_strict`); other objects by ``str``."""
    return json.dumps(to_strict(value), indent=indent, sort_keys=sort_keys, allow_nan=False, default=str)


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"not strict JSON: {name}")


def loads_strict(text: str) -> Any:
    """Parse JSON the way strict parsers do: ``NaN``, ``Infinity`` and ``-Infinity`` refused.

    Examples
    --------
    >>> loads_strict('{"a": null}')
    {'a': None}
    >>> loads_strict('{"a": NaN}')
    Traceback (most recent call last):
    ...
    ValueError: not strict JSON: NaN
    """
    return json.loads(text, parse_constant=_refuse_constant)
