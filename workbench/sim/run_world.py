"""What a run draws from its seed: the weather, the plant and the instruments' noise.

A run of a scenario with a seed has three independent random streams, split from the seed:
the weather's (clouds), the instruments' (noise) and the plant draw's (how this field
differs from its design, :mod:`workbench.sim.plant_spec`), so that a plant drawn
differently leaves the clouds and the noise as they were. The runner and the tools that
need the same draws without running the loop (the fault-set manifest's plant, the exact
model bound's disturbances) take them from here.

Examples
--------
>>> from workbench.sim.plant_spec import PLANT_PRESETS
>>> from workbench.sim.scenarios import get_scenario
>>> profile = scenario_profile(get_scenario("paper-5.1"), seed=0)
>>> bool((profile.irradiance_w_m2 >= 0).all())
True
>>> draw_for_run(PLANT_PRESETS["nominal"], 0, 10).flow_meter_gain
1.0
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from workbench.physics.field import NOMINAL_FIELD
from workbench.signals import DisturbanceProfile
from workbench.sim.inlet import real_inlet_c
from workbench.sim.plant_spec import PLANT_PRESETS, PlantDraw, PlantSpec
from workbench.sim.scenarios import Scenario
from workbench.sim.sensors import SensorSuiteConfig
from workbench.sim.weather import make_profile

__all__ = ["plant_world", "draw_for_run", "scenario_profile"]


def _run_rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """The weather's, the instruments' and the plant draw's random generators of a run with
    ``seed`` (three independent streams: a plant drawn differently leaves clouds and noise)."""
    rng = np.random.default_rng(seed)
    weather_rng, sensor_rng, plant_rng = (np.random.default_rng(s) for s in rng.integers(0, 2**63 - 1, size=3))
    return weather_rng, sensor_rng, plant_rng


def plant_world(scenario: Scenario, seed: int, plant: PlantSpec,
                 n_loops: int) -> tuple[DisturbanceProfile, PlantDraw, SensorSuiteConfig, np.random.Generator]:
    """The disturbances, the drawn plant, its instruments and the instruments' generator of
    a run of ``scenario`` with ``seed`` on ``plant`` with ``n_loops`` loops."""
    weather_rng, sensor_rng, plant_rng = _run_rngs(seed)
    profile = make_profile(scenario.weather, scenario.date, scenario.times_s(), weather_rng)
    draw = plant.draw(plant_rng, n_loops)
    if draw.inlet == "real" and scenario.weather.logged_profile is None:  # a logged inlet is real already
        profile = replace(profile, t_in_c=real_inlet_c(profile.t_in_c, profile.time_s, plant_rng))
    return profile, draw, SensorSuiteConfig.for_plant(draw), sensor_rng


def draw_for_run(plant: PlantSpec, seed: int, n_loops: int) -> PlantDraw:
    """The plant a run with ``seed`` draws from ``plant`` (the draw :func:`~workbench.sim.runner.run_batch` makes)."""
    return plant.draw(_run_rngs(seed)[2], n_loops)


def scenario_profile(scenario: Scenario, seed: int, plant: PlantSpec | None = None) -> DisturbanceProfile:
    """The true disturbances at the samples of a run of ``scenario`` with ``seed`` on ``plant``
    (default nominal): the same clouds, inlet and ambient temperatures as :func:`run_scenario`
    gives the plant (before any process fault)."""
    plant = plant or PLANT_PRESETS["nominal"]
    return plant_world(scenario, seed, plant, NOMINAL_FIELD.n_loops)[0]
