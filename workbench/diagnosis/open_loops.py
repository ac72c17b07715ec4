"""Which loops are open, and the flush after a reconnection (the supervisor's rule 8).

Which loops are connected is an operator's action, and the control room's valve states
report it (:attr:`workbench.loop.Observation.loops_open`). A controller's u is the flow per
loop as if all loops were open, so with n of N loops open the pump must be asked for n·u in
total, and the controller shown the measured flow · N/n, for the open loops to get the flow
it meant: a disconnection then leaves the outlet where the controller's model has it.

When loops are reconnected, their stagnant oil, cooled in the dark, and their cold
receivers flush through the outlet for a few minutes: the outlet reading is then the mix of
the open loops and of that oil, not what the controller controls. The flush lasts until
the reading is back within a tolerance of the model's estimate of the outlet (so that its
return is no step), or ``flush_samples`` at most.

Examples
--------
>>> loops = OpenLoops(n_loops=10, flush_samples=40, tolerance_c=5.0)
>>> loops.observe(8), loops.share
(<Event.LOOPS_DISCONNECTED: 'loops disconnected'>, 0.8)
>>> loops.observe(10), loops.flushing
(<Event.LOOPS_RECONNECTED: 'loops reconnected'>, True)
>>> loops.end_flush(raw_c=230.0, estimate_c=255.0); loops.flushing  # still 25 °C below
True
>>> loops.end_flush(raw_c=252.0, estimate_c=255.0); loops.flushing
False
"""

from __future__ import annotations

import math

from workbench.diagnosis.events import Event

__all__ = ["OpenLoops"]


class OpenLoops:
    """The count of open loops [-] and the state of a reconnection's flush.

    Parameters
    ----------
    n_loops : int
        N, the field's loops.
    flush_samples : int
        Longest flush [samples] (0: no flush).
    tolerance_c : float
        A flush ends when the reading is back within this of the model's estimate [°C].
    """

    def __init__(self, n_loops: int, flush_samples: int, tolerance_c: float) -> None:
        self.n_loops = n_loops
        self.flush_samples = flush_samples
        self.tolerance_c = tolerance_c
        self.loops_open = n_loops
        self.flush_left = 0
        self.just_ended = False  # the flush ended in the last sample

    @property
    def share(self) -> float:
        """n / N [-]."""
        return self.loops_open / self.n_loops

    @property
    def flushing(self) -> bool:
        """A reconnected loops' oil is flushing through the outlet."""
        return self.flush_left > 0

    def observe(self, loops_open: int | None) -> Event | None:
        """Take the sample's count (None: not reported, all open); the event of a change (a
        reconnection starts a flush) or None."""
        n = self.n_loops if loops_open is None else min(int(loops_open), self.n_loops)
        event = (Event.LOOPS_RECONNECTED if n > self.loops_open else Event.LOOPS_DISCONNECTED if n < self.loops_open
                 else None)
        if event is Event.LOOPS_RECONNECTED:
            self.flush_left = self.flush_samples
        self.loops_open = n
        return event

    def end_flush(self, raw_c: float, estimate_c: float) -> None:
        """After a sample: end the flush if the reading ``raw_c`` is back within the tolerance
        of the model's estimate ``estimate_c`` [°C], else count one sample of it down."""
        back = math.isfinite(raw_c) and math.isfinite(estimate_c) and abs(raw_c - estimate_c) < self.tolerance_c
        was_flushing = self.flushing
        self.flush_left = 0 if back else max(0, self.flush_left - 1)
        self.just_ended = was_flushing and not self.flushing
