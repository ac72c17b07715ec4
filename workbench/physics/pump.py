"""The field pump's limits and its response to a command: saturation, then rate limit.

Examples
--------
>>> out = pump_response(flow_prev_l_s=5.0, command_total_l_s=20.0, dt_s=15.0, config=ACUREX_PUMP)
>>> out.flow_total_l_s, out.saturated, out.rate_limited  # asked for 20, limited to 12, at 3 l/s per sample
(8.0, True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from workbench.errors import ConfigError, DataError
from workbench.validation import require_positive

__all__ = ["PumpConfig", "PumpOutput", "pump_response", "delivered_flow_l_s", "ACUREX_PUMP"]


@dataclass(frozen=True)
class PumpConfig:
    """Limits of the field pump.

    Attributes
    ----------
    min_total_l_s, max_total_l_s : float
        Flow range of the field [l/s]: 2–12 l/s at ACUREX (0.2–1.2 l/s per loop).
    max_rate_l_s2 : float
        Largest change of total flow per second [l/s²]. Assumption: 0.2 l/s², so a full
        2→12 l/s swing takes 50 s, a little over three samples.
    """

    min_total_l_s: float = 2.0
    max_total_l_s: float = 12.0
    max_rate_l_s2: float = 0.2

    def __post_init__(self) -> None:
        require_positive(self, "min_total_l_s", "max_total_l_s", "max_rate_l_s2")
        if self.max_total_l_s <= self.min_total_l_s:
            raise ConfigError(
                f"PumpConfig.max_total_l_s ({self.max_total_l_s}) must exceed min_total_l_s ({self.min_total_l_s})"
            )

    def clip(self, flow_total_l_s: float) -> float:
        """``flow_total_l_s`` [l/s] brought into the pump's range."""
        return min(max(flow_total_l_s, self.min_total_l_s), self.max_total_l_s)


@dataclass
class PumpOutput:
    """Delivered flow and whether a limit was active.

    Attributes
    ----------
    flow_total_l_s : float
        Total flow delivered over the sample [l/s].
    saturated : bool
        The pump was asked for its minimum or maximum flow or beyond (to 1e-6 of its range):
        the flow sits at a limit of the pump.
    rate_limited : bool
        The change from the previous flow was cut to the rate limit.
    """

    flow_total_l_s: float
    saturated: bool
    rate_limited: bool


def pump_response(flow_prev_l_s: float, command_total_l_s: float, dt_s: float, config: PumpConfig) -> PumpOutput:
    """The flow a healthy pump delivers over a sample of ``dt_s`` [s] when asked for
    ``command_total_l_s`` [l/s], having delivered ``flow_prev_l_s`` [l/s] in the last one."""
    c = config
    if not math.isfinite(command_total_l_s):
        raise DataError(f"pump command_total_l_s must be finite, got {command_total_l_s!r}")
    target = c.clip(command_total_l_s)
    tol = 1e-6 * (c.max_total_l_s - c.min_total_l_s)
    saturated = target <= c.min_total_l_s + tol or target >= c.max_total_l_s - tol
    max_change = c.max_rate_l_s2 * dt_s
    change = min(max(target - flow_prev_l_s, -max_change), max_change)
    rate_limited = abs(change) < abs(target - flow_prev_l_s)
    return PumpOutput(flow_prev_l_s + change, saturated, rate_limited)


def delivered_flow_l_s(flow_prev_l_s: ArrayLike, command_total_l_s: ArrayLike, dt_s: float,
                       config: PumpConfig) -> np.ndarray:
    """:func:`pump_response`'s delivered flow [l/s], elementwise over arrays of pumps.

    Examples
    --------
    >>> delivered_flow_l_s([5.0, 5.0], [20.0, 5.5], 15.0, ACUREX_PUMP).tolist()
    [8.0, 5.5]
    """
    command = np.asarray(command_total_l_s, dtype=float)
    if not np.all(np.isfinite(command)):
        raise DataError(f"pump command_total_l_s must be finite, got {command.tolist()!r}")
    target = np.minimum(np.maximum(command, config.min_total_l_s), config.max_total_l_s)
    max_change = config.max_rate_l_s2 * dt_s
    prev = np.asarray(flow_prev_l_s, dtype=float)
    return prev + np.minimum(np.maximum(target - prev, -max_change), max_change)


#: The ACUREX pump as designed.
ACUREX_PUMP = PumpConfig()
