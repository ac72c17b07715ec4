"""The simulated plant: the state of every loop of a batch of ACUREX fields.

:class:`AcurexField` holds the oil and metal temperatures and advances them by the PDE of
:mod:`workbench.physics.distributed`. Arrays are shaped ``(batch, loop, cell)``: many
independent fields at once, each on its own trajectory.

Examples
--------
>>> field = AcurexField(batch_size=2)
>>> field.set_steady_state(900.0, 180.0, 25.0, [6.0, 8.0])
>>> out = field.step([6.0, 8.0], 900.0, 180.0, 25.0)
>>> bool(out.t_out_c[0] > out.t_out_c[1])  # less flow, hotter outlet
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from workbench.physics import distributed
from workbench.physics.distributed import FieldOutput
from workbench.physics.field import NOMINAL_FIELD, FieldParameters

__all__ = ["AcurexField"]


class AcurexField:
    """The ACUREX field PDE, vectorised over loops and a leading batch of independent fields.

    Parameters
    ----------
    params : FieldParameters
        Physics and grid of the simulated plant (default the field as designed).
    batch_size : int
        Number of independent fields simulated at once.
    t_init_c : float
        Initial uniform temperature of oil and metal [°C] (see also :meth:`set_steady_state`).
    """

    def __init__(self, params: FieldParameters | None = None, batch_size: int = 1, t_init_c: float = 150.0) -> None:
        self.params = params or NOMINAL_FIELD
        self.t_fluid_c, self.t_metal_c = distributed.uniform_state(self.params, batch_size, t_init_c)
        self.batch_size = self.t_fluid_c.shape[0]
        self.substeps_last = 0

    @property
    def cell_centres_m(self) -> np.ndarray:
        """Position of each fluid cell's centre along the loop, from the inlet [m]."""
        return distributed.cell_centres_m(self.params)

    def set_steady_state(self, irradiance_w_m2: ArrayLike, t_in_c: ArrayLike, t_amb_c: ArrayLike,
                         flow_total_l_s: ArrayLike) -> None:
        """Set every field to the steady profile of the same equations (all loops open);
        each argument is a scalar or one value per field."""
        b = self.batch_size
        args = [distributed.as_batch(n, a, b) for n, a in (("irradiance_w_m2", irradiance_w_m2), ("t_in_c", t_in_c),
                                                            ("t_amb_c", t_amb_c), ("flow_total_l_s", flow_total_l_s))]
        self.t_fluid_c, self.t_metal_c = distributed.steady_state(self.params, *args)

    def state(self) -> dict[str, np.ndarray]:
        """Copy of the state (fluid and metal temperatures, (B, L, cells))."""
        return {"t_fluid_c": self.t_fluid_c.copy(), "t_metal_c": self.t_metal_c.copy()}

    def step(self, flow_total_l_s: ArrayLike, irradiance_w_m2: ArrayLike, t_in_c: ArrayLike, t_amb_c: ArrayLike,
             loop_open: ArrayLike | None = None, optical_factor: ArrayLike | None = None,
             dt_s: float = 15.0, heat_loss_factor: ArrayLike | None = None,
             flow_share: ArrayLike | None = None) -> FieldOutput:
        """Advance every field by one sample (see :func:`workbench.physics.distributed.advance`
        for the arguments and their units)."""
        step = distributed.advance(self.params, self.t_fluid_c, self.t_metal_c, flow_total_l_s, irradiance_w_m2,
                                   t_in_c, t_amb_c, loop_open, optical_factor, dt_s, heat_loss_factor, flow_share)
        self.t_fluid_c, self.t_metal_c = step.t_fluid_c, step.t_metal_c
        self.substeps_last = step.substeps
        return step.output
