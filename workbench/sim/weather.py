"""Disturbances of the field: irradiance (clear sky and clouds), inlet and ambient temperature.

A :class:`DisturbanceProfile` holds one value per sample of every disturbance. It is built
from the clear-sky sun of a date (pvlib) with seeded stochastic clouds and synthetic
inlet/ambient temperatures, and any logged columns (e.g. real ACUREX profiles) override the
synthetic ones.

Examples
--------
>>> times = np.arange(12 * 3600.0, 12 * 3600.0 + 600.0, 15.0)
>>> p = make_profile(WeatherSpec(), "2002-07-17", times, np.random.default_rng(0))
>>> len(p.time_s), bool(p.irradiance_w_m2.min() > 700.0)
(40, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from workbench.errors import ConfigError, DataError
from workbench.physics import sun
from workbench.signals import SIGNAL_TABLE, DisturbanceProfile, check_plausible
from workbench.validation import require_positive, require_range

__all__ = ["CLOUD_PRESETS", "LOGGED_COLUMNS", "WeatherSpec", "clear_sky_index", "load_logged_profile", "make_profile"]

#: Cloud presets: expected cloud passages per hour, mean passage duration [s], range of the
#: fraction of the direct beam blocked, range of the edge (ramp) duration [s].
CLOUD_PRESETS: dict[str, dict[str, object]] = {
    "clear": {"events_per_hour": 0.0, "mean_duration_s": 1.0, "depth": (0.0, 0.0), "edge_s": (5.0, 5.0)},
    "scattered": {"events_per_hour": 3.0, "mean_duration_s": 120.0, "depth": (0.3, 0.9), "edge_s": (5.0, 30.0)},
    "cloudy": {"events_per_hour": 8.0, "mean_duration_s": 240.0, "depth": (0.5, 0.97), "edge_s": (5.0, 60.0)},
}

#: Logged-profile columns understood, with the aliases accepted for each.
LOGGED_COLUMNS = {
    "irradiance_w_m2": ("irradiance_w_m2", "irradiance", "i_w_m2"),
    "t_in_c": ("t_in_c", "tin", "t_in"),
    "t_amb_c": ("t_amb_c", "ta", "t_amb"),
}


@dataclass(frozen=True)
class WeatherSpec:
    """How a scenario's disturbances are made.

    Attributes
    ----------
    cloudiness : str
        One of :data:`CLOUD_PRESETS` ('clear', 'scattered', 'cloudy').
    linke_turbidity : float or None
        Linke turbidity of the clear-sky model [-]; None takes pvlib's climatology.
    t_in_start_c : float
        Synthetic inlet (tank-bottom) temperature at the scenario start [°C].
    t_in_rate_c_per_h : float
        Its drift over the day as the tank charges [°C/h].
    t_amb_mean_c, t_amb_amplitude_c : float
        Daily mean and half-swing of the ambient temperature [°C]; the maximum is at 16:00.
    logged_profile : str or None
        CSV or parquet with ``time_s`` (seconds of the local day) and any of irradiance,
        inlet and ambient temperature columns; logged columns replace the synthetic ones.
    logged_irradiance_is_dni : bool
        True when the logged irradiance is DNI (then multiplied by cos(incidence)); False when
        it is already the effective irradiance on the aperture (the ACUREX profiles).
    max_gap_s : float
        Largest gap of the logged profile that is bridged by linear interpolation [s].
    """

    cloudiness: str = "clear"
    linke_turbidity: float | None = None
    t_in_start_c: float = 160.0
    t_in_rate_c_per_h: float = 4.0
    t_amb_mean_c: float = 28.0
    t_amb_amplitude_c: float = 4.0
    logged_profile: str | None = None
    logged_irradiance_is_dni: bool = False
    max_gap_s: float = 1800.0

    def __post_init__(self) -> None:
        if self.cloudiness not in CLOUD_PRESETS:
            raise ConfigError(f"WeatherSpec.cloudiness must be one of {sorted(CLOUD_PRESETS)}, got {self.cloudiness!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"WeatherSpec.{f.name} must be finite, got {v!r}")
        require_positive(self, "t_amb_amplitude_c", allow_zero=True)
        require_range(self, "t_in_start_c", SIGNAL_TABLE["t_in_c"].low, SIGNAL_TABLE["t_in_c"].high)
        require_range(self, "t_amb_mean_c", SIGNAL_TABLE["t_amb_c"].low, SIGNAL_TABLE["t_amb_c"].high)
        require_range(self, "t_in_rate_c_per_h", -100.0, 100.0)
        require_positive(self, "max_gap_s")
        if self.linke_turbidity is not None:
            require_positive(self, "linke_turbidity")


def clear_sky_index(time_s: np.ndarray, cloudiness: str, rng: np.random.Generator) -> np.ndarray:
    """Seeded stochastic clear-sky index of the direct beam, in [0, 1].

    Clouds pass as a Poisson process; each passage has an exponentially distributed
    duration, a uniformly drawn blocked fraction and linear edges of a few seconds to a
    minute — the fast transients that make ACUREX control hard. Overlapping clouds multiply.
    The passages are drawn over the span of ``time_s``: the same seed over another span
    (a run shortened with ``--end``, say) gives other clouds, not a part of the same ones.
    """
    preset = CLOUD_PRESETS[cloudiness]
    k = np.ones_like(np.asarray(time_s, dtype=float))
    rate = float(preset["events_per_hour"]) / 3600.0
    if rate == 0.0 or len(time_s) == 0:
        return k
    t0, t1 = float(time_s[0]), float(time_s[-1])
    n = rng.poisson(rate * (t1 - t0 + 3600.0))
    starts = rng.uniform(t0 - 1800.0, t1 + 1800.0, n)
    durations = rng.exponential(float(preset["mean_duration_s"]), n) + 10.0
    lo, hi = preset["depth"]  # type: ignore[misc]
    depths = rng.uniform(lo, hi, n)
    elo, ehi = preset["edge_s"]  # type: ignore[misc]
    edges = rng.uniform(elo, ehi, n)
    for s, d, depth, e in zip(starts, durations, depths, edges):
        rise = np.clip((time_s - s) / e, 0.0, 1.0)
        fall = np.clip((s + d + e - time_s) / e, 0.0, 1.0)
        k = k * (1.0 - depth * np.minimum(rise, fall))
    return k


def load_logged_profile(path: str | Path) -> pd.DataFrame:
    """Read a logged disturbance profile (CSV or parquet) into canonical column names.

    Returns a frame with ``time_s`` and whichever of ``irradiance_w_m2``, ``t_in_c`` and
    ``t_amb_c`` the file has (aliases in :data:`LOGGED_COLUMNS`).

    Raises
    ------
    DataError
        Missing ``time_s``, none of the known columns, non-numeric or non-finite values, or a
        time axis that does not increase.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"logged profile not found: {path}")
    if not path.is_file():
        raise DataError(f"logged profile {path} is not a file")
    try:
        frame = pd.read_parquet(path) if path.suffix.lower() in (".parquet", ".pq") else pd.read_csv(path)
    except Exception as exc:  # any reader failure is the file's: pandas raises many kinds
        raise DataError(f"{path}: not a readable table ({type(exc).__name__}: {exc})") from exc
    lower = {c.lower().strip(): c for c in frame.columns}
    if "time_s" not in lower:
        raise DataError(f"{path}: missing column 'time_s' (has {list(frame.columns)})")
    out = {"time_s": frame[lower["time_s"]]}
    for canonical, aliases in LOGGED_COLUMNS.items():
        for alias in aliases:
            if alias in lower:
                out[canonical] = frame[lower[alias]]
                break
    if len(out) == 1:
        raise DataError(
            f"{path}: none of the disturbance columns {sorted(LOGGED_COLUMNS)} found (has {list(frame.columns)})"
        )
    result = pd.DataFrame(out)
    for col in result.columns:
        values = pd.to_numeric(result[col], errors="coerce")
        bad = values.isna() | ~np.isfinite(values.to_numpy(dtype=float, na_value=np.nan))
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            raise DataError(f"{path}: column '{col}' has a non-numeric or non-finite value at row {i}: {result[col].iloc[i]!r}")
        result[col] = values.astype(float)
        check_plausible(col, result[col].to_numpy(), str(path))
    dt = np.diff(result["time_s"].to_numpy())
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise DataError(
            f"{path}: column 'time_s' must increase strictly; row {i + 1} ({result['time_s'].iloc[i + 1]}) "
            f"follows {result['time_s'].iloc[i]}"
        )
    return result


