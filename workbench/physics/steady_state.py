"""Steady state of the field's equations, independent of the simulator's grid.

With all loops open and constant sun, inlet and flow, the oil's temperature along a loop
obeys an ordinary differential equation in x: the metal is in local balance on the active
section and the passive pipe only loses heat. Integrated by an adaptive Runge–Kutta method,
it gives the exact steady state of the simulator's equations; root finding on it gives the
flow that holds a given outlet temperature, and the optical efficiency that meets the
literature's operating point.

Examples
--------
>>> from workbench.physics.field import NOMINAL_FIELD
>>> round(steady_state_flow_l_s(NOMINAL_FIELD, 920.0, 185.0, 25.0, 260.0), 2)  # the calibration point
7.0
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from workbench.errors import ConfigError
from workbench.physics import oil
from workbench.physics.field import L_S_PER_M3_S, NOMINAL_FIELD, FieldParameters
from workbench.physics.pump import PumpConfig

__all__ = ["steady_state_profile", "steady_state_outlet_c", "steady_state_flow_l_s",
           "calibrate_optical_efficiency", "steady_flow_in_pump_range"]


def _metal_excess_c(absorbed_w_m: float, hx: float, fluid_excess_c: float, width_m: float) -> float:
    """Tm − Ta solving the metal balance a = G·Hl(Tm)·(Tm − Ta) + hx·(Tm − Tf) at steady state."""
    s_lin = (absorbed_w_m + hx * fluid_excess_c) / hx
    s0 = 0.06133 / 0.00249  # where Hl turns positive
    if s_lin <= s0:
        return s_lin
    qa = 0.00249 * width_m
    qb = hx - 0.06133 * width_m
    qc = -(absorbed_w_m + hx * fluid_excess_c)
    return (-qb + math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)


def steady_state_profile(
    params: FieldParameters,
    irradiance_w_m2: float,
    t_in_c: float,
    t_amb_c: float,
    flow_total_l_s: float,
    x_m: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady fluid and metal temperature along a loop (all loops open) [°C].

    Integrates dTf/dx = Li·Ht·(Tm − Tf)/(ρf·Cf·q) with the metal in local balance on the
    active section and dTf/dx = −Up·(Tf − Ta)/(ρf·Cf·q) on the passive one, by an adaptive
    Runge–Kutta method (rtol 1e-10): the exact steady state of the simulator's equations,
    independent of its grid. Returns (Tf(x), Tm(x)) at ``x_m`` (default: the outlet only);
    Tm on the passive section is reported equal to Tf.
    """
    if flow_total_l_s <= 0:
        raise ConfigError(f"flow_total_l_s must be positive for a steady state, got {flow_total_l_s!r}")
    p = params
    q = flow_total_l_s / p.n_loops / L_S_PER_M3_S
    a = p.optical_efficiency * p.aperture_width_m * max(irradiance_w_m2, 0.0)
    la, lp = p.active_length_m, p.n_passive_cells * p.dx_m

    def hx_of(tf: float) -> float:
        return float(p.inner_perimeter_m * oil.metal_fluid_coefficient_w_m2_k(tf, max(q, p.ht_min_flow_m3_s)))

    def rhs(x: float, y: np.ndarray) -> list[float]:
        tf = float(y[0])
        rc = float(oil.volumetric_heat_capacity_j_m3_k(tf)) * q
        if x <= la:
            hx = hx_of(tf)
            tm = t_amb_c + _metal_excess_c(a, hx, tf - t_amb_c, p.aperture_width_m)
            return [hx * (tm - tf) / rc]
        return [-p.passive_loss_w_m_k * (tf - t_amb_c) / rc]

    x_eval = np.array([la + lp]) if x_m is None else np.asarray(x_m, dtype=float)
    sol = solve_ivp(rhs, (0.0, la + lp), [t_in_c], method="DOP853", rtol=1e-10, atol=1e-8,
                    dense_output=True, max_step=p.dx_m)
    tf = sol.sol(x_eval)[0]
    tm = np.array([
        t_amb_c + _metal_excess_c(a, hx_of(v), v - t_amb_c, p.aperture_width_m) if x <= la else v
        for x, v in zip(x_eval, tf)
    ])
    return tf, tm


def steady_state_outlet_c(
    params: FieldParameters, irradiance_w_m2: float, t_in_c: float, t_amb_c: float, flow_total_l_s: float
) -> float:
    """Steady field outlet temperature [°C] at a given total flow (all loops open)."""
    tf, _ = steady_state_profile(params, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s)
    return float(tf[-1])


