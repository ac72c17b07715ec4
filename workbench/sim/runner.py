"""The closed-loop runner: one loop that composes plant, faults, sensors, controller and pump.

Each sample k at time t_k:

1. disturbances d(k) from the scenario's profile; parameter/process faults act on them;
2. the instruments read the plant's true outputs; sensor faults act on the readings;
3. ``controller.step(observation, r(k)) -> u(k)`` (flow per loop, all-loops-open basis, and
   the share of the collectors kept focused, which scales their optical efficiency);
4. the pump saturates and rate-limits the command N_LOOPS·u(k); actuator faults act on the
   flow it delivers;
5. ``plant.step(...)`` integrates the field PDE over [t_k, t_k + Ts].

The controller is any object with the step signature of :mod:`workbench.loop`; the runner
knows no controller by name (:mod:`workbench.experiments.closed_loop` builds them). In a
batch (:func:`run_batch`), step 3 is :func:`workbench.loop.step_all`: the controllers of a
class with ``step_batch`` (the adaptive MPC's dual filters) step together.

Row k of the result holds what was true and measured at t_k and what was decided then;
``sample_wall_ms`` is the wall time of the whole sample (steps 1–5; in a batch, the run's
own work plus its even shares of the batched controller and plant steps).

Examples
--------
>>> from dataclasses import replace
>>> from workbench.loop import ControlAction
>>> from workbench.sim.scenarios import get_scenario
>>> class Constant:
...     name = "constant"
...     def step(self, observation, reference_c):
...         return ControlAction(0.6)
>>> scenario = replace(get_scenario("paper-5.1"), end="12:05")
>>> result = run_scenario(scenario, Constant(), seed=0)
>>> len(result.signals), float(result.signals["flow_total_l_s"].iloc[-1])
(20, 6.0)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import pandas as pd

from workbench._version import __version__
from workbench.errors import ConfigError, DivergenceError
from workbench.loop import ControlAction, Controller, Observation, Reference, describe_controller, step_all
from workbench.parallel import torch_threads
from workbench.physics.field import NOMINAL_FIELD, FieldParameters
from workbench.physics.pump import ACUREX_PUMP, PumpConfig
from workbench.physics.steady_state import steady_flow_in_pump_range
from workbench.progress import ProgressCallback, report
from workbench.sim.fault_schedule import FaultSchedule
from workbench.sim.faults import ProcessInputs
from workbench.sim.field import AcurexField
from workbench.sim.metrics import compute_metrics
from workbench.sim.pump import Pump
from workbench.sim.scenarios import Scenario
from workbench.sim.plant_spec import PLANT_PRESETS, PlantSpec
from workbench.sim.run_world import plant_world
from workbench.sim.sensors import SensorSuite

__all__ = ["TRUE_COLUMNS", "RunResult", "wall_time_columns", "run_scenario", "run_batch"]


#: Column of the true (unfaulted, noise-free) value of each measured signal.
TRUE_COLUMNS = {
    "t_out_c": "t_out_true_c",
    "t_in_c": "t_in_true_c",
    "irradiance_w_m2": "irradiance_true_w_m2",
    "t_amb_c": "t_amb_true_c",
    "flow_l_s": "flow_true_l_s",
}


def wall_time_columns(signals: pd.DataFrame) -> list[str]:
    """The columns that hold wall-clock timings (``*_ms``): the only ones that differ between
    two runs of the same scenario, controller and seed."""
    return [c for c in signals.columns if c.endswith("_ms")]


@dataclass
class RunResult:
    """Everything a run produced.

    Attributes
    ----------
    scenario : Scenario
    controller : str
    seed : int
    signals : DataFrame, one row per sample (see module docstring)
    metrics : dict of float
    config : dict, JSON-serialisable description of the run (for logs and metadata)
    """

    scenario: Scenario
    controller: str
    seed: int
    signals: pd.DataFrame
    metrics: dict[str, float]
    config: dict[str, Any] = field(default_factory=dict)


def run_scenario(
    scenario: Scenario,
    controller: Controller,
    seed: int = 0,
    params: FieldParameters | None = None,
    plant: PlantSpec | None = None,
    pump: PumpConfig | None = None,
    progress: ProgressCallback | None = None,
) -> RunResult:
    """Run ``scenario`` in closed loop with ``controller``.

    The seed fixes clouds, measurement noise and the draw of the plant. The field starts in
    the steady state of the first reference at the start flow of the plant (the nominal plant:
    exactly that steady state, as after the morning start-up). ``params`` (the field's design),
    ``plant`` (how this field differs from it, :mod:`workbench.sim.plant_spec`) and ``pump``
    describe the simulated plant (default: as designed); ``progress(k, K)`` is called after
    each sample.
    """
    return run_batch([scenario], [controller], [seed], params, plant, pump, progress)[0]


def run_batch(
    scenarios: Sequence[Scenario],
    controllers: Sequence[Controller],
    seeds: Sequence[int],
    params: FieldParameters | None = None,
    plant: PlantSpec | Sequence[PlantSpec] | None = None,
    pump: PumpConfig | None = None,
    progress: ProgressCallback | None = None,
) -> list[RunResult]:
    """Run several scenarios at once, each on its own field of one batched plant.

    Every run keeps its own weather, instruments, faults, controller and pump; only the
    PDE integration is vectorised over the fields, and controllers of a class with
    ``step_batch`` step together (:func:`workbench.loop.step_all`). A field's trajectory does
    not depend on the batch (see :func:`workbench.physics.distributed.advance`), so each
    result equals :func:`run_scenario` of the same scenario, controller and seed: exactly,
    and to rounding (about 1e-12 relative) for controllers stepped together, whose batched
    products sum in another order. The scenarios must share
    the sample time and the number of samples. ``plant`` is one description for every run,
    or one per run; each run draws its plant from its own seed.

    The loop runs with one torch thread (:func:`workbench.parallel.torch_threads`): the
    controllers' and the diagnosis' filters and models are recurrences of tiny tensor
    operations, which a second thread slows down (several times over when the cores are
    busy), and a run then computes the same in a campaign worker, which has one thread.
    """
    with torch_threads(1):
        return _run_batch(scenarios, controllers, seeds, params, plant, pump, progress)


def _run_batch(
    scenarios: Sequence[Scenario],
    controllers: Sequence[Controller],
    seeds: Sequence[int],
    params: FieldParameters | None,
    plant: PlantSpec | Sequence[PlantSpec] | None,
    pump: PumpConfig | None,
    progress: ProgressCallback | None,
) -> list[RunResult]:
    """The body of :func:`run_batch`, in whatever torch threading its caller has set."""
    n = len(scenarios)
    if n == 0:
        raise ValueError("run_batch needs at least one scenario")
    if len(controllers) != n or len(seeds) != n:
        raise ValueError(f"run_batch: {n} scenarios but {len(controllers)} controllers and {len(seeds)} seeds")
    ts = scenarios[0].sample_time_s
    n_samples = len(scenarios[0].times_s())
    for sc in scenarios:
        if sc.sample_time_s != ts or len(sc.times_s()) != n_samples:
            raise ConfigError(
                f"run_batch: scenario {sc.name!r} has Ts={sc.sample_time_s} s and {len(sc.times_s())} samples; "
                f"the batch needs Ts={ts} s and {n_samples} samples"
            )
    params = params or NOMINAL_FIELD
    pump_config = pump or ACUREX_PUMP
    plants = _per_run(plant, n)
    runs = [
        _FieldRun(sc, ctrl, seed, params, spec, pump_config)
        for sc, ctrl, seed, spec in zip(scenarios, controllers, seeds, plants)
    ]
    # the steady flows of the first set points, for all runs in one batched solve
    q0 = steady_flow_in_pump_range(params, pump_config, [r.profile.irradiance_w_m2[0] for r in runs],
                                   [r.profile.t_in_c[0] for r in runs], [r.profile.t_amb_c[0] for r in runs],
                                   [r.reference[0] for r in runs])
    for r, q in zip(runs, q0):
        r.start(float(q))
    field_plant = AcurexField(params, batch_size=n)
    field_plant.set_steady_state(
        [r.profile.irradiance_w_m2[0] for r in runs], [r.profile.t_in_c[0] for r in runs],
        [r.profile.t_amb_c[0] for r in runs], [r.q_start for r in runs],
    )
    heat_loss = _stack_loops([r.draw.loop_array("heat_loss_factor") for r in runs], params.n_loops)
    share = _stack_loops([r.draw.loop_array("loop_flow_share_factor") for r in runs], params.n_loops)
    t_out = field_plant.t_fluid_c[:, 0, -1].copy()
    loop_out = field_plant.t_fluid_c[:, :, -1].copy()
    power = np.zeros(n)
    for k in range(n_samples):
        seen = [r.observe(k, float(t_out[i]), loop_out[i], float(power[i])) for i, r in enumerate(runs)]
        started = time.perf_counter()
        actions = step_all([r.ctrl for r in runs], [o for o, _ in seen], [ref for _, ref in seen])
        control_share_ms = (time.perf_counter() - started) * 1e3 / n  # the controllers' step, shared evenly
        inputs = [r.act(k, action, control_share_ms) for r, action in zip(runs, actions)]
        started = time.perf_counter()
        out = field_plant.step(
            [u.flow_total_l_s for u in inputs], [u.irradiance_w_m2 for u in inputs], [u.t_in_c for u in inputs],
            [u.t_amb_c for u in inputs], loop_open=np.stack([u.loop_open for u in inputs]),
            optical_factor=np.stack([u.optical_factor for u in inputs]), dt_s=ts,
            heat_loss_factor=heat_loss, flow_share=share,
        )
        plant_share_ms = (time.perf_counter() - started) * 1e3 / n
        for r in runs:  # a sample's wall time includes its field's share of the plant step
            r.rows[-1]["sample_wall_ms"] += plant_share_ms
        t_out, loop_out, power = out.t_out_c, out.loop_t_out_c, out.power_w
        bad = ~np.isfinite(t_out)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DivergenceError(
                f"plant outlet temperature of {scenarios[i].name!r} became {t_out[i]} at "
                f"t={runs[i].times[k] + ts:.0f} s"
            )
        report(progress, k + 1, n_samples)
    return [r.result() for r in runs]


def _per_run(plant: PlantSpec | Sequence[PlantSpec] | None, n: int) -> list[PlantSpec]:
    """One plant description per run."""
    if plant is None or isinstance(plant, PlantSpec):
        return [plant or PLANT_PRESETS["nominal"]] * n
    plants = list(plant)
    if len(plants) != n:
        raise ValueError(f"run_batch: {n} scenarios but {len(plants)} plant descriptions")
    return plants


def _stack_loops(arrays: list[np.ndarray | None], n_loops: int) -> np.ndarray | None:
    """(B, L) of per-loop arrays, None where every run has the nominal value (bit-for-bit path)."""
    if all(a is None for a in arrays):
        return None
    return np.stack([np.ones(n_loops) if a is None else a for a in arrays])


@dataclass
class _PlantInputs:
    flow_total_l_s: float
    irradiance_w_m2: float
    t_in_c: float
    t_amb_c: float
    loop_open: np.ndarray
    optical_factor: np.ndarray


class _FieldRun:
    """One scenario's loop around its field: disturbances, faults, instruments, controller, pump."""

    def __init__(self, scenario: Scenario, controller: Controller, seed: int,
                 params: FieldParameters, plant: PlantSpec, pump: PumpConfig) -> None:
        self.scenario = scenario
        self.seed = seed
        self.params = params
        self.pump_config = pump
        self.ts = scenario.sample_time_s
        if not callable(getattr(controller, "step", None)):
            raise TypeError(f"the runner needs a controller object with a step method, got {controller!r}")
        ctrl = controller
        self.ctrl = ctrl
        self.times = scenario.times_s()
        if len(self.times) < 2:
            raise ConfigError(f"scenario {scenario.name!r} has fewer than two samples")
        too_many = [(t, n) for t, n in scenario.valve_plan if n > params.n_loops]
        if too_many:
            raise ConfigError(f"scenario {scenario.name!r}: valve_plan {too_many} opens more loops than the field's "
                              f"{params.n_loops}")
        self.profile, self.draw, sensors, sensor_rng = plant_world(scenario, seed, plant, params.n_loops)
        self.optical = np.asarray(self.draw.optical_efficiency_factor, dtype=float)
        # a controller that plans ahead gets the schedule's next set points, past the end too
        self.preview_samples = int(getattr(ctrl, "preview_samples", 0) or 0)
        ahead = self.times[-1] + self.ts * np.arange(1, self.preview_samples + 1)
        self.reference_ext = scenario.reference_c(np.concatenate([self.times, ahead]))
        self.reference = self.reference_ext[: len(self.times)]
        self.instruments = SensorSuite(sensors, sensor_rng, self.ts)
        self.schedule = FaultSchedule(scenario.faults)
        self.rows: list[dict[str, Any]] = []

    def start(self, q0_l_s: float) -> None:
        """Start the pump at the plant's start flow, from ``q0_l_s`` [l/s], the steady flow of
        the first set point (a plant that starts away from it has a warm-up transient)."""
        self.q_start = self.pump_config.clip(q0_l_s * self.draw.start_flow_factor)
        self.actuator = Pump(self.pump_config, initial_l_s=self.q_start)
        self.flow_delivered = self.q_start

    def observe(self, k: int, t_out_true: float, loop_out: np.ndarray, power_w: float) -> tuple[Observation, Reference]:
        """Sample k: read the plant (after the previous step); the controller's observation
        and reference. :meth:`act` completes the sample with the controller's action."""
        n_loops = self.params.n_loops
        t = float(self.times[k])
        started = time.perf_counter()
        profile, schedule = self.profile, self.schedule
        process = ProcessInputs(
            t_in_c=float(profile.t_in_c[k]), loop_open=np.ones(n_loops, dtype=bool), optical_factor=self._optics(t)
        )
        schedule.apply_process(t, process)
        true = {
            "t_out_c": t_out_true,
            "t_in_c": process.t_in_c,
            "irradiance_w_m2": float(profile.irradiance_w_m2[k]),
            "t_amb_c": float(profile.t_amb_c[k]),
            "flow_l_s": self.flow_delivered,
        }
        readings = schedule.apply_measurement(t, self.instruments.measure(true))
        n = self.preview_samples
        reference = float(self.reference[k]) if n == 0 else self.reference_ext[k : k + n + 1].copy()
        self._sample = (t, process, true, readings, loop_out, power_w, time.perf_counter() - started)
        return Observation.from_readings(t, readings, loops_open=int(process.loop_open.sum()),
                                         loops_open_next=self.scenario.next_valve_operation(t)), reference

    def act(self, k: int, action: ControlAction, control_ms: float) -> _PlantInputs:
        """Sample k after :meth:`observe`: the pump and the actuator faults on the controller's
        action (whose step took ``control_ms`` [ms]), the row logged; the plant's inputs."""
        started = time.perf_counter()
        t, process, true, readings, loop_out, power_w, observe_s = self._sample
        n_loops = self.params.n_loops
        schedule = self.schedule
        command_total = n_loops * action.flow_per_loop_l_s
        pump_out = self.actuator.step(command_total, self.ts)
        # actuator faults act on the flow the pump delivers, after its limits (a worn pump
        # delivers less than the 2 l/s minimum it is asked for); it cannot run backwards or
        # beyond its capacity
        flow_total = min(max(schedule.apply_flow(t, pump_out.flow_total_l_s), 0.0), self.pump_config.max_total_l_s)
        self.rows.append({
            "time_s": t,
            "reference_c": float(self.reference[k]),
            **{TRUE_COLUMNS[name]: v for name, v in true.items()},
            **{name: v for name, v in readings.items()},
            "flow_cmd_l_s": action.flow_per_loop_l_s,
            "flow_total_cmd_l_s": command_total,
            "flow_total_l_s": flow_total,
            "pump_saturated": pump_out.saturated,
            "pump_rate_limited": pump_out.rate_limited,
            "loops_open": int(process.loop_open.sum()),
            "power_w": power_w,
            "faults": "|".join(schedule.active_labels(t)),
            **{f"ctrl_{key}": float(v) for key, v in action.info.items()},
            **{f"loop{i + 1}_t_out_c": float(loop_out[i]) for i in range(n_loops)},
            "sample_wall_ms": (observe_s + time.perf_counter() - started) * 1e3 + control_ms,
        })
        self.flow_delivered = flow_total
        return _PlantInputs(flow_total, true["irradiance_w_m2"], process.t_in_c, true["t_amb_c"],
                            process.loop_open, process.optical_factor * action.focus)

    def _optics(self, t: float) -> np.ndarray:
        """The plant's optical efficiency per loop at ``t`` [s]: its drawn factor, less the
        soiling since the last cleaning (which goes on during the run)."""
        d = self.draw
        if d.soiling_loss_per_day == 0.0:
            return self.optical.copy()
        days = d.days_since_cleaning + (t - float(self.times[0])) / 86400.0
        return self.optical * max(0.0, 1.0 - d.soiling_loss_per_day * days)

    def result(self) -> RunResult:
        scenario, params, pump_config = self.scenario, self.params, self.pump_config
        signals = pd.DataFrame(self.rows)
        signals["loop_flow_l_s"] = signals["flow_total_l_s"] / signals["loops_open"].clip(lower=1)
        change_times = scenario.reference_step_times_s() + self.schedule.change_times_s()
        metrics = compute_metrics(signals, self.ts, change_times, scenario.t_out_max_c,
                                  (self.pump_config.min_total_l_s, self.pump_config.max_total_l_s))
        scenario_dict = scenario.to_dict()
        scenario_dict.pop("controller", None)  # the scenario's default; the one that ran is below
        config = {
            "scenario": scenario_dict,
            "controller": describe_controller(self.ctrl),
            "seed": self.seed,
            "initial_flow_total_l_s": self.q_start,
            "workbench_version": __version__,
            "plant": self.draw.to_dict(),
            "field_parameters": {k: getattr(params, k) for k in params.__dataclass_fields__},
            "pump": {k: getattr(pump_config, k) for k in pump_config.__dataclass_fields__},
        }
        return RunResult(scenario=scenario, controller=self.ctrl.name, seed=self.seed, signals=signals,
                         metrics=metrics, config=config)
