"""The signals of the field: names, units and physical ranges, in one table.

Every layer names signals the same way: a column of a run's table, a key of the
instruments' readings, a field of :class:`~workbench.loop.Observation`. A name ends in its
unit (``_c`` °C, ``_w_m2`` W/m², ``_l_s`` l/s).

Also here, because every layer needs them: the local clock (:func:`clock_s`), the
disturbance profile of a day (:class:`DisturbanceProfile`) and the hold-last-finite rule
for missing readings (:class:`HeldReadings`).

Examples
--------
>>> SIGNALS
('t_out_c', 't_in_c', 'irradiance_w_m2', 't_amb_c', 'flow_l_s')
>>> SIGNAL_TABLE["flow_l_s"].unit
'l/s'
>>> clock_s("13:03")
46980.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from workbench.errors import ConfigError, DataError

__all__ = ["Signal", "SIGNAL_TABLE", "SIGNALS", "UNIT_RANGES", "UNIT_SUFFIXES", "unit_from_name", "plausible_range",
           "check_plausible", "clock_s", "DisturbanceProfile", "HeldReadings"]

#: The naming convention of the workbench's columns and metrics: a name ends in its unit
#: (``t_out_c`` °C, ``iae_c_h`` °C·h, ``flow_l_s`` l/s), longest suffix first.
UNIT_SUFFIXES = (("_c_h", "°C·h"), ("_w_m2", "W/m²"), ("_kg_s", "kg/s"), ("_l_s", "l/s"), ("_m_s", "m/s"),
                 ("_mwh", "MWh"), ("_ms", "ms"), ("_fraction", "fraction"), ("_c", "°C"), ("_s", "s"))


def unit_from_name(name: str) -> str:
    """The unit a column or metric name ends in ('' when none).

    Examples
    --------
    >>> unit_from_name("t_out_c"), unit_from_name("iae_c_h"), unit_from_name("segments")
    ('°C', '°C·h', '')
    """
    return next((unit for suffix, unit in UNIT_SUFFIXES if name.endswith(suffix)), "")


@dataclass(frozen=True)
class Signal:
    """One measured signal.

    Attributes
    ----------
    name : str
        Column and reading name.
    unit : str
        Unit of its values.
    description : str
        What it is, in words (axis labels use it).
    low, high : float
        Physically plausible range of a reading, in ``unit``: values outside are not a
        measurement of this field.
    """

    name: str
    unit: str
    description: str
    low: float
    high: float


#: The measured signals, in the order of tables and logs.
SIGNAL_TABLE: dict[str, Signal] = {s.name: s for s in (
    Signal("t_out_c", "°C", "field outlet oil temperature", -50.0, 450.0),
    Signal("t_in_c", "°C", "field inlet oil temperature", -50.0, 450.0),
    Signal("irradiance_w_m2", "W/m²", "effective direct irradiance on the aperture", -50.0, 1400.0),
    Signal("t_amb_c", "°C", "ambient temperature", -40.0, 60.0),
    Signal("flow_l_s", "l/s", "total field oil flow", -1.0, 20.0),
)}
SIGNALS = tuple(SIGNAL_TABLE)

#: Plausible range of a logged column by the unit its name ends in (``t_out_c`` → °C). The
#: lows leave room for a sensor's offset at night or at zero flow.
UNIT_RANGES: dict[str, tuple[float, float, str]] = {
    "_c": (-50.0, 450.0, "°C"),
    "_w_m2": (-50.0, 1400.0, "W/m²"),
    "_l_s": (-1.0, 20.0, "l/s"),
    "_kg_s": (-1.0, 20.0, "kg/s"),
}


def plausible_range(name: str) -> tuple[float, float, str] | None:
    """The plausible (low, high, unit) of a column by its name's unit suffix, or None.

    Examples
    --------
    >>> plausible_range("t_out_c"), plausible_range("focus")
    ((-50.0, 450.0, '°C'), None)
    """
    for suffix, bounds in UNIT_RANGES.items():
        if name.endswith(suffix):
            return bounds
    return None


def check_plausible(name: str, values: np.ndarray, where: str) -> None:
    """Raise DataError naming ``where``, the column, the row and the value of the first
    finite value of ``values`` outside the plausible range of ``name``'s unit."""
    bounds = plausible_range(name)
    if bounds is None:
        return
    low, high, unit = bounds
    values = np.asarray(values, dtype=float)
    bad = np.isfinite(values) & ((values < low) | (values > high))
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{where}: column {name!r} row {i} holds {values[i]!r} {unit}, outside the plausible "
                        f"{low:g} to {high:g} {unit} (pass --allow-out-of-range if it is real)")


