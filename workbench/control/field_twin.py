"""A noise-free twin of the simulated field: what the exact-model bounds know and no controller does.

The twin runs the PDE of :mod:`workbench.physics.distributed` with the parameters it is
given — which must be the simulated plant's — from the same steady start, fed with the flow
its own twin of the pump delivers, so it stays on the plant's true trajectory to rounding.
It simulates flow plans from its current state on a one-loop field (all loops are open and
alike, so one loop carries the field's outlet) with the day's disturbances, either the
day's future ones (a forecast) or the current sample's held over the plan.

Only fault-free days: the twin does not model faults.

Examples
--------
>>> import numpy as np
>>> from workbench.physics import ACUREX_PUMP, NOMINAL_FIELD
>>> t = 43200.0 + 15.0 * np.arange(8)
>>> day = DisturbanceProfile(t, np.full(8, 900.0), np.full(8, 180.0), np.full(8, 25.0))
>>> twin = FieldTwin(NOMINAL_FIELD, ACUREX_PUMP, day, 250.0, 15.0, forecast=False)
>>> outlets = twin.outlet_plans(np.full((2, 4), twin.flow_l_s))  # two plans holding the steady flow
>>> bool(np.allclose(outlets, 250.0, atol=0.1))
True
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from workbench.physics import distributed
from workbench.physics.field import FieldParameters
from workbench.physics.pump import PumpConfig, pump_response
from workbench.physics.steady_state import steady_flow_in_pump_range
from workbench.signals import DisturbanceProfile

__all__ = ["FieldTwin"]


class FieldTwin:
    """The twin of the module docstring.

    Parameters
    ----------
    params : FieldParameters
        The simulated plant's parameters.
    pump : PumpConfig
        The simulated pump's limits.
    disturbances : DisturbanceProfile
        The day's true disturbances at every sample of the run.
    initial_reference_c : float
        The first set point [°C]: the field starts in its steady state, as the runner's does.
    sample_time_s : float
        Ts [s].
    forecast : bool
        Plans see the day's future disturbances (True) or the current sample's held (False).
    """

    def __init__(self, params: FieldParameters, pump: PumpConfig, disturbances: DisturbanceProfile,
                 initial_reference_c: float, sample_time_s: float, forecast: bool) -> None:
        self.params = params
        self.pump_config = pump
        self.profile = disturbances
        self.ts = sample_time_s
        self.forecast = forecast
        p0 = disturbances
        q0 = float(steady_flow_in_pump_range(params, pump, p0.irradiance_w_m2[0], p0.t_in_c[0], p0.t_amb_c[0],
                                             float(initial_reference_c)))
        self.fluid_c, self.metal_c = distributed.steady_state(params, p0.irradiance_w_m2[0], p0.t_in_c[0],
                                                              p0.t_amb_c[0], q0)
        #: total flow the twin's pump delivered over the last sample [l/s]
        self.flow_l_s = q0
        #: the sample the twin is at
        self.k = 0
        self._loop_params = replace(params, n_loops=1)

    @property
    def t_out_c(self) -> float:
        """The twin's outlet temperature now [°C]."""
        return float(self.fluid_c[0, 0, -1])

    def disturbances(self, h: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Irradiance, inlet and ambient temperature over samples k … k+h−1 of a plan."""
        p, k = self.profile, self.k
        idx = np.arange(k, k + h) if self.forecast else np.full(h, k)
        idx = np.minimum(idx, len(p.time_s) - 1)
        return p.irradiance_w_m2[idx], p.t_in_c[idx], p.t_amb_c[idx]

    def outlet_plans(self, targets_total_l_s: np.ndarray) -> np.ndarray:
        """Outlet temperatures (n, H) [°C] at samples k+1 … k+H of each plan of total-flow
        commands (n, H) [l/s], from the twin's state, through the pump's rate limit."""
        targets = np.asarray(targets_total_l_s, dtype=float)
        n, h = targets.shape
        tf = np.repeat(self.fluid_c[:, :1], n, axis=0)
        tm = np.repeat(self.metal_c[:, :1], n, axis=0)
        irr, t_in, t_amb = self.disturbances(h)
        delivered = np.full(n, self.flow_l_s)
        max_change = self.pump_config.max_rate_l_s2 * self.ts
        n_loops = self.params.n_loops
        out = np.empty((n, h))
        for j in range(h):
            delivered = delivered + np.clip(targets[:, j] - delivered, -max_change, max_change)
            step = distributed.advance(self._loop_params, tf, tm, delivered / n_loops, irr[j], t_in[j], t_amb[j],
                                       dt_s=self.ts)
            tf, tm = step.t_fluid_c, step.t_metal_c
            out[:, j] = step.output.t_out_c
        return out

    def advance(self, command_total_l_s: float) -> float:
        """Advance the twin over sample k with the command [l/s]; returns the delivered flow."""
        delivered = pump_response(self.flow_l_s, command_total_l_s, self.ts, self.pump_config).flow_total_l_s
        self.flow_l_s = delivered
        p, k = self.profile, self.k
        step = distributed.advance(self.params, self.fluid_c, self.metal_c, delivered,
                                   p.irradiance_w_m2[k], p.t_in_c[k], p.t_amb_c[k], dt_s=self.ts)
        self.fluid_c, self.metal_c = step.t_fluid_c, step.t_metal_c
        self.k += 1
        return delivered
