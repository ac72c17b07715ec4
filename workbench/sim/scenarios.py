"""Scenarios as data: the paper's three field experiments and a cloudy day.

A :class:`Scenario` says *what* happens — date, local start and end, reference steps,
weather, faults, default controller — and nothing of how; one runner
(:mod:`workbench.sim.runner`) executes any of them. Scenarios round-trip through
plain dicts (JSON), so users can write their own files.

The paper (Cardoso et al.) gives the dates and the fault times; it does not tabulate its
reference profiles, so these are steps in the 200–300 °C band like those of its figures.

Examples
--------
>>> s = get_scenario("paper-5.3")
>>> s.date, len(s.times_s()), len(s.faults)
('2002-07-31', 960, 5)
>>> Scenario.from_dict(s.to_dict()) == s
True
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import ConfigError, DataError
from workbench.signals import clock_s
from workbench.sim.fault_schedule import paper_5_3_faults
from workbench.sim.faults import Fault, OpticalEfficiencyLoss, fault_from_dict
from workbench.sim.weather import WeatherSpec
from workbench.validation import check_keys, require_range

__all__ = ["Scenario", "SCENARIOS", "get_scenario"]


@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment.

    Attributes
    ----------
    name : str
    description : str
    date : str
        ISO date of the day (local, Europe/Madrid).
    start, end : str
        Local clock times 'HH:MM' of the first sample and the end of the run.
    reference : tuple of (str, float)
        Outlet temperature reference steps: (local clock time, value [°C]); the first must be
        at or before ``start``.
    weather : WeatherSpec
    faults : tuple of Fault
    controller : str
        Default controller name.
    sample_time_s : float
        Ts [s]; 15 s in the field tests.
    t_out_max_c : float
        Outlet limit [°C] that must never be exceeded (305 °C for the oil).
    valve_plan : tuple of (str, int)
        Valve operations the operators announce: (local clock time, count of loops open from
        then). The agents are told the next one ahead (:attr:`workbench.loop.Observation.loops_open_next`),
        as they are told the set-point programme; the plan moves no valve (the faults do: a
        ``LoopDisconnection`` reconnects its loops at its end).
    """

    name: str
    description: str
    date: str
    start: str
    end: str
    reference: tuple[tuple[str, float], ...]
    weather: WeatherSpec = WeatherSpec()
    faults: tuple[Fault, ...] = ()
    controller: str = "pi-ff"
    sample_time_s: float = 15.0
    t_out_max_c: float = 305.0
    valve_plan: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        for name in ("name", "description", "date", "start", "end", "controller"):
            if not isinstance(getattr(self, name), str):
                raise ConfigError(f"Scenario.{name} must be text, got {getattr(self, name)!r}")
        try:
            np.datetime64(self.date, "D")
        except ValueError as exc:
            raise ConfigError(f"Scenario.date must be an ISO date (YYYY-MM-DD), got {self.date!r}") from exc
        start, end = clock_s(self.start), clock_s(self.end)
        if end <= start:
            raise ConfigError(f"Scenario.end ({self.end}) must be after start ({self.start})")
        require_range(self, "sample_time_s", 0.0, 3600.0, low_open=True)
        require_range(self, "t_out_max_c", 0.0, 450.0, low_open=True)
        if not self.reference:
            raise ConfigError("Scenario.reference needs at least one (time, value) step")
        times = [clock_s(t) for t, _ in self.reference]
        if times[0] > start:
            raise ConfigError(f"Scenario.reference starts at {self.reference[0][0]}, after the run start {self.start}")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ConfigError(f"Scenario.reference times must increase, got {[t for t, _ in self.reference]}")
        for t, v in self.reference:
            if not (math.isfinite(v) and 0 < v < self.t_out_max_c):
                raise ConfigError(f"Scenario.reference value at {t} must be in (0, {self.t_out_max_c}) °C, got {v!r}")
        plan_times = [clock_s(t) for t, _ in self.valve_plan]
        if any(b <= a for a, b in zip(plan_times, plan_times[1:])):
            raise ConfigError(f"Scenario.valve_plan times must increase, got {[t for t, _ in self.valve_plan]}")
        for t, n in self.valve_plan:
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise ConfigError(f"Scenario.valve_plan count at {t} must be a count of loops >= 0, got {n!r}")

    @property
    def start_s(self) -> float:
        return clock_s(self.start)

    @property
    def end_s(self) -> float:
        return clock_s(self.end)

    def times_s(self) -> np.ndarray:
        """Sample times, seconds of the local day."""
        n = int(math.floor((self.end_s - self.start_s) / self.sample_time_s))
        return self.start_s + self.sample_time_s * np.arange(n)

    def reference_c(self, time_s: np.ndarray) -> np.ndarray:
        """Reference [°C] at the given times (piecewise constant)."""
        times = np.array([clock_s(t) for t, _ in self.reference])
        values = np.array([v for _, v in self.reference])
        idx = np.searchsorted(times, np.asarray(time_s, dtype=float), side="right") - 1
        return values[np.clip(idx, 0, len(values) - 1)]

    def next_valve_operation(self, time_s: float) -> tuple[float, int] | None:
        """The first operation of :attr:`valve_plan` after ``time_s`` [s of day]: (time [s of
        day], loops open from then), or None.

        Examples
        --------
        >>> get_scenario("paper-5.3").next_valve_operation(clock_s("13:00"))
        (49980.0, 10)
        """
        for t, n in self.valve_plan:
            if clock_s(t) > time_s:
                return clock_s(t), n
        return None

    def reference_step_times_s(self) -> list[float]:
        """Times of the reference steps after the first [s of day]."""
        return [clock_s(t) for t, _ in self.reference[1:]]

    # Serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data (JSON); :meth:`from_dict` reads it back."""
        return {
            "name": self.name,
            "description": self.description,
            "date": self.date,
            "start": self.start,
            "end": self.end,
            "reference": [[t, v] for t, v in self.reference],
            "weather": asdict(self.weather),
            "faults": [f.to_dict() for f in self.faults],
            "controller": self.controller,
            "sample_time_s": self.sample_time_s,
            "t_out_max_c": self.t_out_max_c,
            "valve_plan": [[t, n] for t, n in self.valve_plan],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Scenario":
        """Build a scenario from a dict; unknown keys are errors."""
        if not isinstance(data, dict):
            raise ConfigError(f"a scenario must be a table of keys, got {type(data).__name__}")
        check_keys(cls, data, "scenario")
        d = dict(data)
        weather = d.get("weather", {})
        if not isinstance(weather, dict):
            raise ConfigError(f"scenario weather must be a table of WeatherSpec keys, got {weather!r}")
        check_keys(WeatherSpec, weather, "scenario weather")
        d["weather"] = WeatherSpec(**weather)
        reference = d.get("reference", ())
        if not (isinstance(reference, (list, tuple)) and all(
                isinstance(step, (list, tuple)) and len(step) == 2 and isinstance(step[1], (int, float))
                and not isinstance(step[1], bool) for step in reference)):
            raise ConfigError(f"scenario reference must be a list of [\"HH:MM\", value °C] steps, got {reference!r}")
        d["reference"] = tuple((str(t), float(v)) for t, v in reference)
        plan = d.get("valve_plan", ())
        if not (isinstance(plan, (list, tuple)) and all(isinstance(op, (list, tuple)) and len(op) == 2
                                                        and isinstance(op[0], str) for op in plan)):
            raise ConfigError(f"scenario valve_plan must be a list of [\"HH:MM\", loops open] operations, got {plan!r}")
        d["valve_plan"] = tuple((t, n) for t, n in plan)
        faults = d.get("faults", ())
        if not (isinstance(faults, (list, tuple)) and all(isinstance(f, dict) for f in faults)):
            raise ConfigError(f"scenario faults must be a list of fault tables, got {faults!r}")
        d["faults"] = tuple(fault_from_dict(f) for f in faults)
        scenario = cls(**d)
        for fault in scenario.faults:  # in a file, a fault outside the run is a mistake of its times
            if fault.start_s >= scenario.end_s or fault.end_s <= scenario.start_s:
                raise ConfigError(f"scenario faults: {fault.label} from {fault.start_s:.0f} to {fault.end_s:.0f} s of "
                                  f"day lies outside the run ({scenario.start_s:.0f} to {scenario.end_s:.0f} s): it "
                                  "would start after the run ends or end before it starts")
        return scenario


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            name="paper-5.1",
            description="Paper experiment 5.1 (17 July 2002): adaptive NMPC on a clear day, reference steps",
            date="2002-07-17",
            start="12:00",
            end="16:00",
            reference=(("12:00", 240.0), ("12:40", 260.0), ("13:30", 280.0), ("14:20", 250.0), ("15:10", 270.0)),
            weather=WeatherSpec(cloudiness="clear", t_in_start_c=165.0),
        ),
        Scenario(
            name="paper-5.2",
            description="Paper experiment 5.2 (23 July 2002): adaptive NMPC with offset compensation",
            date="2002-07-23",
            start="12:00",
            end="16:00",
            reference=(("12:00", 250.0), ("12:50", 270.0), ("13:40", 240.0), ("14:30", 265.0), ("15:20", 280.0)),
            weather=WeatherSpec(cloudiness="scattered", t_in_start_c=170.0),
        ),
        Scenario(
            name="paper-5.3",
            description=(
                "Paper experiment 5.3 (31 July 2002): loops 6 and 4 disconnected 13:03/13:07 to 13:53, inlet "
                "perturbation 14:36-15:03, outlet sensor +10 °C 15:10 (16 min), inlet sensor +10 °C 15:37 (9 min)"
            ),
            date="2002-07-31",
            start="12:30",
            end="16:30",
            reference=(("12:30", 255.0), ("14:10", 265.0)),
            weather=WeatherSpec(cloudiness="clear", t_in_start_c=170.0),
            faults=paper_5_3_faults(),
            valve_plan=(("13:53", 10),),  # the operators reconnect loops 4 and 6
        ),
        Scenario(
            name="soiling-event",
            description=("A clear day on which the optical efficiency of every loop falls 10 % at 12:00 and "
                         "stays down (dust storm, defocused mirrors): what online adaptation is for"),
            date="2002-07-17",
            start="11:00",
            end="15:00",
            reference=(("11:00", 250.0), ("13:30", 265.0)),
            weather=WeatherSpec(cloudiness="clear", t_in_start_c=165.0),
            faults=(OpticalEfficiencyLoss(start_s=clock_s("12:00"), duration_s=3 * 3600.0, factor=0.9),),
        ),
        Scenario(
            name="cloudy-day",
            description="A cloudy July day with frequent fast cloud passages (robustness check)",
            date="2002-07-20",
            start="12:00",
            end="16:00",
            reference=(("12:00", 250.0), ("13:00", 265.0), ("14:30", 245.0)),
            weather=WeatherSpec(cloudiness="cloudy", t_in_start_c=165.0),
        ),
    )
}


def get_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or one read from a JSON file."""
    if name_or_path in SCENARIOS:
        return SCENARIOS[name_or_path]
    path = Path(name_or_path)
    if path.suffix == ".json" and path.exists():
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise DataError(f"{path}: not valid JSON ({exc})") from exc
        return Scenario.from_dict(data)
    raise ConfigError(f"unknown scenario {name_or_path!r}; built-in: {sorted(SCENARIOS)} (or a .json file)")
