"""The loops out of service, and those coming back, as nominal one-loop models.

When loops that were out are reconnected, the outlet reading is for some minutes the mix of
the open loops and of the returning ones: first the oil that stood in their passive pipes,
then the oil of their receivers, heated on its way once the flow is back. The controller
controls the open loops, whose outlet is then not read. This module keeps one model per
loop out — one loop of the nominal field (:mod:`workbench.physics.distributed`), started at
the steady profile of the readings when the loop went out, then without flow and without
sun (a disconnected loop is defocused) — and runs the returning ones on with the flow per
loop and the sun read, as the field does. Which loops come back is not reported: the m
returning are taken to be the m longest out.

With their outlets T_r,i, the open loops' outlet follows from the mix read, T_mix, by the
field's mixing rule (:func:`workbench.physics.distributed.advance`: outlets weighted by
heat-capacity flow, equal flow shares):

    T_mix · Σ_all w_i = w_o (N − m) T_o + Σ_returning w_i T_r,i,   w = ρf Cf (T),

solved for T_o by fixed-point iteration on the heat capacity (it varies by a few per cent
over the range). An error e in the returning loops' outlets enters T_o as e·m/(N − m).

Examples
--------
>>> from workbench.loop import Observation
>>> from workbench.physics import oil
>>> loops = ReturningLoops(sample_time_s=15.0)
>>> obs = Observation(47000.0, 255.0, 175.0, 900.0, 30.0, 5.0, loops_open=10)
>>> loops.observe(obs)
>>> for k in range(1, 200):  # two loops out for 50 min
...     loops.observe(Observation(47000.0 + 15 * k, 255.0, 175.0, 900.0, 30.0, 4.0, loops_open=8))
>>> loops.observe(Observation(49985.0, 255.0, 175.0, 900.0, 30.0, 5.0, loops_open=10))  # their valves open
>>> loops.returning, loops.open_loops_outlet_c(255.0)  # their oil reaches the outlet from the next sample
(2, 255.0)
>>> loops.observe(Observation(50000.0, 240.0, 175.0, 900.0, 30.0, 5.0, loops_open=10))
>>> bool(loops.returning_outlet_c() < 120.0)  # their passive pipes' stagnant oil comes first
True
>>> t_r = loops.returning_outlet_c()  # the outlet read, two loops at t_r mixed with eight at 255 °C:
>>> w_o, w_r = (float(oil.volumetric_heat_capacity_j_m3_k(t)) for t in (255.0, t_r))
>>> round(loops.open_loops_outlet_c((8 * w_o * 255.0 + 2 * w_r * t_r) / (8 * w_o + 2 * w_r)), 3)
255.0
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from workbench.errors import ConfigError
from workbench.loop import Observation
from workbench.physics import distributed, oil
from workbench.physics.field import NOMINAL_FIELD, FieldParameters

__all__ = ["ReturningLoops"]

#: Fixed-point iterations of :meth:`ReturningLoops.open_loops_outlet_c` on the heat capacity.
_MIX_ITERATIONS = 3


def _drive(obs: Observation, flow_total_l_s: float, loops_open: int) -> tuple[float, float]:
    """The flow per open loop [l/s] and the sun [W/m²] a model steps on: a missing reading
    is no flow, or no sun."""
    flow_l_s = max(flow_total_l_s, 0.0) / max(loops_open, 1) if math.isfinite(flow_total_l_s) else 0.0
    irr = max(obs.irradiance_w_m2, 0.0) if math.isfinite(obs.irradiance_w_m2) else 0.0
    return flow_l_s, irr


class ReturningLoops:
    """The models of the module docstring.

    Parameters
    ----------
    field : FieldParameters
        The nominal field (the models are one loop of it).
    sample_time_s : float
        Ts, the time between two observations [s].
    """

    def __init__(self, field: FieldParameters = NOMINAL_FIELD, sample_time_s: float = 15.0) -> None:
        if not (math.isfinite(sample_time_s) and sample_time_s > 0):
            raise ConfigError(f"ReturningLoops.sample_time_s must be positive, got {sample_time_s!r}")
        self.n_loops = field.n_loops
        self.sample_time_s = sample_time_s
        self.params = replace(field, n_loops=1)
        self.t_fluid_c, self.t_metal_c = distributed.uniform_state(self.params, 1, 0.0)
        self.t_fluid_c, self.t_metal_c = self.t_fluid_c[:0], self.t_metal_c[:0]  # (loops out, 1, cells)
        self.returning = 0  # the leading models are of loops back in service [-]
        self.loops_open = self.n_loops
        self._prev: Observation | None = None
        self._opening = False  # the returning loops' valves opened this sample: their oil is not yet in the mix

    @property
    def modelled(self) -> int:
        """Loops modelled: out of service or returning [-]."""
        return self.t_fluid_c.shape[0]

    def _advance(self, prev: Observation, flow_total_l_s: float) -> None:
        """Every model from the sample before to this one: the returning ones with the flow
        per open loop and the sun and inlet of the sample before, the others closed."""
        is_open = (np.arange(self.modelled) < self.returning)[:, None]
        flow_l_s, irr = _drive(prev, flow_total_l_s, self.loops_open)
        step = distributed.advance(self.params, self.t_fluid_c, self.t_metal_c, np.where(is_open[:, 0], flow_l_s, 0.0),
                                   irr, prev.t_in_c, prev.t_amb_c, loop_open=is_open, dt_s=self.sample_time_s)
        self.t_fluid_c, self.t_metal_c = step.t_fluid_c, step.t_metal_c

    def observe(self, obs: Observation, flushing: bool = True) -> None:
        """Take sample k: every model stepped from k−1 on the readings of k−1 (the flow on
        the reading of k: what the pump delivered since), then loops gone out modelled from
        the readings of k−1 and loops come back started. The valve states read at k hold
        from k on. ``flushing`` False (the returning loops' flush is over) drops the
        returning loops' models."""
        n = self.n_loops if obs.loops_open is None else min(int(obs.loops_open), self.n_loops)
        prev, self._prev = self._prev, obs
        self._opening = False
        if not flushing and self.returning:
            self.end_return()
        readable = prev is not None and all(math.isfinite(v) for v in (prev.t_in_c, prev.t_amb_c))
        if not readable:
            self.loops_open = n
            return
        if self.modelled:
            self._advance(prev, obs.flow_l_s)
        if n < self.loops_open and math.isfinite(prev.flow_l_s) and prev.flow_l_s > 0:
            # in service up to k: the steady profile of k−1's readings, stepped on to k
            q_loop, irr = _drive(prev, prev.flow_l_s, self.loops_open)
            q_now = _drive(obs, obs.flow_l_s, self.loops_open)[0] if math.isfinite(obs.flow_l_s) else q_loop
            tf, tm = distributed.steady_state(self.params, irr, prev.t_in_c, prev.t_amb_c, q_loop)
            step = distributed.advance(self.params, tf, tm, q_now, irr, prev.t_in_c, prev.t_amb_c,
                                       dt_s=self.sample_time_s)
            tf, tm = step.t_fluid_c, step.t_metal_c
            gone = self.loops_open - n
            self.t_fluid_c = np.concatenate([self.t_fluid_c, np.repeat(tf, gone, axis=0)])
            self.t_metal_c = np.concatenate([self.t_metal_c, np.repeat(tm, gone, axis=0)])
        elif n > self.loops_open and self.modelled > self.returning:
            self.returning = min(self.returning + n - self.loops_open, self.modelled)
            self._opening = True
        self.loops_open = n

    def end_return(self) -> None:
        """The returning loops flushed: their models are dropped."""
        self.t_fluid_c, self.t_metal_c = self.t_fluid_c[self.returning:], self.t_metal_c[self.returning:]
        self.returning = 0

    def returning_outlet_c(self) -> float:
        """Mean outlet of the returning loops' models [°C] (NaN when none returns)."""
        if not self.returning:
            return float("nan")
        return float(np.mean(self.t_fluid_c[: self.returning, 0, -1]))

    def forecast_c(self, n_samples: int) -> np.ndarray:
        """Mean outlet of the returning loops' models at samples k, …, k + n − 1 [°C], the
        sun, inlet, ambient and flow per loop of sample k held; NaN when none returns."""
        obs = self._prev
        if not self.returning or obs is None or not (math.isfinite(obs.t_in_c) and math.isfinite(obs.t_amb_c)):
            return np.full(n_samples, np.nan)
        m = self.returning
        tf, tm = self.t_fluid_c[:m], self.t_metal_c[:m]
        flow_l_s, irr = _drive(obs, obs.flow_l_s, self.loops_open)
        out = np.empty(n_samples)
        for i in range(n_samples):
            out[i] = float(np.mean(tf[:, 0, -1]))
            if i + 1 < n_samples:
                step = distributed.advance(self.params, tf, tm, np.full(m, flow_l_s), irr, obs.t_in_c, obs.t_amb_c,
                                           dt_s=self.sample_time_s)
                tf, tm = step.t_fluid_c, step.t_metal_c
        return out

    def open_loops_outlet_c(self, mix_c: float) -> float:
        """The open loops' outlet [°C] from the outlet read, ``mix_c`` (the mix of all open
        loops), and the returning loops' models; ``mix_c`` itself when none returns, or in
        the sample their valves open (their oil reaches the outlet from the next)."""
        m = self.returning
        if not m or self._opening or not math.isfinite(mix_c) or self.loops_open <= m:
            return mix_c
        t_ret = self.t_fluid_c[:m, 0, -1]
        w_ret = oil.volumetric_heat_capacity_j_m3_k(t_ret)
        n_open = self.loops_open - m
        t_open = (self.loops_open * mix_c - float(t_ret.sum())) / n_open  # equal heat capacities
        for _ in range(_MIX_ITERATIONS):
            w_open = float(oil.volumetric_heat_capacity_j_m3_k(t_open))
            total = n_open * w_open + float(w_ret.sum())
            t_open = (mix_c * total - float((w_ret * t_ret).sum())) / (n_open * w_open)
        return t_open
