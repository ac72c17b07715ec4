"""Logged field data → contiguous segments at the model's sample time → training windows.

Pipeline (:func:`load_segments`):

1. read CSV, parquet or a workbench MCAP log (:func:`read_log`);
2. make the requested columns: a plain name, or ``name=expression`` evaluated by pandas
   (e.g. ``irr_eff=dni_w_m2*cos(incidence_rad)*focus``);
3. keep the rows where ``where`` (a pandas query expression) holds and every used column
   is a finite number; a row that fails, or a time gap above ``max_gap_s``, ends a segment;
4. average each segment over consecutive bins of ``ts_s`` seconds (an anti-aliasing
   resample); a bin with no sample also ends the segment;
5. drop segments shorter than ``min_samples`` (reported in :class:`SegmentSummary`).

Examples
--------
>>> parse_column_spec("irr=dni_w_m2*cos(incidence_rad)")
('irr', 'dni_w_m2*cos(incidence_rad)')
>>> parse_column_spec("t_out_c")
('t_out_c', None)
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from workbench.errors import ConfigError, DataError
from workbench.expressions import parse
from workbench.signals import check_plausible
from workbench.io.mcap_log import read_mcap

__all__ = [
    "NONFINITE_POLICIES", "Segment", "SegmentSummary", "parse_column_spec", "read_log", "make_columns",
    "load_segments", "windows", "files_hash"
]


@dataclass(frozen=True)
class Segment:
    """A contiguous stretch of data at the sample time.

    Attributes
    ----------
    source : str
        File it came from.
    time_s : (T,) bin start times [s] (as in the file's time column).
    inputs : (T, Nu) input columns, physical units.
    outputs : (T, Ny) output columns, physical units.
    """

    source: str
    time_s: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray

    def __len__(self) -> int:
        return len(self.time_s)


@dataclass
class SegmentSummary:
    """What :func:`load_segments` kept and dropped, per file and in all."""

    files: list[str] = field(default_factory=list)
    rows_read: int = 0
    rows_selected: int = 0
    segments_kept: int = 0
    segments_dropped_short: int = 0
    samples_kept: int = 0
    #: rows dropped because an input or output was missing or non-finite, and where the first were
    rows_nonfinite: int = 0
    first_nonfinite: list[str] = field(default_factory=list)


def parse_column_spec(spec: str) -> tuple[str, str | None]:
    """'name' → (name, None); 'name=expression' → (name, expression)."""
    if "=" in spec:
        name, expr = spec.split("=", 1)
        name, expr = name.strip(), expr.strip()
        if not name.isidentifier() or not expr:
            raise ConfigError(f"column spec {spec!r} must be NAME or NAME=EXPRESSION")
        parse(expr)  # checked against the language before anything runs
        return name, expr
    return spec.strip(), None


def read_log(path: str | Path) -> pd.DataFrame:
    """Read a CSV, parquet or workbench MCAP log into a frame."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such data file: {path}")
    suffix = path.suffix.lower()
    if suffix == ".mcap":
        return read_mcap(path)[0]
    if suffix in (".parquet", ".pq"):
        try:
            return pd.read_parquet(path)
        except Exception as exc:
            raise DataError(f"{path}: not a readable parquet file ({exc})") from exc
    if suffix in (".csv", ".txt"):
        try:
            return pd.read_csv(path)
        except Exception as exc:
            raise DataError(f"{path}: not a readable CSV file ({exc})") from exc
    raise DataError(f"{path}: unknown data format {suffix!r} (use .csv, .parquet or .mcap)")


