"""The one step signature every controller follows, and what flows through it.

``controller.step(observation, reference_c) -> ControlAction`` once per sample. The
controller's output ``u`` is the flow per loop as if all 10 loops were open [l/s]; the
pump delivers ``10 · u`` in total (DESIGN.md §2), so a disconnected loop raises the flow in
the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from workbench.plant.sensors import SIGNALS


@dataclass(frozen=True)
class Observation:
    """Readings of one sample as the controller sees them (NaN = missing sample).

    Attributes
    ----------
    time_s : seconds of the local day [s].
    t_out_c, t_in_c : field outlet and inlet oil temperature [°C].
    irradiance_w_m2 : effective direct irradiance [W/m²].
    t_amb_c : ambient temperature [°C].
    flow_l_s : measured total field flow [l/s].
    """

    time_s: float
    t_out_c: float
    t_in_c: float
    irradiance_w_m2: float
    t_amb_c: float
    flow_l_s: float

    @classmethod
    def from_readings(cls, time_s: float, readings: dict[str, float]) -> "Observation":
        return cls(time_s=time_s, **{name: float(readings[name]) for name in SIGNALS})


@dataclass
class ControlAction:
    """A controller's decision.

    Attributes
    ----------
    flow_per_loop_l_s : float
        u: commanded flow per loop as if all loops were open [l/s].
    info : dict
        Diagnostics of the step (floats or bools), logged under /control.
    focus : float
        Share of the collectors kept focused on the sun [0, 1]; below 1 the rest is
        defocused (the field's protection against overheating). Default 1.
    """

    flow_per_loop_l_s: float
    info: dict[str, float] = field(default_factory=dict)
    focus: float = 1.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.flow_per_loop_l_s):
            raise ValueError(f"ControlAction.flow_per_loop_l_s must be finite, got {self.flow_per_loop_l_s!r}")
        if not (0.0 <= self.focus <= 1.0):
            raise ValueError(f"ControlAction.focus must be in [0, 1], got {self.focus!r}")


class Controller(Protocol):
    """What the runner needs of a controller."""

    name: str

    def step(self, observation: Observation, reference_c: float) -> ControlAction: ...
