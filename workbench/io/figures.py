"""What every figure shares: saving as vector and raster, and metric names in words.

A figure is written twice, side by side and atomically: ``NAME.svg`` (vector, for a paper)
and ``NAME.png`` at 200 dpi. Metric keys of the workbench carry their unit in their suffix
(``iae_c_h``, ``flow_total_variation_l_s``); :func:`metric_label` says them in words.

Examples
--------
>>> metric_label("iae_c_h")
'integrated absolute error [°C·h]'
>>> metric_unit("solve_ms_median")
'ms'
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.io.atomic import atomic_path
from workbench.signals import SIGNAL_TABLE, UNIT_SUFFIXES, unit_from_name

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["PNG_DPI", "FIGURE_FORMATS", "subplots", "save_figure", "metric_label", "metric_unit", "quantity_label",
           "legend_outside"]

#: Resolution of the raster copy [dots per inch].
PNG_DPI = 200
#: The files a figure is written as, vector first.
FIGURE_FORMATS = ("svg", "png")

#: Metric key → (words, unit).
_METRICS: dict[str, tuple[str, str]] = {
    "iae_c_h": ("integrated absolute error", "°C·h"),
    "iae_at_flow_limit_c_h": ("absolute error at a pump limit", "°C·h"),
    "rmse_c": ("RMS tracking error", "°C"),
    "settled_mae_c": ("settled mean absolute error", "°C"),
    "max_t_out_c": ("highest outlet temperature", "°C"),
    "time_above_305_s": ("time above 305 °C", "s"),
    "energy_mwh": ("heat collected", "MWh"),
    "flow_total_variation_l_s": ("flow total variation", "l/s"),
    "sensor_fault_true_mae_c": ("true-outlet error during sensor faults", "°C"),
    "pump_saturated_fraction": ("time at a pump limit", "fraction"),
    "false_alarm_fraction": ("false alarms", "fraction of samples"),
    "fault_detected": ("fault detected", "0/1"),
    "solve_ms_median": ("median MPC solve", "ms"),
    "solve_ms_p95": ("95th-percentile MPC solve", "ms"),
    "solver_ms_median": ("median Clarabel solve", "ms"),
    "flagged_solves": ("flagged solves", "count"),
    "free_run_rmse": ("free-run RMS error", ""),
    "free_run_mae": ("free-run mean absolute error", ""),
}

def metric_unit(key: str) -> str:
    """The unit of a metric key ('' when it has none)."""
    if key in _METRICS:
        return _METRICS[key][1]
    return unit_from_name(key)


def metric_label(key: str, unit: str | None = None) -> str:
    """Axis label of a metric: words and unit, e.g. ``'heat collected [MWh]'``."""
    words = _METRICS[key][0] if key in _METRICS else key.replace("_", " ")
    unit = metric_unit(key) if unit is None else unit
    return f"{words} [{unit}]" if unit else words


def quantity_label(column: str) -> str:
    """A column's quantity in words: a known signal's description (``t_out_c`` → 'field
    outlet oil temperature'), else its name without the unit suffix.

    Examples
    --------
    >>> quantity_label("t_out_c"), quantity_label("loop_outlet_temp_c")
    ('field outlet oil temperature', 'loop outlet temp')
    """
    if column in SIGNAL_TABLE:
        return SIGNAL_TABLE[column].description
    stem = next((column[: -len(suffix)] for suffix, _ in UNIT_SUFFIXES if column.endswith(suffix)), column)
    return stem.replace("_", " ")


@functools.cache
def _pyplot() -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend, imported (and the backend chosen)
    once, on the first figure: a command that draws nothing does not pay matplotlib's import
    (about half a second)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def subplots(*args: Any, **kwargs: Any) -> tuple[Figure, Any]:
    """A new figure and its axes, as :func:`matplotlib.pyplot.subplots` (same arguments).

    Examples
    --------
    >>> fig, axes = subplots(2, 1, sharex=True)
    >>> len(axes), type(fig).__name__
    (2, 'Figure')
    """
    return _pyplot().subplots(*args, **kwargs)


def legend_outside(ax: Axes, **kwargs) -> None:
    """The axes' legend to the right of its data, where it hides nothing."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, frameon=False, **kwargs)


def save_figure(fig: Figure, path: str | Path) -> list[Path]:
    """Write ``fig`` as ``path`` with each of :data:`FIGURE_FORMATS` as suffix (atomically,
    the PNG at :data:`PNG_DPI`), close it and return the files."""
    base = Path(path).with_suffix("")
    written = []
    try:
        for fmt in FIGURE_FORMATS:
            target = base.with_suffix(f".{fmt}")
            with atomic_path(target) as tmp:
                fig.savefig(tmp, format=fmt, dpi=PNG_DPI if fmt == "png" else None, bbox_inches="tight")
            written.append(target)
    finally:
        _pyplot().close(fig)
    return written
