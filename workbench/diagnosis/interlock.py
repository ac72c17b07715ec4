"""The overheating interlock (the supervisor's rule 7): defocus collectors above a limit.

Above ``defocus_above_c`` a further ``defocus_step`` of the collectors is defocused each
sample, and refocused below ``refocus_below_c``; between the two the focus is held. An
unknown outlet (NaN) changes nothing, and ``defocus_step = 0`` switches the interlock off.

Examples
--------
>>> from workbench.diagnosis.supervisor_config import SupervisorConfig
>>> c = SupervisorConfig()
>>> lock = OverheatInterlock(c)
>>> lock.update(c.defocus_above_c + 1.0) == 1.0 - c.defocus_step
True
>>> lock.update(c.refocus_below_c - 1.0)
1.0
"""

from __future__ import annotations

import math

from workbench.diagnosis.supervisor_config import SupervisorConfig

__all__ = ["OverheatInterlock"]


class OverheatInterlock:
    """The share of the collectors focused [-], updated from the outlet each sample."""

    def __init__(self, config: SupervisorConfig) -> None:
        self.config = config
        self.focus = 1.0

    def update(self, t_out_c: float) -> float:
        """The focus after a sample whose (corrected) outlet reading is ``t_out_c`` [°C]."""
        c = self.config
        if math.isfinite(t_out_c) and c.defocus_step > 0:
            if t_out_c > c.defocus_above_c:
                self.focus = max(0.0, self.focus - c.defocus_step)
            elif t_out_c < c.refocus_below_c:
                self.focus = min(1.0, self.focus + c.defocus_step)
        return self.focus
