"""Simulated logged field days for training plant models.

Each day is a random July-ish date with random clouds and inlet temperature, operated the
way a field operator would excite the plant for identification: the feedforward holds
operating points that change every 10–30 min within 200–290 °C, with flow steps of
±20 % on top every 2–8 min, inside the pump limits and with a safety override that raises
the flow above 295 °C. Days are written as MCAP logs and parquet tables, with a manifest
holding the seed, the configuration and a content hash.

Examples
--------
>>> import numpy as np
>>> day = identification_day(np.random.default_rng(2002), 0)
>>> day.name, day.start, day.end
('ident-day-000', '11:00', '17:00')
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from workbench.control.baselines import FeedforwardConfig
from workbench.datasets.random_day import DayDistribution, draw_day
from workbench.errors import ConfigError
from workbench.io.atomic import atomic_directory
from workbench.io.manifest import file_sha256, write_manifest
from workbench.io.mcap_log import topics_for, write_mcap
from workbench.loop import ControlAction, Observation
from workbench.progress import ProgressCallback, report
from workbench.signals import HeldReadings
from workbench.sim.plant_spec import PLANT_PRESETS, PlantSpec
from workbench.sim.runner import run_batch
from workbench.sim.scenarios import Scenario

__all__ = ["IDENTIFICATION_DAYS", "ExcitationController", "identification_day", "make_dataset"]

#: The identification days: 1 June to 15 September 2002, 11:00 to 17:00.
IDENTIFICATION_DAYS = DayDistribution(date_from="2002-06-01", date_to="2002-09-15", cloudiness_p=(0.4, 0.4, 0.2),
                                      t_in_start_c=(140.0, 190.0), t_in_rate_c_per_h=(0.0, 8.0),
                                      t_amb_mean_c=(22.0, 32.0))
_IDENT_TEMPLATE = Scenario(name="ident-day", description="identification day", date="2002-06-01", start="11:00",
                           end="17:00", reference=(("11:00", 250.0),), controller="excitation")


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
        self._held = HeldReadings("ExcitationController")

    def _hold(self, name: str, value: float) -> float:
        return self._held.hold(name, value, default=0.0)

    def step(self, observation: Observation, reference_c: float) -> ControlAction:
        """The flow of the current operating point and flow step [l/s per loop]."""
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


def identification_day(rng: np.random.Generator, index: int) -> Scenario:
    """A random identification day of :data:`IDENTIFICATION_DAYS`."""
    return draw_day(rng, IDENTIFICATION_DAYS, _IDENT_TEMPLATE, name="ident-day-{index:03d}",
                    description="identification day {index} ({cloudiness})", index=index)


def make_dataset(days: int, seed: int, out_dir: str | Path, batch_size: int = 8,
                 progress: ProgressCallback | None = None, plant: PlantSpec | None = None) -> dict[str, Any]:
    """Simulate ``days`` identification days into ``out_dir``; return the manifest.

    Days are simulated ``batch_size`` at a time on one batched plant (the days do not
    depend on it), each on a plant drawn from ``plant`` (default nominal) and its seed.
    ``progress(days done, days)``.
    """
    plant = plant or PLANT_PRESETS["nominal"]
    for name, value in (("days", days), ("batch_size", batch_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    plan = []
    for i in range(days):
        scenario = identification_day(rng, i)
        plan.append((scenario, int(rng.integers(0, 2**31 - 1))))
    entries = []
    with atomic_directory(out_dir, marker="make-dataset") as tmp:
        for first in range(0, days, batch_size):
            chunk = plan[first:first + batch_size]
            results = run_batch([sc for sc, _ in chunk], [ExcitationController(s, sc.sample_time_s) for sc, s in chunk],
                                [s for _, s in chunk], plant=plant)
            for i, (scenario, day_seed), result in zip(range(first, days), chunk, results):
                stem = f"day_{i:03d}"
                write_mcap(tmp / f"{stem}.mcap", result.signals, topics_for(list(result.signals.columns)),
                           scenario.date, metadata={"run": {"config": result.config}})
                result.signals.to_parquet(tmp / f"{stem}.parquet", index=False)
                entries.append({"stem": stem, "seed": day_seed, "scenario": scenario.to_dict(),
                                "plant": result.config["plant"], "samples": len(result.signals)})
            report(progress, len(entries), days)
        files = {p.name: file_sha256(p) for p in sorted(tmp.iterdir())}
        content = hashlib.sha256(json.dumps(files, sort_keys=True).encode()).hexdigest()
        manifest = write_manifest(tmp, "workbench-dataset", {
            "seed": seed, "days": days, "sample_time_s": 15.0, "controller": "excitation", "plant": plant.to_dict(),
            "columns_hint": {"inputs": ["flow_cmd_l_s", "irradiance_w_m2", "t_in_c"], "output": "t_out_c"},
            "entries": entries, "files": files,
        }, content_hash=content)
    return manifest
