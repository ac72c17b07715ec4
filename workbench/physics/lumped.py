"""The lumped energy balance of the whole field: one temperature, literature coefficients.

The field as one well-mixed volume (Camacho, Berenguel and Rubio, *Advanced Control of Solar
Plants*, 1997, ch. 4)::

    C dT/dt = η0S·I − Hl·(T̄ − Ta) − q·ρc(T̄)·(T − Tin),     T̄ = (T + Tin)/2

with the effective optical area η0S, the loss coefficient Hl and the heat capacity C of the
literature. At steady state it gives the flow that holds an outlet temperature (the
feedforward of the classic controller); stepped in time it is an observer whose error is a
residual of the diagnosis. It has no transport delay: it is right at steady state and
wrong, for a loop's residence time, after a fast change.

Examples
--------
>>> m = LUMPED_ACUREX
>>> q = m.steady_flow_total_l_s(260.0, 900.0, 180.0, 25.0)
>>> round(q, 2)
6.31
>>> bool(abs(m.step_c(260.0, q, 900.0, 180.0, 25.0, 15.0) - 260.0) < 0.05)  # nearly steady
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from workbench.physics import oil
from workbench.physics.field import L_S_PER_M3_S
from workbench.validation import require_positive

__all__ = ["LumpedField", "LUMPED_ACUREX"]


@dataclass(frozen=True)
class LumpedField:
    """Coefficients of the lumped model.

    Attributes
    ----------
    optical_area_m2 : float
        η0·S, effective optical area of the whole field [m²]: 1322 (lumped ACUREX model).
    loss_w_k : float
        Hl, lumped loss coefficient of the field [W/K]: 1050.
    capacity_j_k : float
        C, lumped heat capacity of the field's oil and metal [J/K]: 2267 kJ/K.
    """

    optical_area_m2: float = 1322.0
    loss_w_k: float = 1050.0
    capacity_j_k: float = 2.267e6

    def __post_init__(self) -> None:
        require_positive(self, "optical_area_m2", "loss_w_k", "capacity_j_k")

    def steady_flow_total_l_s(self, t_out_c: float, irradiance_w_m2: float, t_in_c: float, t_amb_c: float) -> float:
        """Total flow [l/s] at which the lumped balance holds ``t_out_c`` at steady state:
        η0S·I = Hl·(T̄ − Ta) + q·∫_{Tin}^{Tout} ρc dT (0 when the losses exceed the sun)."""
        mean_c = 0.5 * (t_in_c + t_out_c)
        net_w = self.optical_area_m2 * max(irradiance_w_m2, 0.0) - self.loss_w_k * (mean_c - t_amb_c)
        per_m3 = float(oil.volumetric_enthalpy_j_m3(t_out_c) - oil.volumetric_enthalpy_j_m3(t_in_c))
        return max(net_w, 0.0) / per_m3 * L_S_PER_M3_S

    def step_c(self, t_c: ArrayLike, flow_total_l_s: ArrayLike, irradiance_w_m2: ArrayLike, t_in_c: ArrayLike,
               t_amb_c: ArrayLike, dt_s: float) -> np.ndarray:
        """The temperature [°C] after ``dt_s`` [s] from ``t_c``, one explicit Euler step of the
        balance; elementwise over arrays (numbers give a 0-d result)."""
        q_m3 = np.asarray(flow_total_l_s, dtype=float) / L_S_PER_M3_S
        mean_c = 0.5 * (np.asarray(t_c, dtype=float) + t_in_c)
        power = (self.optical_area_m2 * np.maximum(irradiance_w_m2, 0.0) - self.loss_w_k * (mean_c - t_amb_c)
                 - q_m3 * oil.volumetric_heat_capacity_j_m3_k(mean_c) * (t_c - np.asarray(t_in_c, dtype=float)))
        return t_c + dt_s * power / self.capacity_j_k


#: The literature's lumped ACUREX field.
LUMPED_ACUREX = LumpedField()
