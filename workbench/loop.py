"""The one step signature every loop component follows, and what flows through it.

``component.step(observation, reference_c) -> ControlAction`` once per sample: the
controllers, the exact-model bound and the diagnosing supervisor that wraps any of them.
The output ``u`` is the flow per loop as if all loops were open [l/s]; the pump delivers
``N_LOOPS · u`` in total (:data:`workbench.physics.field.N_LOOPS`), so a disconnected loop
raises the flow in the others.

Where a runner steps many components at once (one per field of a batched plant), it calls
:func:`step_all`: a component class that defines ``step_batch(components, observations,
references) -> list[ControlAction]`` (a classmethod) takes all its members of the batch in
one call, which must return what each member's own ``step`` would; the others, and a lone
member of such a class, step one by one.

``reference_c`` is the set point now, r(k) [°C]. A controller that plans ahead may ask for
the known future set points with an attribute ``preview_samples = n`` > 0; the runner then
passes the array [r(k), r(k+1), …, r(k+n)] instead (the scenario's schedule, which an
operator's set-point programme makes known in advance). :func:`reference_now` and
:func:`reference_ahead` read either form.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence, Union

import numpy as np

from workbench.errors import ConfigError, DivergenceError
from workbench.signals import SIGNALS

__all__ = ["Reference", "Observation", "ControlAction", "Controller", "reference_now", "reference_ahead",
           "describe_controller", "step_all"]

#: r(k) [°C], or [r(k), r(k+1), …, r(k+n)] for a controller with ``preview_samples = n``.
Reference = Union[float, Sequence[float], np.ndarray]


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
    loops_open : number of loops whose valves are open, as the control room's valve states
        report it (an operator's action, known without a measurement); None when not reported,
        then all loops are taken as open.
    loops_open_next : the next valve operation the operators have announced, (time [s of the
        local day], count of loops open from then), or None: a planned operation is known
        before it happens, as the set-point programme is.

    Examples
    --------
    >>> obs = Observation.from_readings(43200.0, {"t_out_c": 250.0, "t_in_c": 180.0,
    ...     "irradiance_w_m2": 900.0, "t_amb_c": 28.0, "flow_l_s": 6.0})
    >>> obs.t_out_c - obs.t_in_c
    70.0
    """

    time_s: float
    t_out_c: float
    t_in_c: float
    irradiance_w_m2: float
    t_amb_c: float
    flow_l_s: float
    loops_open: int | None = None
    loops_open_next: tuple[float, int] | None = None

    def __post_init__(self) -> None:
        n = self.loops_open
        if n is not None and not _is_count(n):
            raise ConfigError(f"Observation.loops_open must be a count of loops >= 0 or None, got {self.loops_open!r}")
        plan = self.loops_open_next
        if plan is not None and not (isinstance(plan, tuple) and len(plan) == 2 and isinstance(plan[0], (int, float))
                                     and math.isfinite(plan[0]) and _is_count(plan[1])):
            raise ConfigError("Observation.loops_open_next must be None or (time [s of day], count of loops >= 0), "
                              f"got {plan!r}")

    @classmethod
    def from_readings(cls, time_s: float, readings: dict[str, float], loops_open: int | None = None,
                      loops_open_next: tuple[float, int] | None = None) -> "Observation":
        """The observation of a dict of readings holding every name of :data:`SIGNALS` (and the
        valve states' count of open loops and the next announced operation, if reported)."""
        return cls(time_s=time_s, **{name: float(readings[name]) for name in SIGNALS}, loops_open=loops_open,
                   loops_open_next=loops_open_next)


def _is_count(n: Any) -> bool:
    return not isinstance(n, bool) and isinstance(n, (int, np.integer)) and n >= 0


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
            raise DivergenceError(f"ControlAction.flow_per_loop_l_s must be finite, got {self.flow_per_loop_l_s!r}")
        if not (0.0 <= self.focus <= 1.0):
            raise ValueError(f"ControlAction.focus must be in [0, 1], got {self.focus!r}")


def reference_now(reference_c: Reference) -> float:
    """r(k) [°C] of a scalar reference or of a preview array; a clear error if not finite.

    Examples
    --------
    >>> reference_now([250.0, 260.0])
    250.0
    """
    r = np.asarray(reference_c, dtype=float).reshape(-1)
    if r.size == 0 or not np.isfinite(r).all():
        raise ConfigError(f"reference_c must be finite (a number or a non-empty array), got {reference_c!r}")
    return float(r[0])


