"""Closed-loop experiments by name: a scenario, a controller from the registry, optionally
wrapped in the diagnosing supervisor, run on the simulated plant.

This is where the world and the agents meet: the controller gets only what a controller
may know (its settings, the sample time); the exact-model bound alone is handed the
simulated plant and the day's true disturbances, which is what makes it a bound.

Examples
--------
>>> from dataclasses import replace
>>> from workbench.sim.scenarios import get_scenario
>>> scenario = replace(get_scenario("paper-5.1"), end="12:10")
>>> result = run_experiment(scenario, "pi-ff", seed=0)
>>> result.controller, len(result.signals)
('pi-ff', 40)
"""

from __future__ import annotations

from typing import Any, Mapping

from workbench.control.registry import EXACT_MODEL_BOUNDS, ControllerContext, make_controller
from workbench.diagnosis.supervisor import Supervisor
from workbench.diagnosis.supervisor_config import SupervisorConfig
from workbench.errors import ConfigError
from workbench.loop import Controller
from workbench.physics.field import NOMINAL_FIELD, FieldParameters
from workbench.physics.pump import ACUREX_PUMP, PumpConfig
from workbench.progress import ProgressCallback
from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
from workbench.sim.run_world import scenario_profile
from workbench.sim.runner import RunResult, run_scenario
from workbench.sim.scenarios import Scenario
from workbench.sim.plant_spec import PlantSpec
from workbench.validation import config_from_settings

__all__ = ["build_controller", "run_experiment"]


def build_controller(name: str, scenario: Scenario, seed: int, settings: Mapping[str, Any] | None = None,
                     diagnosis: bool = False, supervisor_settings: Mapping[str, Any] | None = None,
                     field: FieldParameters | None = None, pump: PumpConfig | None = None,
                     where: str = "options", plant: PlantSpec | None = None) -> Controller:
    """The controller ``name`` for a run of ``scenario`` with ``seed``.

    ``settings`` go to the controller's factory (:mod:`workbench.control.registry`);
    ``diagnosis`` wraps it in the :class:`~workbench.diagnosis.supervisor.Supervisor` with the
    shipped residual model and ``supervisor_settings`` (fields of
    :class:`~workbench.diagnosis.supervisor_config.SupervisorConfig`, ``"energy.threshold"``
    for a CUSUM's); errors name ``where``. ``field`` and ``plant`` describe the simulated
    field; only the oracle reads them (it is a bound, not an agent).
    """
    field = field or NOMINAL_FIELD
    pump = pump or ACUREX_PUMP
    bound = name in EXACT_MODEL_BOUNDS
    if bound and scenario.faults:
        raise ConfigError(f"the oracle (exact-model bound) needs a fault-free scenario; {scenario.name!r} has faults")
    if bound and plant is not None and not plant.is_nominal:
        raise ConfigError(f"the oracle (exact-model bound) models the nominal plant only; got plant {plant.name!r}")
    context = ControllerContext(
        sample_time_s=scenario.sample_time_s, pump=pump,
        plant=field if bound else None,
        disturbances=scenario_profile(scenario, seed) if bound else None,
        initial_reference_c=float(scenario.reference_c(scenario.times_s()[:1])[0]) if bound else None,
    )
    ctrl = make_controller(name, settings, context, where)
    if supervisor_settings and not diagnosis:
        raise ConfigError(f"{where}: supervisor settings need diagnosis = true (diagnosis on)")
    if diagnosis:
        config = config_from_settings(SupervisorConfig, supervisor_settings or {}, f"{where}: supervisor")
        ctrl = Supervisor.from_checkpoint(ctrl, shipped_checkpoint(DEFAULT_RESIDUAL_MODEL), config)
    return ctrl


def run_experiment(scenario: Scenario, controller: str | Controller | None = None, seed: int = 0,
                   diagnosis: bool = False, settings: Mapping[str, Any] | None = None,
                   field: FieldParameters | None = None, plant: PlantSpec | None = None,
                   pump: PumpConfig | None = None, progress: ProgressCallback | None = None) -> RunResult:
    """Run ``scenario`` with a controller by name (default the scenario's) or a controller
    object; ``diagnosis`` wraps either in the supervisor. ``field`` (the design), ``plant``
    (how this field differs from it, drawn from the seed) and ``pump`` describe the simulated
    world (default: as designed)."""
    if controller is None or isinstance(controller, str):
        ctrl = build_controller(controller or scenario.controller, scenario, seed, settings, diagnosis,
                                field=field, pump=pump, plant=plant)
    else:
        if settings:
            raise ConfigError("settings apply to a controller given by name, not to a controller object")
        ctrl = controller
        if diagnosis:
            ctrl = Supervisor.from_checkpoint(ctrl, shipped_checkpoint(DEFAULT_RESIDUAL_MODEL))
    return run_scenario(scenario, ctrl, seed, field, plant, pump, progress)
