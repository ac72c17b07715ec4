"""Timed, composable fault schedules, and the paper's experiment 5.3 schedule.

A :class:`FaultSchedule` holds faults and, for one run, the memory of the stateful ones
(a stuck sensor remembers its held value). The runner calls its three hooks each sample.

Examples
--------
>>> schedule = FaultSchedule(paper_5_3_faults())
>>> schedule.active_labels(46980.0 + 60.0)  # 13:04
['loop_disconnection']
>>> schedule.apply_measurement(55200.0, {"t_out_c": 250.0, "t_in_c": 180.0})["t_out_c"]  # 15:20
260.0
"""

from __future__ import annotations

from typing import Any, Iterable

from workbench.signals import clock_s
from workbench.sim.faults import Fault, InletPerturbation, LoopDisconnection, ProcessInputs, SensorOffset

__all__ = ["FaultSchedule", "paper_5_3_faults"]


class FaultSchedule:
    """Faults applied in order; each fault's hooks run only while it is active."""

    def __init__(self, faults: Iterable[Fault] = ()) -> None:
        self.faults: tuple[Fault, ...] = tuple(faults)
        self._memory: list[dict[str, Any]] = [{} for _ in self.faults]

    def reset(self) -> None:
        """Forget the memory of stateful faults (a new run)."""
        self._memory = [{} for _ in self.faults]

    def _active(self, t_s: float):
        for fault, memory in zip(self.faults, self._memory):
            if fault.active(t_s):
                yield fault, memory
            else:
                memory.clear()

    def apply_process(self, t_s: float, process: ProcessInputs) -> ProcessInputs:
        """Parameter and process faults active at ``t_s`` act on ``process`` (in place, returned)."""
        for fault, memory in self._active(t_s):
            fault.apply_process(t_s, process, memory)
        return process

    def apply_flow(self, t_s: float, flow_total_l_s: float) -> float:
        """Flow the pump delivers [l/s], from the fault-free flow after the pump's limits."""
        for fault, memory in self._active(t_s):
            flow_total_l_s = fault.apply_flow(t_s, flow_total_l_s, memory)
        return flow_total_l_s

    def apply_measurement(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        """Sensor faults active at ``t_s`` act on ``readings`` (in place, returned)."""
        for fault, memory in self._active(t_s):
            fault.apply_measurement(t_s, readings, memory)
        return readings

    def active_labels(self, t_s: float) -> list[str]:
        """Ground-truth labels of the faults active at ``t_s``."""
        return [f.label for f in self.faults if f.active(t_s)]

    def change_times_s(self) -> list[float]:
        """Onsets and ends of all faults [s of day]."""
        return sorted({t for f in self.faults for t in (f.start_s, f.end_s)})


def paper_5_3_faults() -> tuple[Fault, ...]:
    """Fault schedule of the paper's experiment 5.3 (31 July 2002, local time).

    Loops 6 and 4 disconnected at 13:03 and 13:07, both re-established at 13:53; inlet
    perturbation of up to 50 °C from 14:36 to 15:03 (the paper gives its size, not its sign:
    colder oil, −50 °C, is taken); outlet sensor +10 °C from 15:10 for 16 min; inlet sensor
    +10 °C from 15:37 for 9 min.
    """
    reconnect = clock_s("13:53")
    return (
        LoopDisconnection(loops=(6,), start_s=clock_s("13:03"), duration_s=reconnect - clock_s("13:03")),
        LoopDisconnection(loops=(4,), start_s=clock_s("13:07"), duration_s=reconnect - clock_s("13:07")),
        InletPerturbation(magnitude_c=-50.0, start_s=clock_s("14:36"), duration_s=clock_s("15:03") - clock_s("14:36")),
        SensorOffset(signal="t_out_c", offset=10.0, start_s=clock_s("15:10"), duration_s=16 * 60.0),
        SensorOffset(signal="t_in_c", offset=10.0, start_s=clock_s("15:37"), duration_s=9 * 60.0),
    )
