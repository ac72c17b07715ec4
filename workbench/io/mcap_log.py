"""MCAP logs with JSON-schema channels, playable in Foxglove.

A log holds one message per sample on each topic; topics group the columns of a signal
table. ``log_time`` is the real clock time of the sample in nanoseconds since the Unix
epoch (UTC), computed from the scenario date and the local time of day. Each message also
carries ``time_s`` (seconds of the local day) so the table can be rebuilt exactly.
Run metadata (configuration, metrics) goes into MCAP metadata records as JSON strings.

Examples
--------
>>> import tempfile, pathlib, pandas as pd
>>> frame = pd.DataFrame({"time_s": [43200.0, 43215.0], "t_out_c": [250.0, 250.5]})
>>> path = pathlib.Path(tempfile.mkdtemp()) / "log.mcap"
>>> write_mcap(path, frame, {"/sensors": ["t_out_c"]}, "2002-07-17")
>>> read_mcap(path)[0]["t_out_c"].tolist()
[250.0, 250.5]
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from mcap.reader import make_reader
from mcap.writer import Writer

from workbench._version import __version__
from workbench.errors import DataError
from workbench.io.atomic import atomic_path
from workbench.physics.sun import PSA, Site, local_times
from workbench.io.strict_json import dumps

__all__ = ["TOPICS", "topics_for", "epoch_ns", "write_mcap", "read_mcap"]


#: How the runner's columns are grouped into MCAP topics.
TOPICS = {
    "/reference": ["reference_c"],
    "/plant/truth": ["t_out_true_c", "t_in_true_c", "irradiance_true_w_m2", "t_amb_true_c", "flow_true_l_s", "power_w", "loops_open"],
    "/sensors": ["t_out_c", "t_in_c", "irradiance_w_m2", "t_amb_c", "flow_l_s"],
    "/control": ["flow_cmd_l_s", "flow_total_cmd_l_s"],
    "/actuator": ["flow_total_l_s", "loop_flow_l_s", "pump_saturated", "pump_rate_limited"],
    "/faults": ["faults"],
    "/timing": ["sample_wall_ms"],
}



def _first_line(exc: BaseException) -> str:
    """An exception as one line: its type and the first line of its message."""
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0] if text else repr(exc)}"

def topics_for(columns: list[str]) -> dict[str, list[str]]:
    """:data:`TOPICS` plus the controller's diagnostics and the loop outlets found in ``columns``."""
    topics = {k: [c for c in v if c in columns] for k, v in TOPICS.items()}
    topics["/control"] += [c for c in columns if c.startswith("ctrl_")]
    topics["/plant/loops"] = [c for c in columns if c.startswith("loop") and c.endswith("_t_out_c")]
    return {k: v for k, v in topics.items() if v}


def _json_type(series: pd.Series) -> str:
    if pd.api.types.is_bool_dtype(series):
        return "boolean"
    if pd.api.types.is_integer_dtype(series):
        return "integer"
    if pd.api.types.is_numeric_dtype(series):
        return "number"
    return "string"


def _json_value(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None  # JSON has no NaN: null = missing
    return str(value)


def epoch_ns(date: str, time_s: np.ndarray, site: Site = PSA) -> np.ndarray:
    """Nanoseconds since the Unix epoch of ``date`` (local) at seconds of the day ``time_s``."""
    times = local_times(date, np.asarray(time_s, dtype=float), site)
    return times.tz_convert("UTC").as_unit("ns").asi8


def write_mcap(
    path: str | Path,
    signals: pd.DataFrame,
    topics: dict[str, list[str]],
    date: str,
    metadata: dict[str, dict[str, Any]] | None = None,
) -> None:
    """Write ``signals`` (one row per sample, with ``time_s``) as an MCAP log, atomically.

    Parameters
    ----------
    topics : dict
        Topic name → columns it carries. Columns not named in any topic go to ``/other``.
    date : str
        ISO local date of the run, for the real-clock timestamps.
    metadata : dict
        Metadata record name → JSON-serialisable dict (stored as JSON string values).
    """
    if "time_s" not in signals:
        raise ValueError("write_mcap: signals need a 'time_s' column")
    covered = {c for cols in topics.values() for c in cols}
    missing = covered - set(signals.columns)
    if missing:
        raise ValueError(f"write_mcap: topic columns not in the table: {sorted(missing)}")
    rest = [c for c in signals.columns if c not in covered and c != "time_s"]
    all_topics = dict(topics)
    if rest:
        all_topics["/other"] = rest
    stamps = epoch_ns(date, signals["time_s"].to_numpy())
    with atomic_path(path) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library=f"workbench/{__version__}")
        channels: dict[str, int] = {}
        for topic, cols in all_topics.items():
            schema = {
                "type": "object",
                "title": topic.strip("/").replace("/", "."),
                "properties": {"time_s": {"type": "number", "description": "seconds of the local day"}}
                | {c: {"type": [_json_type(signals[c]), "null"]} for c in cols},
            }
            sid = writer.register_schema(name=schema["title"], encoding="jsonschema", data=dumps(schema).encode())
            channels[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        columns = {topic: [(c, signals[c].to_numpy()) for c in cols] for topic, cols in all_topics.items()}
        time_s = signals["time_s"].to_numpy()
        for i in range(len(signals)):
            for topic, cols in columns.items():
                msg = {"time_s": float(time_s[i])} | {c: _json_value(v[i]) for c, v in cols}
                writer.add_message(
                    channel_id=channels[topic], log_time=int(stamps[i]), publish_time=int(stamps[i]),
                    sequence=i, data=dumps(msg).encode(),
                )
        for name, data in (metadata or {}).items():
            writer.add_metadata(name, {k: dumps(v) for k, v in data.items()})
        writer.finish()


def read_mcap(path: str | Path) -> tuple[pd.DataFrame, dict[str, dict[str, Any]], list[str]]:
    """Read a workbench MCAP log back into (table, metadata, topics).

    Raises
    ------
    ValueError
        If the file is not a readable MCAP log (truncated, corrupt) or holds no JSON messages.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such log: {path}")
    if not path.is_file():
        raise DataError(f"{path} is not a log file (a folder?)")
    per_topic: dict[str, list[dict[str, Any]]] = {}
    metadata: dict[str, dict[str, Any]] = {}
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            for _schema, channel, message in reader.iter_messages():
                if channel.message_encoding != "json":
                    continue
                per_topic.setdefault(channel.topic, []).append(json.loads(message.data))
            for record in reader.iter_metadata():
                metadata[record.name] = {k: json.loads(v) for k, v in record.metadata.items()}
    except Exception as exc:  # the mcap library raises several types for damaged files
        raise DataError(f"{path}: not a readable MCAP log ({_first_line(exc)})") from exc
    if not per_topic:
        raise DataError(f"{path}: the log holds no JSON messages")
    frame: pd.DataFrame | None = None
    for topic in sorted(per_topic):
        part = pd.DataFrame(per_topic[topic]).set_index("time_s")
        frame = part if frame is None else frame.join(part, how="outer")
    assert frame is not None
    return frame.reset_index(), metadata, sorted(per_topic)
