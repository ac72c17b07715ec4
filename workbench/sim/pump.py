"""The simulated pump: the flow delivered last sample, and the response to each command.

Examples
--------
>>> pump = Pump(initial_l_s=5.0)
>>> pump.step(6.0, dt_s=15.0).flow_total_l_s
6.0
"""

from __future__ import annotations

from workbench.errors import ConfigError
from workbench.physics.pump import ACUREX_PUMP, PumpConfig, PumpOutput, pump_response

__all__ = ["Pump"]


class Pump:
    """``step(command_total_l_s, dt_s) -> PumpOutput``: saturation, then rate limit.

    Parameters
    ----------
    config : PumpConfig, optional
        The pump's limits (default the ACUREX pump).
    initial_l_s : float, optional
        Flow delivered before the first step [l/s] (default the pump's minimum).
    """

    def __init__(self, config: PumpConfig | None = None, initial_l_s: float | None = None) -> None:
        self.config = config or ACUREX_PUMP
        c = self.config
        self.flow_total_l_s = float(initial_l_s) if initial_l_s is not None else c.min_total_l_s
        if not c.min_total_l_s <= self.flow_total_l_s <= c.max_total_l_s:
            raise ConfigError(
                f"Pump initial_l_s={initial_l_s} outside [{c.min_total_l_s}, {c.max_total_l_s}] l/s"
            )

    def step(self, command_total_l_s: float, dt_s: float) -> PumpOutput:
        """The flow delivered over the next ``dt_s`` [s] for a command of ``command_total_l_s`` [l/s]."""
        out = pump_response(self.flow_total_l_s, command_total_l_s, dt_s, self.config)
        self.flow_total_l_s = out.flow_total_l_s
        return out
