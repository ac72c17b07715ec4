"""Thermal-oil (Santotherm 55) properties and heat-transfer correlations of the ACUREX field.

Correlations from Camacho, Berenguel and Rubio, *Advanced Control of Solar Plants*
(Springer, 1997), as used by public ACUREX simulators. Temperatures in °C, everything else
SI.

Examples
--------
>>> float(density_kg_m3(250.0))
735.0
>>> float(volumetric_heat_capacity_j_m3_k(250.0)) == float(density_kg_m3(250.0) * specific_heat_j_kg_k(250.0))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["CORRELATION_RANGE_C", "density_kg_m3", "specific_heat_j_kg_k", "volumetric_heat_capacity_j_m3_k",
           "volumetric_enthalpy_j_m3", "hv", "metal_fluid_coefficient_w_m2_k", "thermal_loss_coefficient_w_m2_k"]

#: Range [°C] over which the polynomial correlations are evaluated; temperatures outside are
#: clipped for the *coefficients* only (the quartic Hv grows without bound past ~350 °C).
CORRELATION_RANGE_C = (0.0, 350.0)


def _clip(t_c: ArrayLike) -> np.ndarray:
    lo, hi = CORRELATION_RANGE_C
    return np.minimum(np.maximum(np.asarray(t_c, dtype=float), lo), hi)


def density_kg_m3(t_c: ArrayLike) -> np.ndarray:
    """Oil density ρf = 903 − 0.672·T [kg/m³], T in °C."""
    return 903.0 - 0.672 * _clip(t_c)


def specific_heat_j_kg_k(t_c: ArrayLike) -> np.ndarray:
    """Oil specific heat Cf = 1820 + 3.478·T [J/(kg·K)], T in °C."""
    return 1820.0 + 3.478 * _clip(t_c)


def volumetric_heat_capacity_j_m3_k(t_c: ArrayLike) -> np.ndarray:
    """ρf·Cf [J/(m³·K)]: the product of :func:`density_kg_m3` and :func:`specific_heat_j_kg_k`."""
    t = _clip(t_c)
    return (903.0 - 0.672 * t) * (1820.0 + 3.478 * t)


def volumetric_enthalpy_j_m3(t_c: ArrayLike) -> np.ndarray:
    """∫₀ᵀ ρf(τ)·Cf(τ) dτ [J/m³]: heat per cubic metre of flow to warm the oil from 0 °C to T.

    Closed form of the product polynomial ρf·Cf = 1643460 + 1917.594·T − 2.337216·T².
    The power a volumetric flow q [m³/s] gains between T1 and T2 is
    ``q * (volumetric_enthalpy_j_m3(T2) - volumetric_enthalpy_j_m3(T1))`` [W].
    """
    t = _clip(t_c)
    return 1643460.0 * t + 958.797 * t**2 - 0.779072 * t**3


def hv(t_c: ArrayLike) -> np.ndarray:
    """Temperature factor of the metal–fluid coefficient, Hv(T) [W·s^0.8/(m^4.4·K)].

    Hv = 2.17e6 − 5.01e4·T + 4.53e2·T² − 1.64·T³ + 2.1e-3·T⁴ (T in °C).
    """
    t = _clip(t_c)
    return 2.17e6 + t * (-5.01e4 + t * (4.53e2 + t * (-1.64 + t * 2.1e-3)))  # Horner form


def metal_fluid_coefficient_w_m2_k(t_c: ArrayLike, flow_m3_s: ArrayLike) -> np.ndarray:
    """Metal–fluid heat-transfer coefficient Ht = Hv(T)·q^0.8 [W/(m²·K)], q per loop in m³/s."""
    q = np.maximum(np.asarray(flow_m3_s, dtype=float), 0.0)
    return hv(t_c) * q**0.8


def thermal_loss_coefficient_w_m2_k(t_c: ArrayLike, t_amb_c: ArrayLike) -> np.ndarray:
    """Thermal loss coefficient Hl = 0.00249·(T − Ta) − 0.06133 [W/(m²·K)] over the aperture.

    Negative values (below about 25 K above ambient, outside the fit) are clipped to zero so
    that the receiver never gains heat from a cooler ambient.
    """
    dt = np.asarray(t_c, dtype=float) - np.asarray(t_amb_c, dtype=float)
    return np.maximum(0.00249 * dt - 0.06133, 0.0)