def make_profile(
    spec: WeatherSpec,
    date: str,
    time_s: np.ndarray,
    rng: np.random.Generator,
    site: sun.Site = sun.PSA,
) -> DisturbanceProfile:
    """Disturbances of ``date`` at the sample times ``time_s`` (seconds of the local day)."""
    time_s = np.asarray(time_s, dtype=float)
    times = sun.local_times(date, time_s, site)
    position = sun.solar_position(times, site)  # once, for both the incidence and the clear sky
    cos_inc = np.cos(sun.incidence_rad(times, site, position))
    dni = sun.clear_sky_dni_w_m2(times, site, spec.linke_turbidity, position) * clear_sky_index(
        time_s, spec.cloudiness, rng)
    irradiance = dni * cos_inc
    hours = (time_s - time_s[0]) / 3600.0
    t_in = spec.t_in_start_c + spec.t_in_rate_c_per_h * hours
    t_amb = spec.t_amb_mean_c + spec.t_amb_amplitude_c * np.cos(2 * np.pi * (time_s / 3600.0 - 16.0) / 24.0)
    if spec.logged_profile is not None:
        logged = load_logged_profile(spec.logged_profile)
        lt = logged["time_s"].to_numpy()
        if time_s[0] < lt[0] or time_s[-1] > lt[-1]:
            raise DataError(
                f"{spec.logged_profile}: logged time_s spans {lt[0]:.0f}..{lt[-1]:.0f} s but the scenario "
                f"needs {time_s[0]:.0f}..{time_s[-1]:.0f} s"
            )
        gaps = np.diff(lt)
        window = (lt[1:] >= time_s[0]) & (lt[:-1] <= time_s[-1])
        if np.any(gaps[window] > spec.max_gap_s):
            i = int(np.argmax(np.where(window, gaps, 0.0)))
            raise DataError(
                f"{spec.logged_profile}: gap of {gaps[i]:.0f} s after time_s={lt[i]:.0f} exceeds "
                f"max_gap_s={spec.max_gap_s:.0f}"
            )
        if "irradiance_w_m2" in logged:
            irradiance = np.interp(time_s, lt, logged["irradiance_w_m2"].to_numpy())
            irradiance = np.maximum(irradiance, 0.0) * (cos_inc if spec.logged_irradiance_is_dni else 1.0)
        if "t_in_c" in logged:
            t_in = np.interp(time_s, lt, logged["t_in_c"].to_numpy())
        if "t_amb_c" in logged:
            t_amb = np.interp(time_s, lt, logged["t_amb_c"].to_numpy())
    return DisturbanceProfile(time_s=time_s, irradiance_w_m2=irradiance, t_in_c=t_in, t_amb_c=t_amb)
