"""Fault types: timed, composable changes of sensors, actuator, plant parameters and process.

Every fault is a frozen dataclass with a start and a duration in seconds of the local day
and acts through at most one of three hooks, called by :class:`~workbench.sim.fault_schedule.FaultSchedule`:

* ``apply_process`` — plant parameters and process inputs (loop connection, optical
  efficiency, inlet-temperature perturbation);
* ``apply_flow`` — the flow the pump delivers, after its limits (actuator faults);
* ``apply_measurement`` — the readings (sensor faults).

``label`` names the fault class for ground truth (e.g. ``sensor_offset:t_out_c``).

Examples
--------
>>> fault = SensorOffset(signal="t_out_c", offset=10.0, start_s=100.0, duration_s=60.0)
>>> fault.active(120.0), fault.active(160.0), fault.label
(True, False, 'sensor_offset:t_out_c')
>>> fault_from_dict(fault.to_dict()) == fault
True
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np

from workbench.errors import ConfigError
from workbench.fault_kinds import FAULT_KINDS
from workbench.signals import SIGNALS

__all__ = ["ProcessInputs", "Fault", "SensorFault", "SensorOffset", "SensorDrift", "SensorStuck", "SensorNoiseBurst",
           "SensorDropout", "ActuatorBias", "ActuatorGainLoss", "ActuatorStuck", "LoopDisconnection",
           "OpticalEfficiencyLoss", "InletPerturbation", "FAULT_TYPES", "fault_from_dict"]


@dataclass
class ProcessInputs:
    """Process inputs of one sample, mutated by parameter and process faults.

    Attributes
    ----------
    t_in_c : float
        Field inlet temperature [°C].
    loop_open : (L,) bool array
        Connected loops.
    optical_factor : (L,) float array
        Multiplier of the optical efficiency per loop [-].
    """

    t_in_c: float
    loop_open: np.ndarray
    optical_factor: np.ndarray


@dataclass(frozen=True, kw_only=True)
class Fault:
    """Base of all faults.

    Attributes
    ----------
    start_s : float
        Onset, seconds of the local day [s].
    duration_s : float
        Duration [s]; the fault is active on ``start_s <= t < start_s + duration_s``.
    """

    kind: ClassVar[str] = "fault"
    start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float | int) and not isinstance(v, bool) and not math.isfinite(v):
                raise ConfigError(f"{type(self).__name__}.{f.name} must be finite, got {v!r}")
        if self.duration_s <= 0:
            raise ConfigError(f"{type(self).__name__}.duration_s must be positive, got {self.duration_s!r}")

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def active(self, t_s: float) -> bool:
        """The fault acts at ``t_s`` [s of day]."""
        return self.start_s <= t_s < self.end_s

    @property
    def label(self) -> str:
        return self.kind

    def apply_process(self, t_s: float, process: ProcessInputs, memory: dict[str, Any]) -> None:
        """Change ``process`` in place while active (default: nothing)."""

    def apply_flow(self, t_s: float, flow_total_l_s: float, memory: dict[str, Any]) -> float:
        """Flow the pump delivers while active [l/s], given the fault-free one (default: unchanged).

        The fault-free flow has passed the pump's limits; a faulty pump can deliver outside
        them (a worn impeller pumps less than the 2 l/s minimum it is asked for).
        """
        return flow_total_l_s

    def apply_measurement(self, t_s: float, readings: dict[str, float], memory: dict[str, Any]) -> None:
        """Change ``readings`` in place while active (default: nothing)."""

    def to_dict(self) -> dict[str, Any]:
        """The fault as a plain dict with its ``kind`` (inverse of :func:`fault_from_dict`)."""
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        return {"kind": self.kind, **d}


# Sensor faults -------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class SensorFault(Fault):
    """A fault of one instrument; ``signal`` is one of :data:`workbench.signals.SIGNALS`."""

    signal: str

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.signal not in SIGNALS:
            raise ConfigError(f"{type(self).__name__}.signal must be one of {SIGNALS}, got {self.signal!r}")

    @property
    def label(self) -> str:
        return f"{self.kind}:{self.signal}"


@dataclass(frozen=True, kw_only=True)
class SensorOffset(SensorFault):
    """Constant additive offset of a reading (``offset`` in the signal's unit)."""

    kind: ClassVar[str] = "sensor_offset"
    offset: float

    def apply_measurement(self, t_s: float, readings: dict[str, float], memory: dict[str, Any]) -> None:
        readings[self.signal] += self.offset


@dataclass(frozen=True, kw_only=True)
class SensorDrift(SensorFault):
    """Offset growing linearly from zero at onset (``rate_per_h`` in the signal's unit per hour)."""

    kind: ClassVar[str] = "sensor_drift"
    rate_per_h: float

    def apply_measurement(self, t_s: float, readings: dict[str, float], memory: dict[str, Any]) -> None:
        readings[self.signal] += self.rate_per_h * (t_s - self.start_s) / 3600.0


@dataclass(frozen=True, kw_only=True)
class SensorStuck(SensorFault):
    """The reading freezes at its value of the first faulty sample."""

    kind: ClassVar[str] = "sensor_stuck"

    def apply_measurement(self, t_s: float, readings: dict[str, float], memory: dict[str, Any]) -> None:
        readings[self.signal] = memory.setdefault("held", readings[self.signal])


@dataclass(frozen=True, kw_only=True)
class SensorNoiseBurst(SensorFault):
    """Extra white noise of standard deviation ``std`` (signal's unit), seeded by ``seed``."""

    kind: ClassVar[str] = "sensor_noise_burst"
    std: float
    seed: int = 0

    def apply_measurement(self, t_s: float, readings: dict[str, float], memory: dict[str, Any]) -> None:
        rng = memory.setdefault("rng", np.random.default_rng(self.seed))
        readings[self.signal] += self.std * float(rng.standard_normal())


@dataclass(frozen=True, kw_only=True)
class SensorDropout(SensorFault):
    """Missing samples: the reading is NaN while active."""

    kind: ClassVar[str] = "sensor_dropout"

    def apply_measurement(self, t_s: float, readings: dict[str, float], memory: dict[str, Any]) -> None:
        readings[self.signal] = float("nan")


# Actuator faults -----------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ActuatorBias(Fault):
    """The pump delivers ``offset_l_s`` more total flow than it should [l/s]."""

    kind: ClassVar[str] = "actuator_bias"
    offset_l_s: float

    def apply_flow(self, t_s: float, flow_total_l_s: float, memory: dict[str, Any]) -> float:
        return flow_total_l_s + self.offset_l_s


@dataclass(frozen=True, kw_only=True)
class ActuatorGainLoss(Fault):
    """The pump delivers ``gain`` × the flow it should [-] (worn impeller, partly closed valve)."""

    kind: ClassVar[str] = "actuator_gain_loss"
    gain: float

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 <= self.gain <= 2:
            raise ConfigError(f"ActuatorGainLoss.gain must be in [0, 2], got {self.gain!r}")

    def apply_flow(self, t_s: float, flow_total_l_s: float, memory: dict[str, Any]) -> float:
        return flow_total_l_s * self.gain


@dataclass(frozen=True, kw_only=True)
class ActuatorStuck(Fault):
    """The pump keeps the flow of the first faulty sample (a stuck valve or drive)."""

    kind: ClassVar[str] = "actuator_stuck"

    def apply_flow(self, t_s: float, flow_total_l_s: float, memory: dict[str, Any]) -> float:
        return memory.setdefault("held", flow_total_l_s)


# Parameter and process faults ----------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class LoopDisconnection(Fault):
    """Loops (numbered from 1) disconnected and defocused; reconnected at the end."""

    kind: ClassVar[str] = "loop_disconnection"
    loops: tuple[int, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "loops", tuple(int(i) for i in self.loops))
        super().__post_init__()
        if not self.loops or any(i < 1 for i in self.loops):
            raise ConfigError(f"LoopDisconnection.loops must be loop numbers >= 1, got {self.loops!r}")

    def apply_process(self, t_s: float, process: ProcessInputs, memory: dict[str, Any]) -> None:
        n = len(process.loop_open)
        if max(self.loops) > n:
            raise ConfigError(f"LoopDisconnection.loops {self.loops} exceed the field's {n} loops")
        process.loop_open[[i - 1 for i in self.loops]] = False


@dataclass(frozen=True, kw_only=True)
class OpticalEfficiencyLoss(Fault):
    """Optical efficiency multiplied by ``factor`` [-] on ``loops`` (all when empty): soiling, defocus."""

    kind: ClassVar[str] = "optical_efficiency_loss"
    factor: float
    loops: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "loops", tuple(int(i) for i in self.loops))
        super().__post_init__()
        if not 0 <= self.factor <= 1:
            raise ConfigError(f"OpticalEfficiencyLoss.factor must be in [0, 1], got {self.factor!r}")

    def apply_process(self, t_s: float, process: ProcessInputs, memory: dict[str, Any]) -> None:
        idx = [i - 1 for i in self.loops] if self.loops else slice(None)
        process.optical_factor[idx] *= self.factor