def steady_state_flow_l_s(
    params: FieldParameters,
    irradiance_w_m2: float,
    t_in_c: float,
    t_amb_c: float,
    t_out_c: float,
    bracket_l_s: tuple[float, float] = (0.5, 60.0),
) -> float:
    """Total field flow [l/s] whose steady outlet temperature is ``t_out_c`` (all loops open).

    Raises
    ------
    ConfigError
        If no flow in ``bracket_l_s`` reaches ``t_out_c`` (e.g. too little sun for that rise).
    """
    if not t_out_c > t_in_c:
        raise ConfigError(f"t_out_c ({t_out_c}) must exceed t_in_c ({t_in_c}) for a heated steady state")

    def gap(q: float) -> float:
        return steady_state_outlet_c(params, irradiance_w_m2, t_in_c, t_amb_c, q) - t_out_c

    lo, hi = bracket_l_s
    # secant iterations from the energy balance's flow (a few solves); bracketed root finding
    # where they do not settle inside the bracket
    guess = _energy_balance_flow_l_s(params, irradiance_w_m2, t_in_c, t_out_c)
    if lo < guess < hi:
        q_secant = _secant(gap, guess, lo, hi)
        if q_secant is not None:
            return q_secant
    g_lo, g_hi = gap(lo), gap(hi)
    if g_lo < 0 or g_hi > 0:
        raise ConfigError(
            f"t_out_c={t_out_c} °C is not reachable with total flow in {bracket_l_s} l/s at "
            f"irradiance {irradiance_w_m2} W/m², t_in {t_in_c} °C, t_amb {t_amb_c} °C "
            f"(outlet spans {g_hi + t_out_c:.1f}..{g_lo + t_out_c:.1f} °C)"
        )
    return float(brentq(gap, lo, hi, xtol=1e-9, rtol=1e-12))


def _energy_balance_flow_l_s(params: FieldParameters, irradiance_w_m2: float, t_in_c: float, t_out_c: float) -> float:
    """The total flow [l/s] that takes all the absorbed sun, less nothing, from inlet to outlet:
    a first guess of the steady flow (the losses make the true one a few per cent lower)."""
    p = params
    absorbed_w = p.optical_efficiency * p.aperture_width_m * max(irradiance_w_m2, 0.0) * p.active_length_m * p.n_loops
    rho_c = float(oil.volumetric_heat_capacity_j_m3_k(0.5 * (t_in_c + t_out_c)))
    return 0.95 * absorbed_w / (rho_c * (t_out_c - t_in_c)) * L_S_PER_M3_S


def _secant(gap: Callable[[float], float], q0: float, lo: float, hi: float, max_iter: int = 12) -> float | None:
    """The root of ``gap`` by secant steps from ``q0``, or None when a step leaves [lo, hi] or
    it does not settle (the caller then brackets the root)."""
    q1 = q0 * 0.97
    g0, g1 = gap(q0), gap(q1)
    for _ in range(max_iter):
        if g1 == g0:
            return None
        q2 = q1 - g1 * (q1 - q0) / (g1 - g0)
        if not lo < q2 < hi:
            return None
        g2 = gap(q2)
        # settled: a step below 1e-8 l/s, or an outlet within 1e-6 °C (the steady solution's own
        # accuracy: rtol 1e-10 leaves ~5e-7 °C of noise, below which no root finder can go)
        if abs(q2 - q1) < 1e-8 or abs(g2) < 1e-6:
            return float(q2)
        q0, g0, q1, g1 = q1, g1, q2, g2
    return None


def calibrate_optical_efficiency(
    irradiance_w_m2: float = 920.0,
    t_in_c: float = 185.0,
    t_amb_c: float = 25.0,
    t_out_c: float = 260.0,
    flow_total_l_s: float = 7.0,
    params: FieldParameters | None = None,
) -> float:
    """Optical efficiency n0 [-] at which the steady state meets the operating point of the
    literature (defaults: 920 W/m², inlet 185 °C, ambient 25 °C, outlet 260 °C at 7.0 l/s)."""
    base = params or NOMINAL_FIELD

    def gap(n0: float) -> float:
        p = replace(base, optical_efficiency=n0)
        return steady_state_outlet_c(p, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s) - t_out_c

    return float(brentq(gap, 0.2, 1.0, xtol=1e-10))




def steady_flow_in_pump_range(params: FieldParameters, pump: PumpConfig, irradiance_w_m2: float, t_in_c: float,
                              t_amb_c: float, t_out_c: float) -> float:
    """Total flow [l/s] whose steady outlet is ``t_out_c``, brought into the pump's range
    (the pump's minimum when no flow reaches it: too little sun for that rise).

    Examples
    --------
    >>> from workbench.physics.field import NOMINAL_FIELD
    >>> from workbench.physics.pump import ACUREX_PUMP
    >>> steady_flow_in_pump_range(NOMINAL_FIELD, ACUREX_PUMP, 50.0, 180.0, 25.0, 260.0)
    2.0
    """
    try:
        q = steady_state_flow_l_s(params, irradiance_w_m2, t_in_c, t_amb_c, t_out_c)
    except ConfigError:
        q = pump.min_total_l_s
    return pump.clip(q)