def _evaluate(frame: pd.DataFrame, text: str, where: str) -> np.ndarray:
    """An expression over the frame's columns (:mod:`workbench.expressions`: nothing but
    arithmetic, comparisons, logic and math functions of the columns can run)."""
    expression = parse(text)
    missing = sorted(expression.names - set(frame.columns))
    if missing:
        raise DataError(f"{where}: {text!r} needs column(s) {missing} (has {list(frame.columns)})")
    env = {}
    for name in expression.names:
        column = pd.to_numeric(frame[name], errors="coerce")
        bad = column.isna() & frame[name].notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise DataError(f"{where}: column {name!r} has non-numeric data at row {i}: {frame[name].iloc[i]!r}")
        env[name] = column.to_numpy(dtype=float)
    return np.broadcast_to(expression.evaluate(env), (len(frame),))


def make_columns(frame: pd.DataFrame, specs: Sequence[str], source: str) -> pd.DataFrame:
    """Evaluate the column specs; clear errors for missing or non-numeric columns."""
    out = pd.DataFrame(index=frame.index)
    for spec in specs:
        name, expr = parse_column_spec(spec)
        if expr is None:
            if name not in frame.columns:
                raise DataError(f"{source}: missing column {name!r} (has {list(frame.columns)})")
            values = frame[name]
        else:
            values = pd.Series(_evaluate(frame, expr, f"{source}: column {name}"), index=frame.index)
        numeric = pd.to_numeric(values, errors="coerce")
        bad = numeric.isna() & values.notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise DataError(f"{source}: column {name!r} has non-numeric data at row {i}: {values.iloc[i]!r}")
        out[name] = numeric.astype(float)
    return out


def _bin_means(t: np.ndarray, values: np.ndarray, ts_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Means over bins [t0 + k·ts, t0 + (k+1)·ts); returns (bin times, means, bin has data)."""
    k = np.floor((t - t[0]) / ts_s).astype(np.int64)
    n = int(k[-1]) + 1
    counts = np.bincount(k, minlength=n)
    sums = np.stack([np.bincount(k, weights=values[:, j], minlength=n) for j in range(values.shape[1])], axis=1)
    ok = counts > 0
    means = np.divide(sums, counts[:, None], out=np.full_like(sums, np.nan), where=ok[:, None])
    return t[0] + ts_s * np.arange(n), means, ok


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


NONFINITE_POLICIES = ("drop", "error")


def _read_file(path: str | Path, specs: Sequence[str], time_col: str, where: str | None, allow_out_of_range: bool,
               on_nonfinite: str, summary: SegmentSummary) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One file's times, evaluated columns and selected rows (finite and ``where``)."""
    source = str(path)
    frame = read_log(path)
    summary.files.append(source)
    summary.rows_read += len(frame)
    if time_col not in frame.columns:
        raise DataError(f"{source}: missing time column {time_col!r} (has {list(frame.columns)})")
    t = pd.to_numeric(frame[time_col], errors="coerce").to_numpy(dtype=float)
    if np.isnan(t).any():
        i = int(np.flatnonzero(np.isnan(t))[0])
        raise DataError(f"{source}: time column {time_col!r} has non-numeric data at row {i}: {frame[time_col].iloc[i]!r}")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise DataError(f"{source}: time column {time_col!r} must increase; row {i + 1} ({t[i + 1]}) follows {t[i]}")
    cols = make_columns(frame, specs, source)
    if not allow_out_of_range:
        raw: set[str] = set()  # the file's columns the specs read
        for spec in specs:
            name, expr = parse_column_spec(spec)
            raw |= {name} if expr is None else set(parse(expr).names)
        for name in sorted(raw):
            check_plausible(name, pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float), source)
        for name in cols.columns:
            check_plausible(name, cols[name].to_numpy(), source)
    finite = np.isfinite(cols.to_numpy()).all(axis=1)
    if not finite.all():
        rows = np.flatnonzero(~finite)
        summary.rows_nonfinite += len(rows)
        summary.first_nonfinite += [f"{source} row {int(r)}" for r in rows[:3]][: max(0, 3 - len(summary.first_nonfinite))]
        if on_nonfinite == "error":
            raise DataError(f"{source}: {len(rows)} row(s) with a missing or non-finite input or output, first at "
                            f"row(s) {rows[:3].tolist()} (pass --on-nonfinite drop to leave them out)")
    keep = finite
    if where:
        selected = np.asarray(_evaluate(frame, where, f"{source}: --where"))
        if selected.dtype != bool or selected.shape != (len(frame),):
            raise ConfigError(f"--where {where!r} must give one true/false per row")
        keep = keep & selected
    summary.rows_selected += int(keep.sum())
    return t, cols.to_numpy(), keep