def reference_ahead(reference_c: Reference, n: int) -> np.ndarray:
    """r(k+1), …, r(k+n) [°C]: the preview as far as given, then its last value held.

    A scalar reference (no preview) gives r(k) held over all n samples.

    Examples
    --------
    >>> reference_ahead([250.0, 260.0], 3).tolist()
    [260.0, 260.0, 260.0]
    """
    r = np.asarray(reference_c, dtype=float).reshape(-1)
    reference_now(r)
    if n < 1:
        raise ConfigError(f"reference_ahead: n must be a positive integer, got {n!r}")
    ahead = r[1 : n + 1]
    if ahead.size < n:
        ahead = np.concatenate([ahead, np.full(n - ahead.size, r[-1])])
    return ahead


class Controller(Protocol):
    """What the runner needs of a controller (optionally also ``preview_samples: int``)."""

    name: str

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """u(k) for the readings of sample k and the set point r(k) (or its preview) [°C]."""
        ...


def step_all(components: Sequence[Controller], observations: Sequence[Observation],
             references: Sequence[Reference]) -> list[ControlAction]:
    """Each component's ``step`` of its observation and reference, in order, with the
    members of a class that has ``step_batch`` stepped together in one call per class (a
    class with one member in the batch: its ``step``).

    Examples
    --------
    >>> class Hold:
    ...     name = "hold"
    ...     def step(self, observation, reference_c):
    ...         return ControlAction(0.5)
    >>> class Batched(Hold):
    ...     calls = 0
    ...     @classmethod
    ...     def step_batch(cls, components, observations, references):
    ...         cls.calls += 1
    ...         return [ControlAction(0.7) for _ in components]
    >>> obs = Observation(0.0, 250.0, 180.0, 900.0, 28.0, 6.0)
    >>> [a.flow_per_loop_l_s for a in step_all([Batched(), Hold(), Batched()], [obs] * 3, [250.0] * 3)], Batched.calls
    ([0.7, 0.5, 0.7], 1)
    """
    if not (len(components) == len(observations) == len(references)):
        raise ValueError(f"step_all: {len(components)} components, {len(observations)} observations and "
                         f"{len(references)} references")
    actions: list[ControlAction | None] = [None] * len(components)
    groups: dict[type, list[int]] = {}
    for i, component in enumerate(components):
        if callable(getattr(type(component), "step_batch", None)):
            groups.setdefault(type(component), []).append(i)
        else:
            actions[i] = component.step(observations[i], references[i])
    for cls, members in groups.items():
        if len(members) == 1:  # a lone member steps by its own step
            (i,) = members
            actions[i] = components[i].step(observations[i], references[i])
            continue
        got = cls.step_batch([components[i] for i in members], [observations[i] for i in members],
                             [references[i] for i in members])
        if len(got) != len(members):  # pragma: no cover - a broken step_batch is a bug
            raise RuntimeError(f"{cls.__name__}.step_batch returned {len(got)} actions for {len(members)} components")
        for i, action in zip(members, got):
            actions[i] = action
    return [a for a in actions if a is not None]


def describe_controller(controller: Controller) -> dict[str, Any]:
    """What a run records of the controller that ran: its name and class, its configuration
    (a dataclass ``config``, every field), the model it was built on (a ``checkpoint`` with
    ``inputs`` and ``data_hash``) and, for a wrapper (a ``controller`` attribute, e.g. the
    diagnosing supervisor), the same of the controller inside.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Gains:
    ...     kp: float = 0.5
    >>> class P:
    ...     name, config = "p-only", Gains()
    ...     def step(self, observation, reference_c): ...
    >>> describe_controller(P())
    {'name': 'p-only', 'class': 'P', 'config': {'kp': 0.5}}
    """
    out: dict[str, Any] = {"name": str(controller.name), "class": type(controller).__name__}
    config = getattr(controller, "config", None)
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        out["config"] = dataclasses.asdict(config)
    checkpoint = getattr(controller, "checkpoint", None)
    if checkpoint is not None and hasattr(checkpoint, "inputs"):
        out["model"] = {"inputs": list(checkpoint.inputs), "data_hash": getattr(checkpoint, "data_hash", "")}
    inner = getattr(controller, "controller", None)
    if inner is not None and hasattr(inner, "step"):
        out["inner"] = describe_controller(inner)
    return out