def clock_s(hhmm: str) -> float:
    """Seconds of the day [s] of a local clock time 'HH:MM' or 'HH:MM:SS'.

    Examples
    --------
    >>> clock_s("00:01:30")
    90.0
    """
    parts = str(hhmm).split(":")
    if len(parts) not in (2, 3) or not all(p.isdigit() for p in parts):
        raise ConfigError(f"clock time must be 'HH:MM' or 'HH:MM:SS', got {hhmm!r}")
    h, m, s = (int(p) for p in parts + ["0"] * (3 - len(parts)))
    if not (0 <= h < 24 and 0 <= m < 60 and 0 <= s < 60):
        raise ConfigError(f"clock time out of range: {hhmm!r}")
    return float(3600 * h + 60 * m + s)


@dataclass(frozen=True)
class DisturbanceProfile:
    """One value per sample of each disturbance of the field.

    Attributes
    ----------
    time_s : (K,) seconds of the local day at each sample [s], strictly increasing.
    irradiance_w_m2 : (K,) effective direct irradiance on the aperture [W/m²].
    t_in_c : (K,) field inlet oil temperature [°C].
    t_amb_c : (K,) ambient temperature [°C].

    Examples
    --------
    >>> p = DisturbanceProfile(np.array([0.0, 15.0]), np.array([900.0, 880.0]),
    ...                        np.array([180.0, 180.5]), np.array([25.0, 25.0]))
    >>> float(p.t_in_c[1])
    180.5
    """

    time_s: np.ndarray
    irradiance_w_m2: np.ndarray
    t_in_c: np.ndarray
    t_amb_c: np.ndarray

    def __post_init__(self) -> None:
        k = len(self.time_s)
        for f in fields(self):
            arr = np.asarray(getattr(self, f.name), dtype=float)
            if arr.shape != (k,):
                raise DataError(f"DisturbanceProfile.{f.name} must have shape ({k},), got {arr.shape}")
            bad = ~np.isfinite(arr)
            if bad.any():
                i = int(np.argmax(bad))
                raise DataError(f"DisturbanceProfile.{f.name} is not finite at sample {i}: {arr[i]!r}")
            object.__setattr__(self, f.name, arr)
        if k > 1 and np.any(np.diff(self.time_s) <= 0):
            i = int(np.argmax(np.diff(self.time_s) <= 0))
            raise DataError(
                f"DisturbanceProfile.time_s must increase strictly; sample {i + 1} "
                f"({self.time_s[i + 1]}) follows {self.time_s[i]}"
            )


class HeldReadings:
    """The last finite value of each reading: a missing sample (NaN) reads as the last one.

    Parameters
    ----------
    owner : str
        Named in the error when a reading has had no finite value yet.

    Examples
    --------
    >>> held = HeldReadings("demo")
    >>> held.hold("t_in_c", 180.0), held.hold("t_in_c", float("nan"))
    (180.0, 180.0)
    >>> held.hold("t_amb_c", float("nan"), default=0.0)
    0.0
    """

    def __init__(self, owner: str) -> None:
        self.owner = owner
        self.last: dict[str, float] = {}

    def hold(self, name: str, value: float, default: float | None = None) -> float:
        """``value`` if finite (and remembered), else the last finite one, else ``default``.

        Raises
        ------
        DataError
            No finite value of ``name`` yet and no ``default``.
        """
        if math.isfinite(value):
            self.last[name] = value
            return value
        if name in self.last:
            return self.last[name]
        if default is None:
            raise DataError(f"{self.owner}: no finite {name} reading yet (got {value!r})")
        return default
