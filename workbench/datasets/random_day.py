"""Random days: one rule for drawing the date, start, weather and set point of a scenario.

Identification sets, fault sets and campaigns all draw their days here, each with its own
:class:`DayDistribution`. The draws are made in one fixed order (date, start, cloudiness,
inlet start, inlet drift, ambient mean, reference), each only if the distribution asks for
it, so a distribution's days depend on its seed alone.

Examples
--------
>>> import numpy as np
>>> from workbench.sim.scenarios import get_scenario
>>> days = DayDistribution(date_from="2002-07-01", date_to="2002-07-31", t_in_start_c=(150.0, 185.0))
>>> day = draw_day(np.random.default_rng(0), days, get_scenario("cloudy-day"), name="day-{index}", index=3)
>>> day.name, day.date[:7], 150.0 <= day.weather.t_in_start_c <= 185.0
('day-3', '2002-07', True)
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from workbench.errors import ConfigError
from workbench.sim.scenarios import Scenario

__all__ = ["CLOUDINESS", "DayDistribution", "draw_day"]

#: The cloud presets a day may draw, in the order of ``cloudiness_p``.
CLOUDINESS = ("clear", "scattered", "cloudy")


def _pair(name: str, value: tuple[float, float] | None) -> None:
    if value is None:
        return
    lo, hi = value
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ConfigError(f"DayDistribution.{name} must be an increasing pair of finite numbers, got {value!r}")


@dataclass(frozen=True)
class DayDistribution:
    """What is drawn for a random day; None keeps the template scenario's value.

    Attributes
    ----------
    date_from, date_to : str
        ISO dates bounding the date (inclusive), drawn uniformly.
    start_minute : (int, int) or None
        Local start [minutes of the day], drawn uniformly in [lo, hi).
    duration_min : int or None
        Length of a day with a drawn start [min] (needed with ``start_minute``).
    cloudiness_p : (float, float, float) or None
        Probabilities of the clear, scattered and cloudy presets.
    t_in_start_c, t_in_rate_c_per_h, t_amb_mean_c : (float, float) or None
        Uniform ranges of the synthetic inlet at the start [°C], its drift [°C/h] and the
        ambient mean [°C].
    reference_level_c : (float, float) or None
        One set point for the whole day [°C], drawn uniformly.
    reference_jitter_c : float or None
        Each of the template's set points plus U(−j, j) [°C], rounded to 0.5 °C and at most
        15 °C below the outlet limit.
    """

    date_from: str = "2002-06-01"
    date_to: str = "2002-09-15"
    start_minute: tuple[int, int] | None = None
    duration_min: int | None = None
    cloudiness_p: tuple[float, float, float] | None = None
    t_in_start_c: tuple[float, float] | None = None
    t_in_rate_c_per_h: tuple[float, float] | None = None
    t_amb_mean_c: tuple[float, float] | None = None
    reference_level_c: tuple[float, float] | None = None
    reference_jitter_c: float | None = None

    def __post_init__(self) -> None:
        try:
            span = int((np.datetime64(self.date_to) - np.datetime64(self.date_from)) / np.timedelta64(1, "D"))
        except ValueError as exc:
            raise ConfigError(f"DayDistribution dates must be ISO dates, got {self.date_from!r}, {self.date_to!r}") from exc
        if span < 0:
            raise ConfigError(f"DayDistribution.date_to ({self.date_to}) is before date_from ({self.date_from})")
        if (self.start_minute is None) != (self.duration_min is None):
            raise ConfigError("DayDistribution.start_minute and duration_min go together")
        if self.start_minute is not None:
            lo, hi = self.start_minute
            if not (0 <= lo < hi and hi + self.duration_min <= 24 * 60):  # type: ignore[operator]
                raise ConfigError(f"DayDistribution.start_minute {self.start_minute} with duration_min "
                                  f"{self.duration_min} does not fit in a day")
        if self.cloudiness_p is not None and (len(self.cloudiness_p) != len(CLOUDINESS)
                                              or abs(sum(self.cloudiness_p) - 1.0) > 1e-9
                                              or min(self.cloudiness_p) < 0):
            raise ConfigError(f"DayDistribution.cloudiness_p must be {len(CLOUDINESS)} probabilities summing to 1, "
                              f"got {self.cloudiness_p!r}")
        for name in ("t_in_start_c", "t_in_rate_c_per_h", "t_amb_mean_c", "reference_level_c"):
            _pair(name, getattr(self, name))
        if self.reference_jitter_c is not None and not (np.isfinite(self.reference_jitter_c)
                                                        and self.reference_jitter_c >= 0):
            raise ConfigError(f"DayDistribution.reference_jitter_c must be >= 0, got {self.reference_jitter_c!r}")
        if self.reference_level_c is not None and self.reference_jitter_c is not None:
            raise ConfigError("DayDistribution: reference_level_c and reference_jitter_c exclude each other")

    @property
    def n_dates(self) -> int:
        """Dates the day may fall on [-]."""
        return int((np.datetime64(self.date_to) - np.datetime64(self.date_from)) / np.timedelta64(1, "D")) + 1


def _clock(minutes: int) -> str:
    return f"{minutes // 60:02d}:{minutes % 60:02d}"


def draw_day(rng: np.random.Generator, days: DayDistribution, template: Scenario, name: str,
             description: str | None = None, index: int = 0) -> Scenario:
    """One random day: ``template`` with what ``days`` draws replaced.

    ``name`` and ``description`` are formatted with ``index``, ``cloudiness`` and
    ``template`` (the template's name), e.g. ``"case-{index:05d}"``.
    """
    date = str(np.datetime64(days.date_from) + np.timedelta64(int(rng.integers(0, days.n_dates)), "D"))
    changes: dict = {"date": date}
    start = template.start
    if days.start_minute is not None:
        start_min = int(rng.integers(*days.start_minute))
        start = _clock(start_min)
        changes.update(start=start, end=_clock(start_min + int(days.duration_min)))  # type: ignore[arg-type]
    weather: dict = {}
    if days.cloudiness_p is not None:
        weather["cloudiness"] = str(rng.choice(list(CLOUDINESS), p=list(days.cloudiness_p)))
    for field_name in ("t_in_start_c", "t_in_rate_c_per_h", "t_amb_mean_c"):
        bounds = getattr(days, field_name)
        if bounds is not None:
            weather[field_name] = float(rng.uniform(*bounds))
    changes["weather"] = replace(template.weather, **weather)
    if days.reference_level_c is not None:
        changes["reference"] = ((start, float(rng.uniform(*days.reference_level_c))),)
    elif days.reference_jitter_c is not None:
        top = template.t_out_max_c - 15.0
        j = days.reference_jitter_c
        changes["reference"] = tuple((t, float(min(top, round(2 * (v + rng.uniform(-1, 1) * j)) / 2)))
                                     for t, v in template.reference)
    fmt = {"index": index, "cloudiness": changes["weather"].cloudiness, "template": template.name}
    changes["name"] = name.format(**fmt)
    if description is not None:
        changes["description"] = description.format(**fmt)
    return replace(template, **changes)
