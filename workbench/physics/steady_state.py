"""Steady state of the field's equations, independent of the simulator's grid.

With all loops open and constant sun, inlet and flow, the oil's temperature along a loop
obeys an ordinary differential equation in x: the metal is in local balance on the active
section and the passive pipe only loses heat. Integrated by the classical Runge–Kutta
method every half cell (the cell centres and faces are its nodes, and the active
section's end, where the equation changes, is one of them), it gives the steady state of
the simulator's equations to about 1e-9 °C (halving the step moves the outlet by less
than 2e-9 °C);
root finding on it gives the flow that holds a given outlet temperature, and the optical
efficiency that meets the literature's operating point. Every function is batched over
fields, so that a batch of runs starts in one integration.

Examples
--------
>>> from workbench.physics.field import NOMINAL_FIELD
>>> round(steady_state_flow_l_s(NOMINAL_FIELD, 920.0, 185.0, 25.0, 260.0), 2)  # the calibration point
7.0
"""

from __future__ import annotations

from dataclasses import replace
import numpy as np
from numpy.typing import ArrayLike

from workbench.errors import ConfigError
from workbench.physics import oil
from workbench.physics.field import L_S_PER_M3_S, NOMINAL_FIELD, FieldParameters
from workbench.physics.pump import PumpConfig

__all__ = ["steady_state_nodes", "steady_state_profile", "steady_state_outlet_c", "steady_state_flow_l_s",
           "steady_state_flows_l_s", "calibrate_optical_efficiency", "steady_flow_in_pump_range"]

#: Where Hl turns positive: metal less than this above ambient [K] loses nothing to it.
_HL_ZERO_K = 0.06133 / 0.00249


def _metal_excess_c(absorbed_w_m: np.ndarray, hx: np.ndarray, fluid_excess_c: np.ndarray,
                    width_m: float) -> np.ndarray:
    """Tm − Ta solving the metal balance a = G·Hl(Tm)·(Tm − Ta) + hx·(Tm − Tf) at steady state."""
    s_lin = (absorbed_w_m + hx * fluid_excess_c) / hx
    qa = 0.00249 * width_m
    qb = hx - 0.06133 * width_m
    qc = -(absorbed_w_m + hx * fluid_excess_c)
    with np.errstate(invalid="ignore"):
        quadratic = (-qb + np.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
    return np.where(s_lin <= _HL_ZERO_K, s_lin, quadratic)


def _batch(*values: ArrayLike) -> list[np.ndarray]:
    """The arguments as float arrays of one length (scalars broadcast)."""
    arrays = [np.atleast_1d(np.asarray(v, dtype=float)) for v in values]
    return list(np.broadcast_arrays(*arrays))


def steady_state_nodes(
    params: FieldParameters,
    irradiance_w_m2: ArrayLike,
    t_in_c: ArrayLike,
    t_amb_c: ArrayLike,
    flow_total_l_s: ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steady fluid and metal temperature [°C] along a loop of each field (all loops open),
    at the nodes every half cell from the inlet to the outlet.

    Integrates dTf/dx = Li·Ht·(Tm − Tf)/(ρf·Cf·q) with the metal in local balance on the
    active section and dTf/dx = −Up·(Tf − Ta)/(ρf·Cf·q) on the passive one. Each argument
    is a number or (B,). Returns ``(x_m (M,), t_fluid_c (B, M), t_metal_c (B, M))``; Tm on
    the passive section is reported equal to Tf.

    Examples
    --------
    >>> from workbench.physics.field import NOMINAL_FIELD
    >>> x, tf, tm = steady_state_nodes(NOMINAL_FIELD, [920.0, 500.0], 185.0, 25.0, 7.0)
    >>> float(x[-1]), tf.shape, bool(tf[0, -1] > tf[1, -1] > 185.0)
    (172.0, (2, 173), True)
    """
    p = params
    irr, t_in, t_amb, flow = _batch(irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s)
    if not np.all(flow > 0):
        raise ConfigError(f"flow_total_l_s must be positive for a steady state, got {flow.tolist()!r}")
    q = flow / p.n_loops / L_S_PER_M3_S
    absorbed = p.optical_efficiency * p.aperture_width_m * np.maximum(irr, 0.0)
    q_ht = np.maximum(q, p.ht_min_flow_m3_s)

    def hx_of(tf: np.ndarray) -> np.ndarray:
        return p.inner_perimeter_m * oil.metal_fluid_coefficient_w_m2_k(tf, q_ht)

    def metal_c(tf: np.ndarray) -> np.ndarray:  # tf (B, nodes)
        hx = p.inner_perimeter_m * oil.metal_fluid_coefficient_w_m2_k(tf, q_ht[:, None])
        excess = _metal_excess_c(absorbed[:, None], hx, tf - t_amb[:, None], p.aperture_width_m)
        return t_amb[:, None] + excess

    def active(tf: np.ndarray) -> np.ndarray:
        hx = hx_of(tf)
        tm = t_amb + _metal_excess_c(absorbed, hx, tf - t_amb, p.aperture_width_m)
        return hx * (tm - tf) / (oil.volumetric_heat_capacity_j_m3_k(tf) * q)

    def passive(tf: np.ndarray) -> np.ndarray:
        return -p.passive_loss_w_m_k * (tf - t_amb) / (oil.volumetric_heat_capacity_j_m3_k(tf) * q)

    h = 0.5 * p.dx_m
    n_active, n_passive = 2 * p.n_active_cells, 2 * p.n_passive_cells
    tf = np.empty((len(q), n_active + n_passive + 1))
    tf[:, 0] = t_in
    for j in range(n_active + n_passive):
        f = active if j < n_active else passive
        y = tf[:, j]
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        tf[:, j + 1] = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    tm = tf.copy()
    tm[:, : n_active + 1] = metal_c(tf[:, : n_active + 1])
    return h * np.arange(tf.shape[1]), tf, tm


def steady_state_profile(
    params: FieldParameters,
    irradiance_w_m2: float,
    t_in_c: float,
    t_amb_c: float,
    flow_total_l_s: float,
    x_m: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady fluid and metal temperature along a loop (all loops open) [°C], at ``x_m``
    (default: the outlet only), from :func:`steady_state_nodes`.

    ``x_m`` must be nodes of the integration: multiples of half a cell (the cell centres
    are).

    Raises
    ------
    ConfigError
        A position off the nodes or off the loop.
    """
    x, tf, tm = steady_state_nodes(params, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s)
    x_eval = np.array([x[-1]]) if x_m is None else np.asarray(x_m, dtype=float).reshape(-1)
    index = np.rint(x_eval / (x[1] - x[0])).astype(int)
    if np.any(index < 0) or np.any(index >= len(x)) or not np.allclose(x[np.clip(index, 0, len(x) - 1)], x_eval,
                                                                      rtol=0.0, atol=1e-9):
        raise ConfigError(f"x_m must be multiples of {x[1] - x[0]} m within [0, {x[-1]}] m, got {x_eval.tolist()!r}")
    return tf[0, index], tm[0, index]


def steady_state_outlet_c(
    params: FieldParameters, irradiance_w_m2: float, t_in_c: float, t_amb_c: float, flow_total_l_s: float
) -> float:
    """Steady field outlet temperature [°C] at a given total flow (all loops open)."""
    return float(steady_state_nodes(params, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s)[1][0, -1])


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
    q, reachable = steady_state_flows_l_s(params, irradiance_w_m2, t_in_c, t_amb_c, t_out_c, bracket_l_s)
    if not reachable[0]:
        lo, hi = bracket_l_s
        x, tf, _ = steady_state_nodes(params, irradiance_w_m2, t_in_c, t_amb_c, [hi, lo])
        raise ConfigError(
            f"t_out_c={t_out_c} °C is not reachable with total flow in {bracket_l_s} l/s at "
            f"irradiance {irradiance_w_m2} W/m², t_in {t_in_c} °C, t_amb {t_amb_c} °C "
            f"(outlet spans {tf[0, -1]:.1f}..{tf[1, -1]:.1f} °C)"
        )
    return float(q[0])


def steady_state_flows_l_s(
    params: FieldParameters,
    irradiance_w_m2: ArrayLike,
    t_in_c: ArrayLike,
    t_amb_c: ArrayLike,
    t_out_c: ArrayLike,
    bracket_l_s: tuple[float, float] = (0.5, 60.0),
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`steady_state_flow_l_s` for a batch of fields: ``(flow_total_l_s (B,), reachable (B,))``,
    the flow NaN where no flow in ``bracket_l_s`` reaches ``t_out_c``.

    Secant steps from the energy balance's flow run on all fields at once (each step one
    batched integration); a field whose steps leave the bracket is solved by bracketed root
    finding alone.

    Raises
    ------
    ConfigError
        An outlet not above its inlet.

    Examples
    --------
    >>> from workbench.physics.field import NOMINAL_FIELD
    >>> q, ok = steady_state_flows_l_s(NOMINAL_FIELD, [920.0, 50.0], 185.0, 25.0, 260.0)
    >>> round(float(q[0]), 2), ok.tolist()
    (7.0, [True, False])
    """
    irr, t_in, t_amb, t_out = _batch(irradiance_w_m2, t_in_c, t_amb_c, t_out_c)
    cold = np.flatnonzero(~(t_out > t_in))
    if cold.size:
        i = int(cold[0])
        raise ConfigError(f"t_out_c ({t_out[i]}) must exceed t_in_c ({t_in[i]}) for a heated steady state")

    def gap(q: np.ndarray, lanes: np.ndarray) -> np.ndarray:
        return steady_state_nodes(params, irr[lanes], t_in[lanes], t_amb[lanes], q)[1][:, -1] - t_out[lanes]

    lo, hi = bracket_l_s
    flow = np.full(len(irr), np.nan)
    guess = _energy_balance_flow_l_s(params, irr, t_in, t_out)
    lanes = np.flatnonzero((lo < guess) & (guess < hi))
    q0, q1 = guess[lanes], 0.97 * guess[lanes]
    g = gap(np.concatenate([q0, q1]), np.concatenate([lanes, lanes]))
    g0, g1 = g[: len(lanes)], g[len(lanes):]
    for _ in range(12):
        if not lanes.size:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            q2 = q1 - g1 * (q1 - q0) / (g1 - g0)
        keep = (g1 != g0) & (lo < q2) & (q2 < hi)  # the others are bracketed below
        lanes, q0, g0, q1, g1, q2 = (a[keep] for a in (lanes, q0, g0, q1, g1, q2))
        g2 = gap(q2, lanes)
        # settled: a step below 1e-9 l/s or an outlet within 1e-8 °C (the integration's own
        # accuracy is ~1e-9 °C)
        done = (np.abs(q2 - q1) < 1e-9) | (np.abs(g2) < 1e-8)
        flow[lanes[done]] = q2[done]
        lanes, q0, g0, q1, g1 = (a[~done] for a in (lanes, q1, g1, q2, g2))
    from scipy.optimize import brentq  # on first use: scipy.optimize costs half a second to import

    for i in np.flatnonzero(np.isnan(flow)):
        lane = np.array([i])
        g_lo, g_hi = gap(np.array([lo, hi]), np.array([i, i]))
        if g_lo >= 0 >= g_hi:
            flow[i] = brentq(lambda q: float(gap(np.array([q]), lane)[0]), lo, hi, xtol=1e-9, rtol=1e-12)
    return flow, np.isfinite(flow)


def _energy_balance_flow_l_s(params: FieldParameters, irradiance_w_m2: np.ndarray, t_in_c: np.ndarray,
                             t_out_c: np.ndarray) -> np.ndarray:
    """The total flow [l/s] that takes all the absorbed sun, less nothing, from inlet to outlet:
    a first guess of the steady flow (the losses make the true one a few per cent lower)."""
    p = params
    absorbed_w = p.optical_efficiency * p.aperture_width_m * np.maximum(irradiance_w_m2, 0.0) * p.active_length_m * p.n_loops
    rho_c = oil.volumetric_heat_capacity_j_m3_k(0.5 * (t_in_c + t_out_c))
    return 0.95 * absorbed_w / (rho_c * (t_out_c - t_in_c)) * L_S_PER_M3_S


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
    from scipy.optimize import brentq  # on first use, as in steady_state_flows_l_s

    base = params or NOMINAL_FIELD

    def gap(n0: float) -> float:
        p = replace(base, optical_efficiency=n0)
        return steady_state_outlet_c(p, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s) - t_out_c

    return float(brentq(gap, 0.2, 1.0, xtol=1e-10))




def steady_flow_in_pump_range(params: FieldParameters, pump: PumpConfig, irradiance_w_m2: ArrayLike,
                              t_in_c: ArrayLike, t_amb_c: ArrayLike, t_out_c: ArrayLike) -> np.ndarray:
    """Total flow [l/s] whose steady outlet is ``t_out_c``, brought into the pump's range
    (the pump's minimum when no flow reaches it: too little sun for that rise); (B,) for
    (B,) arguments, a 0-d array for numbers.

    Examples
    --------
    >>> from workbench.physics.field import NOMINAL_FIELD
    >>> from workbench.physics.pump import ACUREX_PUMP
    >>> float(steady_flow_in_pump_range(NOMINAL_FIELD, ACUREX_PUMP, 50.0, 180.0, 25.0, 260.0))
    2.0
    """
    irr, t_in, t_amb, t_out = _batch(irradiance_w_m2, t_in_c, t_amb_c, t_out_c)
    q = np.full(len(irr), pump.min_total_l_s)
    hot = np.flatnonzero(t_out > t_in)  # an outlet not above the inlet: no heated steady state
    if hot.size:
        flow, reachable = steady_state_flows_l_s(params, irr[hot], t_in[hot], t_amb[hot], t_out[hot])
        q[hot] = np.where(reachable, flow, pump.min_total_l_s)
    q = np.clip(q, pump.min_total_l_s, pump.max_total_l_s)
    scalar = all(np.ndim(v) == 0 for v in (irradiance_w_m2, t_in_c, t_amb_c, t_out_c))
    return q.reshape(()) if scalar else q
