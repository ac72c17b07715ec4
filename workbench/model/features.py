"""Model inputs as column specs: a name, or ``NAME=EXPRESSION`` of other signals.

Training evaluates the specs on tables (:mod:`workbench.model.data`); a controller
evaluates the same specs on one sample with :class:`InputMap` — both in the one safe
expression language of :mod:`workbench.expressions` — and takes the derivative of every input with respect to the manipulated flow — what the
MPC's linearisation needs when an input such as ``irradiance_w_m2/flow_cmd_l_s`` depends
on the flow.

Examples
--------
>>> sorted(expression_names("irradiance_w_m2 / flow_cmd_l_s + 1"))
['flow_cmd_l_s', 'irradiance_w_m2']
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

from workbench.errors import ConfigError
from workbench.expressions import parse
from workbench.model.data import parse_column_spec

__all__ = ["expression_names", "inputs_proportional_to", "InputMap"]


def expression_names(expr: str) -> set[str]:
    """The signal names an expression reads (after checking it against the language)."""
    return set(parse(expr).names)


def inputs_proportional_to(specs: Sequence[str], signal: str) -> tuple[int, ...]:
    """Positions of the input column specs proportional to ``signal`` (the signal itself, the
    signal over the flow, ...): those that double when it doubles, every other signal held,
    at two probe points, and vanish with it.

    Examples
    --------
    >>> inputs_proportional_to(["flow_cmd_l_s", "irradiance_w_m2", "r=irradiance_w_m2/flow_cmd_l_s",
    ...                         "q=irradiance_w_m2**2", "t_in_c"], "irradiance_w_m2")
    (1, 2)
    """
    found = []
    for i, spec in enumerate(specs):
        name, expr = parse_column_spec(spec)
        if expr is None:
            if name == signal:
                found.append(i)
            continue
        names = expression_names(expr)
        if signal not in names:
            continue
        e = parse(expr)
        proportional = True
        for base in (0.7, 1.9):
            env = {n: base for n in names}
            v1, v2, v0 = (float(e.evaluate({**env, signal: x}, scalar=True)) for x in (1.3, 2.6, 0.0))
            proportional &= v1 != 0.0 and abs(v2 - 2.0 * v1) <= 1e-12 * abs(v1) and v0 == 0.0
        if proportional:
            found.append(i)
    return tuple(found)


class InputMap:
    """The model's input vector from a sample's signals, and its derivative in the flow.

    Parameters
    ----------
    specs : column specs of the model's inputs (as stored in its checkpoint).
    flow : name of the manipulated signal (e.g. ``flow_cmd_l_s``).
    available : signal names the caller can provide.
    """

    def __init__(self, specs: Sequence[str], flow: str, available: Sequence[str]) -> None:
        self.specs = list(specs)
        self.flow = flow
        self._fns: list[Callable[[Mapping[str, float]], float]] = []
        self._array_fns: list[Callable[[Mapping[str, np.ndarray]], np.ndarray]] = []
        known = set(available) | {flow}
        uses: list[set[str]] = []
        for spec in self.specs:
            name, expr = parse_column_spec(spec)
            names = {name} if expr is None else expression_names(expr)
            missing = names - known
            if missing:
                raise ConfigError(f"model input {spec!r} needs {sorted(missing)}, not signals the controller has "
                                 f"({sorted(known)})")
            self._fns.append((lambda env, n=name: env[n]) if expr is None
                             else (lambda env, e=parse(expr): e.evaluate(env, scalar=True)))
            self._array_fns.append((lambda env, n=name: env[n]) if expr is None
                                   else (lambda env, e=parse(expr): e.evaluate(env)))
            uses.append(names)
        #: measured signals the inputs need (the flow excluded)
        self.needed = sorted(set().union(*uses) - {flow})
        self.depends_on_flow = [flow in names for names in uses]
        if not any(self.depends_on_flow):
            raise ConfigError(f"no model input depends on the flow {flow!r}: {self.specs}")

    def values(self, signals: Mapping[str, float], flow: float) -> np.ndarray:
        """The model's input vector for the measured ``signals`` and the flow ``flow`` [l/s per loop]."""
        env = dict(signals)
        env[self.flow] = flow
        return np.array([fn(env) for fn in self._fns], dtype=float)

    def values_array(self, signals: Mapping[str, np.ndarray], flow: np.ndarray) -> np.ndarray:
        """:meth:`values` elementwise over arrays of samples: (..., Nu) from arrays (...) of
        each signal and of the flow [l/s per loop]."""
        env = {name: np.asarray(v, dtype=float) for name, v in signals.items()}
        env[self.flow] = np.asarray(flow, dtype=float)
        shape = np.broadcast_shapes(*(v.shape for v in env.values()))
        return np.stack([np.broadcast_to(self._array_fns[i](env), shape) for i in range(len(self.specs))], axis=-1)

    def flow_gradient(self, signals: Mapping[str, float], flow: float, h: float = 1e-6) -> np.ndarray:
        """∂inputs/∂flow by central differences (exact for inputs linear in the flow)."""
        g = (self.values(signals, flow + h) - self.values(signals, flow - h)) / (2 * h)
        return np.where(self.depends_on_flow, g, 0.0)

    def flow_gradient_array(self, signals: Mapping[str, np.ndarray], flow: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """:meth:`flow_gradient` elementwise over arrays of samples: (..., Nu)."""
        flow = np.asarray(flow, dtype=float)
        up, down = self.values_array(signals, np.stack([flow + h, flow - h]))  # both sides in one evaluation
        return np.where(self.depends_on_flow, (up - down) / (2 * h), 0.0)