@dataclass(frozen=True, kw_only=True)
class InletPerturbation(Fault):
    """Additive inlet-temperature process perturbation, a half-sine bump peaking at ``magnitude_c``."""

    kind: ClassVar[str] = "inlet_perturbation"
    magnitude_c: float

    def apply_process(self, t_s: float, process: ProcessInputs, memory: dict[str, Any]) -> None:
        process.t_in_c += self.magnitude_c * math.sin(math.pi * (t_s - self.start_s) / self.duration_s)


FAULT_TYPES: dict[str, type[Fault]] = {
    cls.kind: cls
    for cls in (
        SensorOffset, SensorDrift, SensorStuck, SensorNoiseBurst, SensorDropout,
        ActuatorBias, ActuatorGainLoss, ActuatorStuck,
        LoopDisconnection, OpticalEfficiencyLoss, InletPerturbation,
    )
}
assert tuple(FAULT_TYPES) == FAULT_KINDS, "the fault library and the fault kinds disagree"


def fault_from_dict(data: dict[str, Any]) -> Fault:
    """Inverse of :meth:`Fault.to_dict`; unknown kinds or keys are errors."""
    data = dict(data)
    kind = data.pop("kind", None)
    if kind not in FAULT_TYPES:
        raise ConfigError(f"fault kind must be one of {sorted(FAULT_TYPES)}, got {kind!r}")
    cls = FAULT_TYPES[kind]
    known = {f.name for f in fields(cls)}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"unknown field(s) {sorted(unknown)} for fault kind {kind!r}; known: {sorted(known)}")
    if "loops" in data:
        data["loops"] = tuple(data["loops"])
    return cls(**data)
