"""An announced reconnection prepared: the open loops heated ahead of the stagnant oil.

When loops that were out are reconnected, the oil that has stood in their passive pipes
reaches the outlet header first. In that sample the outlet is the mix of the m returning
loops at T_s and the N − m open ones at T_open, T_mix ≈ (m/N)·T_s + (1 − m/N)·T_open (equal
flow shares), and no control action at or after the opening changes it: on paper-5.3 two
loops of 80 °C oil in ten at 255 °C make a dip of 35 °C. Only the open loops' temperature
before the opening does. For the mix to stay within D of the set point r,

    T_open ≥ (r − D − (m/N)·T_s) / (1 − m/N).

A reconnection the operators announce (:attr:`workbench.loop.Observation.loops_open_next`)
is prepared so: from ``lead_s`` before it, the set point handed to the controller is raised
to that T_open, never lowered, and capped at ``max_c``. Once the loops are back and their
outlet is modelled (:mod:`workbench.diagnosis.returning_loops`), the raise is the set point
that holds the mix at r while they warm (:meth:`ReconnectionPreheat.reference`); where it is
not, the raise is held until one loop volume has passed at the flow per loop (the stagnant
oil and the cold receivers flushing; at most ``hold_s``), then falls back to nothing over
``hold_s``. Every entry of a
previewing controller's reference is raised by the same rule at its own time, so the
controller sees the fall coming. T_s is estimated from the nominal field: each loop's
outlet when it went out (the outlet reading when the valve states' count of open loops
fell) cooled, over the time it has been out, as stagnant passive-pipe oil
(:func:`workbench.physics.stagnant_pipe.stagnant_pipe_c`) at the ambient reading. Which
loops come back is not reported: the m returning are taken to be the m longest out, the
coldest.

Examples
--------
>>> from workbench.loop import Observation
>>> pre = ReconnectionPreheat(n_loops=10, sample_time_s=15.0, dip_c=10.0, max_c=288.0, lead_s=480.0, hold_s=300.0)
>>> obs = Observation(47000.0, 255.0, 170.0, 900.0, 30.0, 6.0, loops_open=8)  # two loops go out
>>> pre.reference(obs, 255.0)
255.0
>>> later = Observation(49700.0, 255.0, 170.0, 900.0, 30.0, 6.0, loops_open=8, loops_open_next=(49980.0, 10))
>>> round(pre.reference(later, 255.0), 1)  # 4 min 40 s before they return
287.1
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from workbench.diagnosis.returning_loops import ReturningLoops
from workbench.loop import Observation, Reference
from workbench.physics.field import L_S_PER_M3_S, NOMINAL_FIELD, FieldParameters
from workbench.physics.stagnant_pipe import stagnant_pipe_c

__all__ = ["ReconnectionPreheat"]


class _Plan(NamedTuple):
    time_s: float  # when the loops return [s of day]
    share: float  # m/N of the loops returning [-]
    stagnant_c: float  # T_s, their oil's estimated temperature then [°C]
    flush_s: float  # one loop volume at the flow per loop [s]
    followed: bool = False  # the returning loops' outlet is known: the mix is followed


class ReconnectionPreheat:
    """The set point raised around an announced reconnection (module docstring).

    Parameters
    ----------
    n_loops : int
        N, the field's loops.
    sample_time_s : float
        Ts [s], the spacing of a previewing controller's reference entries.
    dip_c : float
        D, the dip below the set point allowed in the mix as the valves open [°C].
    max_c : float
        Highest raised set point [°C].
    lead_s, hold_s : float
        How long before the announced reconnection the set point is raised, and over how
        long after the flush the raise falls back [s] (``lead_s`` = 0 switches the
        preparation off).
    field : FieldParameters
        The nominal field whose passive pipes the stagnant oil stands in.
    follow_delay_s : float
        How late the raise follows the returning loops' forecast outlet once they are back
        [s], rounded to whole samples (see :meth:`reference`).
    """

    def __init__(self, n_loops: int, sample_time_s: float, dip_c: float, max_c: float, lead_s: float, hold_s: float,
                 field: FieldParameters = NOMINAL_FIELD, follow_delay_s: float = 0.0) -> None:
        self.n_loops, self.sample_time_s = n_loops, sample_time_s
        self.follow_delay = int(round(follow_delay_s / sample_time_s))  # [samples]
        self.dip_c, self.max_c, self.lead_s, self.hold_s = dip_c, max_c, lead_s, hold_s
        self.field = field
        self.loops_open = n_loops
        self._out: list[tuple[float, float]] = []  # (time out [s of day], outlet then [°C]) per loop out
        self._plan: _Plan | None = None
        self.raise_c = 0.0  # the raise of r(k) in the last sample [°C]

    def _track(self, obs: Observation, t_out_c: float) -> None:
        """Loops going out are recorded with the outlet reading; loops coming back removed
        (the longest out first)."""
        n = self.n_loops if obs.loops_open is None else min(int(obs.loops_open), self.n_loops)
        if n < self.loops_open:
            self._out.extend([(obs.time_s, t_out_c)] * (self.loops_open - n))
        elif n > self.loops_open:
            del self._out[: n - self.loops_open]
        self.loops_open = n

    def _stagnant_c(self, m: int, at_s: float, t_amb_c: float) -> float:
        """Mean estimated temperature [°C] at ``at_s`` of the m loops longest out."""
        return float(np.mean([stagnant_pipe_c(t0, t_amb_c, max(0.0, at_s - t_out), self.field)
                              for t_out, t0 in self._out[:m]]))

    def _update_plan(self, obs: Observation) -> None:
        plan, t = self._plan, obs.time_s
        if plan is not None and t >= plan.time_s:  # under way: kept until the hold is over
            self._plan = plan if t <= plan.time_s + plan.flush_s + self.hold_s else None
            return
        nxt = obs.loops_open_next
        m = 0 if nxt is None else min(nxt[1], self.n_loops) - self.loops_open
        usable = bool(self._out) and math.isfinite(obs.t_amb_c) and m < self.n_loops
        if self.lead_s <= 0 or m <= 0 or nxt[0] - t > self.lead_s or not usable:
            self._plan = None
            return
        m = min(m, len(self._out))
        q_loop_m3_s = obs.flow_l_s / self.n_loops / L_S_PER_M3_S  # u, the flow per loop once all are open
        flush_s = self.field.loop_volume_m3 / q_loop_m3_s if q_loop_m3_s > 0 else self.hold_s
        self._plan = _Plan(nxt[0], m / self.n_loops, self._stagnant_c(m, nxt[0], obs.t_amb_c),
                           min(flush_s, self.hold_s) if math.isfinite(flush_s) else self.hold_s)

    def reference(self, obs: Observation, reference_c: Reference, t_out_c: float | None = None,
                  returning: ReturningLoops | None = None) -> Reference:
        """The set point (scalar or preview array, as given) to hand the controller at ``obs``.

        ``t_out_c`` is the outlet the supervisor trusts [°C] (default the reading): what a loop
        going out this sample starts from (the set point now where it is not finite).
        ``returning`` forecasts the returning loops' outlet T_r at the entries' times [°C], once
        they are back (:meth:`ReturningLoops.forecast_c
        <workbench.diagnosis.returning_loops.ReturningLoops.forecast_c>`; NaN where not
        known): while it is known the open loops' set point is the one that puts the mix at
        the set point, (r − (m/N)·T_r)/(1 − m/N), capped, instead of the held raise. Each
        entry takes T_r of ``follow_delay_s`` earlier (the first entry's where that is
        before now): a one-move MPC meets a falling set point over its whole horizon with
        one early move, which pulls the open loops down ahead of the returning loops'
        warming; following one minute late balances it (docs/diagnosis.md has the sweep).
        """
        scalar = np.ndim(reference_c) == 0
        r = np.atleast_1d(np.asarray(reference_c, dtype=float))
        t_out = obs.t_out_c if t_out_c is None else t_out_c
        self._track(obs, t_out if math.isfinite(t_out) else float(r[0]))
        self._update_plan(obs)
        plan = self._plan
        if plan is None:
            self.raise_c = 0.0
            return reference_c
        times = obs.time_s + self.sample_time_s * np.arange(r.size)
        back = returning is not None and obs.time_s >= plan.time_s
        ret = returning.forecast_c(r.size) if back else np.full(r.size, np.nan)
        ret = np.concatenate([np.full(self.follow_delay, ret[0]), ret])[: r.size]
        if np.isfinite(ret[0]):  # known only once the loops are back
            self._plan = plan = plan._replace(followed=True)
        if plan.followed:  # back in service: the mix held at the set point while they warm
            target = np.minimum(self.max_c, (r - plan.share * ret) / (1.0 - plan.share))
            raised = r + np.where(np.isfinite(target), np.maximum(target - r, 0.0), 0.0)
            self._plan = plan if np.isfinite(ret[0]) else None
        else:
            target = np.minimum(self.max_c, (r - self.dip_c - plan.share * plan.stagnant_c) / (1.0 - plan.share))
            since = times - plan.time_s - plan.flush_s
            after = np.clip(since / self.hold_s, 0.0, 1.0) if self.hold_s > 0 else (since > 0) * 1.0
            weight = np.where(times >= plan.time_s - self.lead_s, 1.0 - after, 0.0)
            raised = r + weight * np.maximum(target - r, 0.0)
        self.raise_c = float(raised[0] - r[0])
        return float(raised[0]) if scalar else raised
