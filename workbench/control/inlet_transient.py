"""Is the measured inlet temperature in transient? The conditional-integration test of the
controllers' slow estimators.

While the inlet readings of the last ``window_samples`` span more than ``range_c``, the
outlet's error is the field's answer to a measured disturbance passing through the loops
with the oil, not a standing mismatch: the offset compensator (:mod:`workbench.control.offset`)
holds its integral, and the neural MPC holds its optical factor (:mod:`workbench.control.nmpc`).
A storage tank's smooth drift (a few °C per hour) never trips it.

Examples
--------
>>> test = InletTransient(window_samples=3, range_c=3.0)
>>> [test.update(t) for t in (180.0, 181.0, 176.0, 176.0, 176.0)]
[False, False, True, True, False]
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["InletTransient"]


class InletTransient:
    """``update(inlet_c) -> bool``: True while the window's inlet readings span more than ``range_c``.

    Parameters
    ----------
    window_samples : int
        Readings the test looks back over, the newest included.
    range_c : float
        The span [°C] above which the inlet is in transient.
    """

    def __init__(self, window_samples: int, range_c: float) -> None:
        self.range_c = range_c
        self._inlet_c: deque[float] = deque(maxlen=window_samples)

    @property
    def transient(self) -> bool:
        """True while the readings of the window span more than ``range_c``."""
        return bool(self._inlet_c) and max(self._inlet_c) - min(self._inlet_c) > self.range_c

    def update(self, inlet_c: float) -> bool:
        """Add the inlet reading ``inlet_c`` [°C] (NaN: unknown, not added); :attr:`transient`."""
        if math.isfinite(inlet_c):
            self._inlet_c.append(inlet_c)
        return self.transient
