"""A second implementation of the field's steady state, for tests: the same ordinary
differential equation in x, integrated one field at a time by scipy's adaptive DOP853
(rtol 1e-10, steps no longer than a cell) in plain scalar Python."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from workbench.physics import oil
from workbench.physics.field import L_S_PER_M3_S, FieldParameters


def _metal_excess_c(absorbed_w_m: float, hx: float, fluid_excess_c: float, width_m: float) -> float:
    s_lin = (absorbed_w_m + hx * fluid_excess_c) / hx
    if s_lin <= 0.06133 / 0.00249:
        return s_lin
    qa, qb, qc = 0.00249 * width_m, hx - 0.06133 * width_m, -(absorbed_w_m + hx * fluid_excess_c)
    return (-qb + math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)


def reference_outlet_c(p: FieldParameters, irradiance_w_m2: float, t_in_c: float, t_amb_c: float,
                       flow_total_l_s: float, x_m: np.ndarray | None = None) -> np.ndarray:
    """Steady fluid temperature [°C] at ``x_m`` (default: the outlet)."""
    q = flow_total_l_s / p.n_loops / L_S_PER_M3_S
    a = p.optical_efficiency * p.aperture_width_m * max(irradiance_w_m2, 0.0)
    la, lp = p.active_length_m, p.n_passive_cells * p.dx_m

    def rhs(x: float, y: np.ndarray) -> list[float]:
        tf = float(y[0])
        rc = float(oil.volumetric_heat_capacity_j_m3_k(tf)) * q
        if x <= la:
            hx = float(p.inner_perimeter_m * oil.metal_fluid_coefficient_w_m2_k(tf, max(q, p.ht_min_flow_m3_s)))
            tm = t_amb_c + _metal_excess_c(a, hx, tf - t_amb_c, p.aperture_width_m)
            return [hx * (tm - tf) / rc]
        return [-p.passive_loss_w_m_k * (tf - t_amb_c) / rc]

    sol = solve_ivp(rhs, (0.0, la + lp), [t_in_c], method="DOP853", rtol=1e-10, atol=1e-8, dense_output=True,
                    max_step=p.dx_m)
    return sol.sol(np.array([la + lp]) if x_m is None else np.asarray(x_m))[0]