def load_segments(
    files: Sequence[str | Path],
    inputs: Sequence[str],
    outputs: Sequence[str],
    time_col: str = "time_s",
    ts_s: float = 15.0,
    where: str | None = None,
    max_gap_s: float | None = None,
    min_samples: int = 40,
    allow_out_of_range: bool = False,
    on_nonfinite: str = "drop",
) -> tuple[list[Segment], SegmentSummary]:
    """Contiguous segments of the named inputs and outputs at sample time ``ts_s``.

    Values outside the plausible range of their unit (:func:`workbench.signals.plausible_range`)
    are an error unless ``allow_out_of_range``; rows with a missing or non-finite input or
    output are left out and counted in the summary (``on_nonfinite="drop"``) or are an error
    (``"error"``).

    Raises
    ------
    ConfigError, DataError
        Missing or non-numeric columns, implausible values, a time column that does not
        increase, a bad ``where`` expression, or no segment of at least ``min_samples`` samples.
    """
    if not (math.isfinite(ts_s) and ts_s > 0):
        raise ConfigError(f"ts must be positive, got {ts_s!r}")
    if not inputs or not outputs:
        raise ConfigError("at least one input and one output column are needed")
    if on_nonfinite not in NONFINITE_POLICIES:
        raise ConfigError(f"on_nonfinite must be one of {list(NONFINITE_POLICIES)}, got {on_nonfinite!r}")
    max_gap_s = 2.0 * ts_s if max_gap_s is None else max_gap_s
    segments: list[Segment] = []
    summary = SegmentSummary()
    n_in = len(inputs)
    for path in files:
        t, values, keep = _read_file(path, [*inputs, *outputs], time_col, where, allow_out_of_range, on_nonfinite,
                                     summary)
        gap_break = np.concatenate([[False], np.diff(t) > max_gap_s])
        for a, b in _runs(keep):
            # split further at time gaps
            cuts = [a, *(a + np.flatnonzero(gap_break[a + 1 : b]) + 1), b]
            for s, e in zip(cuts[:-1], cuts[1:]):
                if e - s < 1:
                    continue
                bt, means, ok = _bin_means(t[s:e], values[s:e], ts_s)
                for bs, be in _runs(ok):
                    if be - bs < min_samples:
                        summary.segments_dropped_short += 1
                        continue
                    seg = Segment(str(path), bt[bs:be], means[bs:be, :n_in], means[bs:be, n_in:])
                    segments.append(seg)
                    summary.segments_kept += 1
                    summary.samples_kept += len(seg)
    if not segments:
        raise DataError(
            f"too little data: no contiguous segment of at least {min_samples} samples at ts={ts_s} s in "
            f"{[str(f) for f in files]} ({summary.rows_selected} of {summary.rows_read} rows selected)"
        )
    return segments, summary


def windows(segments: Sequence[Segment], length: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Training windows of ``length`` samples every ``stride`` samples: (N, L, Nu), (N, L, Ny)."""
    us, ys = [], []
    for seg in segments:
        for start in range(0, len(seg) - length + 1, stride):
            us.append(seg.inputs[start : start + length])
            ys.append(seg.outputs[start : start + length])
    if not us:
        raise DataError(f"too little data: no segment holds a window of {length} samples")
    return np.stack(us), np.stack(ys)


def files_hash(files: Sequence[str | Path]) -> str:
    """SHA-256 over the bytes of the files, in the given order (the data's identity)."""
    h = hashlib.sha256()
    for f in files:
        with open(f, "rb") as stream:
            for chunk in iter(lambda: stream.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()
