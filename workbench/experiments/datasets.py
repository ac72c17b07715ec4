"""Simulated logged field days for training plant models (issue 3 item 5).

Each day is a random July-ish date with random clouds and inlet temperature, operated the
way a field operator would excite the plant for identification: the feedforward holds
operating points that change every 10–30 min within 200–290 °C, with flow steps of
±20 % on top every 2–8 min, inside the pump limits and with a safety override that raises
the flow above 295 °C. Days are written as MCAP logs and parquet tables, with a manifest
holding the seed, the configuration and a content hash.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import workbench
from workbench.control.base import ControlAction, Observation
from workbench.control.baselines import FeedforwardConfig
from workbench.experiments.runner import run_batch
from workbench.experiments.scenarios import Scenario
from workbench.io.atomic import atomic_directory
from workbench.io.mcap_log import write_mcap
from workbench.io.rundir import topics_for
from workbench.plant.weather import WeatherSpec


class ExcitationController:
    """Feedforward operating points plus random flow steps (open-loop identification).

    Parameters
    ----------
    seed : int
    sample_time_s : float
    target_range_c : (float, float)
        Range of the operating-point outlet temperatures [°C].
    """

    name = "excitation"

    def __init__(self, seed: int = 0, sample_time_s: float = 15.0, target_range_c: tuple[float, float] = (200.0, 290.0)) -> None:
        self.rng = np.random.default_rng(seed)
        self.ts = sample_time_s
        self.target_range_c = target_range_c
        self.ff = FeedforwardConfig()
        self._target_c = float(self.rng.uniform(*target_range_c))
        self._target_left = 0
        self._factor = 1.0
        self._factor_left = 0
        self._last: dict[str, float] = {}

    def _hold(self, name: str, value: float) -> float:
        if math.isfinite(value):
            self._last[name] = value
        return self._last.get(name, 0.0)

    def step(self, observation: Observation, reference_c: float) -> ControlAction:
        if self._target_left <= 0:
            self._target_c = float(self.rng.uniform(*self.target_range_c))
            self._target_left = int(self.rng.uniform(600, 1800) / self.ts)
        if self._factor_left <= 0:
            self._factor = float(self.rng.uniform(0.8, 1.2))
            self._factor_left = int(self.rng.uniform(120, 480) / self.ts)
        self._target_left -= 1
        self._factor_left -= 1
        irr = self._hold("irr", observation.irradiance_w_m2)
        t_in = self._hold("t_in", observation.t_in_c)
        t_amb = self._hold("t_amb", observation.t_amb_c)
        u = self.ff.flow_total_l_s(self._target_c, irr, t_in, t_amb) / self.ff.n_loops * self._factor
        if self._hold("t_out", observation.t_out_c) > 295.0:
            u *= 1.3
        u = min(max(u, 0.2), 1.2)
        return ControlAction(u, {"target_c": self._target_c, "flow_factor": self._factor})


def random_day(rng: np.random.Generator, index: int) -> Scenario:
    """A random identification day (date between 1 June and 15 September 2002)."""
    day = int(rng.integers(0, 107))
    date = str(np.datetime64("2002-06-01") + np.timedelta64(day, "D"))
    cloudiness = str(rng.choice(["clear", "scattered", "cloudy"], p=[0.4, 0.4, 0.2]))
    weather = WeatherSpec(
        cloudiness=cloudiness, t_in_start_c=float(rng.uniform(140.0, 190.0)),
        t_in_rate_c_per_h=float(rng.uniform(0.0, 8.0)), t_amb_mean_c=float(rng.uniform(22.0, 32.0)),
    )
    return Scenario(
        name=f"ident-day-{index:03d}", description=f"identification day {index} ({cloudiness})", date=date,
        start="11:00", end="17:00", reference=(("11:00", 250.0),), weather=weather, controller="excitation",
    )


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def make_dataset(days: int, seed: int, out_dir: str | Path, progress: bool = False, batch_size: int = 8) -> dict[str, Any]:
    """Simulate ``days`` identification days into ``out_dir``; return the manifest.

    Days are simulated ``batch_size`` at a time on one batched plant (the days do not
    depend on it).
    """
    if days < 1:
        raise ValueError(f"days must be >= 1, got {days}")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    plan = []
    for i in range(days):
        scenario = random_day(rng, i)
        plan.append((scenario, int(rng.integers(0, 2**31 - 1))))
    entries = []
    with atomic_directory(out_dir) as tmp, tqdm(total=days, desc="days", unit="day", disable=not progress) as bar:
        for first in range(0, days, batch_size):
            chunk = plan[first:first + batch_size]
            results = run_batch([sc for sc, _ in chunk], [ExcitationController(s, sc.sample_time_s) for sc, s in chunk],
                                [s for _, s in chunk])
            for i, (scenario, day_seed), result in zip(range(first, days), chunk, results):
                stem = f"day_{i:03d}"
                write_mcap(tmp / f"{stem}.mcap", result.signals, topics_for(list(result.signals.columns)),
                           scenario.date, metadata={"run": {"config": result.config}})
                result.signals.to_parquet(tmp / f"{stem}.parquet", index=False)
                entries.append({"stem": stem, "seed": day_seed, "scenario": scenario.to_dict(),
                                "samples": len(result.signals)})
                bar.update(1)
        files = {p.name: _sha256(p) for p in sorted(tmp.iterdir())}
        content = hashlib.sha256(json.dumps(files, sort_keys=True).encode()).hexdigest()
        manifest = {
            "kind": "workbench-dataset",
            "workbench_version": workbench.__version__,
            "seed": seed,
            "days": days,
            "sample_time_s": 15.0,
            "controller": "excitation",
            "columns_hint": {"inputs": ["flow_cmd_l_s", "irradiance_w_m2", "t_in_c"], "output": "t_out_c"},
            "entries": entries,
            "files": files,
            "content_hash": content,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest
