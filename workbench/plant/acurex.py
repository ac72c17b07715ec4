"""Distributed-parameter model of the ACUREX solar collector field (DESIGN.md §2).

Each of the field's 10 loops is a 142 m active absorber tube followed by 30 m of passive
(insulated, non-collecting) piping. Along the active tube (x), per loop (Camacho, Berenguel
and Rubio, *Advanced Control of Solar Plants*, 1997)::

    metal:  ρm Cm Am ∂Tm/∂t             = n0 G I − G Hl (Tm − Ta) − Li Ht (Tm − Tf)
    fluid:  ρf Cf Af ∂Tf/∂t + ρf Cf q ∂Tf/∂x = Li Ht (Tm − Tf)

and along the passive pipe ``ρf Cf Af ∂Tf/∂t + ρf Cf q ∂Tf/∂x = −Up (Tf − Ta)``.

One pump delivers the total flow, split equally among the open loops; the field outlet is
the heat-capacity-flow-weighted mix of the open loops' outlets. A disconnected loop is
defocused and its oil stagnates; on reconnection its stagnant oil is flushed to the outlet.

Numerics (per sample of ``dt_s``, default 15 s): Strang splitting into sub-steps that respect
the CFL limit; the advection is a flux-limited (van Leer) Lax–Wendroff scheme — second order
where smooth, total-variation diminishing, so a temperature front stays sharp without
oscillation; the metal–fluid exchange and losses are integrated per cell by the
Crank–Nicolson rule in closed form (a 2×2 linear solve), with coefficients frozen over the
sub-step. All arrays are shaped ``(batch, loop, cell)``: many independent fields at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from workbench.plant import oil

#: Optical efficiency n0 [-] calibrated (by :func:`calibrate_optical_efficiency`) so that the
#: field needs 7.0 l/s at the literature anchor: effective irradiance 920 W/m², Tin 185 °C,
#: Ta 25 °C, Tout 260 °C (DESIGN.md §2). tests/plant/test_acurex.py re-derives it.
CALIBRATED_OPTICAL_EFFICIENCY = 0.5488

L_S_PER_M3_S = 1000.0


@dataclass(frozen=True)
class AcurexParameters:
    """Physical and numerical parameters of the ACUREX field.

    Attributes
    ----------
    n_loops : int
        Independent loops fed by the pump [-]. ACUREX: 10 (Camacho et al. 1997).
    active_length_m : float
        Collecting length of a loop's absorber [m]: 142 m of the 172 m loop (seed paper).
    passive_length_m : float
        Non-collecting piping between the active section and the field outlet [m]: 30 m.
    aperture_width_m : float
        Collector aperture width G [m]: 1.82 m (public ACUREX simulators).
    inner_diameter_m, outer_diameter_m : float
        Absorber tube diameters [m]: 0.0254 and 0.031 (Af = 5.07e-4 m², Am = 2.48e-4 m²).
    metal_density_kg_m3, metal_heat_capacity_j_kg_k : float
        Steel absorber ρm [kg/m³] and Cm [J/(kg·K)]: 7800 and 550 (handbook values for carbon
        steel; Incropera, *Fundamentals of Heat and Mass Transfer*, table A.1: 7854, 434–560).
    optical_efficiency : float
        Overall optical efficiency n0 [-], calibrated to the 7 l/s anchor (see module constant).
    passive_loss_w_m_k : float
        Heat loss of the insulated passive piping per metre and kelvin above ambient
        [W/(m·K)]. Assumption: 0.5 W/(m·K), a well-insulated DN25 line; it costs about 3 % of
        the collected power at the anchor.
    cell_length_m : float
        Target cell length of the spatial grid [m]; the active and passive lengths are divided
        into whole cells of equal length.
    max_courant : float
        Upper bound on v·Δt/Δx of a sub-step [-], in (0, 1].
    max_substep_s : float
        Upper bound on the sub-step [s], for the accuracy of the metal–fluid exchange.
    ht_min_flow_m3_s : float
        Flow [m³/s] below which Ht = Hv·q^0.8 is evaluated at this floor: stagnant oil still
        exchanges heat with the tube by conduction and natural convection (assumption:
        5e-5 m³/s = 0.05 l/s).
    """

    n_loops: int = 10
    active_length_m: float = 142.0
    passive_length_m: float = 30.0
    aperture_width_m: float = 1.82
    inner_diameter_m: float = 0.0254
    outer_diameter_m: float = 0.031
    metal_density_kg_m3: float = 7800.0
    metal_heat_capacity_j_kg_k: float = 550.0
    optical_efficiency: float = CALIBRATED_OPTICAL_EFFICIENCY
    passive_loss_w_m_k: float = 0.5
    cell_length_m: float = 2.0
    max_courant: float = 0.9
    max_substep_s: float = 1.0
    ht_min_flow_m3_s: float = 5e-5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"AcurexParameters.{f.name} must be a finite number, got {value!r}")
            if f.name != "passive_loss_w_m_k" and value <= 0:
                raise ValueError(f"AcurexParameters.{f.name} must be positive, got {value!r}")
        if self.passive_loss_w_m_k < 0:
            raise ValueError(f"AcurexParameters.passive_loss_w_m_k must be >= 0, got {self.passive_loss_w_m_k!r}")
        if self.max_courant > 1:
            raise ValueError(f"AcurexParameters.max_courant must be <= 1, got {self.max_courant!r}")
        if self.outer_diameter_m <= self.inner_diameter_m:
            raise ValueError(
                f"AcurexParameters.outer_diameter_m ({self.outer_diameter_m}) must exceed "
                f"inner_diameter_m ({self.inner_diameter_m})"
            )
        if not float(self.n_loops).is_integer():
            raise ValueError(f"AcurexParameters.n_loops must be an integer, got {self.n_loops!r}")

    # Derived geometry -------------------------------------------------------------------------
    @property
    def fluid_area_m2(self) -> float:
        """Af: inner cross-section of the absorber [m²]."""
        return math.pi / 4.0 * self.inner_diameter_m**2

    @property
    def metal_area_m2(self) -> float:
        """Am: cross-section of the tube wall [m²]."""
        return math.pi / 4.0 * (self.outer_diameter_m**2 - self.inner_diameter_m**2)

    @property
    def inner_perimeter_m(self) -> float:
        """Li = π·Di [m]."""
        return math.pi * self.inner_diameter_m

    @property
    def n_active_cells(self) -> int:
        return max(1, round(self.active_length_m / self.cell_length_m))

    @property
    def dx_m(self) -> float:
        """Actual cell length [m] (the active length divided into whole cells)."""
        return self.active_length_m / self.n_active_cells

    @property
    def n_passive_cells(self) -> int:
        return max(1, round(self.passive_length_m / self.dx_m))

    @property
    def loop_volume_m3(self) -> float:
        """Oil volume of one loop, active plus passive [m³] (about 87 l)."""
        return self.fluid_area_m2 * (self.active_length_m + self.passive_length_m)

    @property
    def aperture_area_m2(self) -> float:
        """Collecting aperture of the whole field [m²]."""
        return self.n_loops * self.active_length_m * self.aperture_width_m


@dataclass
class FieldOutput:
    """What the field returns after one sample; arrays lead with the batch dimension.

    Attributes
    ----------
    t_out_c : (B,) field outlet temperature after mixing [°C].
    loop_t_out_c : (B, L) outlet temperature of each loop [°C].
    loop_flow_l_s : (B, L) oil flow through each loop [l/s].
    flow_total_l_s : (B,) total pump flow [l/s].
    power_w : (B,) heat taken by the oil, q·∫ρc dT from Tin to the mixed outlet [W].
    """

    t_out_c: np.ndarray
    loop_t_out_c: np.ndarray
    loop_flow_l_s: np.ndarray
    flow_total_l_s: np.ndarray
    power_w: np.ndarray


def _as_batch(name: str, value: ArrayLike, batch: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(batch, float(arr))
    if arr.shape != (batch,):
        raise ValueError(f"{name} must be a scalar or shape ({batch},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr[~np.isfinite(arr)][0]!r}")
    return arr


def _as_loops(name: str, value: ArrayLike | None, batch: int, n_loops: int, default: float) -> np.ndarray:
    if value is None:
        return np.full((batch, n_loops), default)
    arr = np.asarray(value, dtype=float)
    arr = np.broadcast_to(arr, (batch, n_loops)) if arr.ndim <= 2 else arr
    if arr.shape != (batch, n_loops):
        raise ValueError(f"{name} must broadcast to ({batch}, {n_loops}), got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def split_flow(flow_total_l_s: np.ndarray, loop_open: np.ndarray) -> np.ndarray:
    """Flow per loop [l/s], shape (B, L): the total split equally among the open loops."""
    n_open = loop_open.sum(axis=-1, keepdims=True)
    per_loop = np.divide(flow_total_l_s[:, None], n_open, out=np.zeros_like(n_open, dtype=float), where=n_open > 0)
    return per_loop * loop_open


class AcurexField:
    """The ACUREX field PDE, vectorised over loops and a leading batch of independent fields.

    Parameters
    ----------
    params : AcurexParameters
        Physics and grid.
    batch_size : int
        Number of independent fields simulated at once.
    t_init_c : float
        Initial uniform temperature of oil and metal [°C] (see also :meth:`set_steady_state`).
    """

    def __init__(self, params: AcurexParameters | None = None, batch_size: int = 1, t_init_c: float = 150.0) -> None:
        self.params = params or AcurexParameters()
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.batch_size = int(batch_size)
        p = self.params
        self._na = p.n_active_cells
        self._np = p.n_passive_cells
        self._c_metal_j_m_k = p.metal_density_kg_m3 * p.metal_heat_capacity_j_kg_k * p.metal_area_m2
        shape = (self.batch_size, p.n_loops)
        self.t_fluid_c = np.full(shape + (self._na + self._np,), float(t_init_c))
        self.t_metal_c = np.full(shape + (self._na,), float(t_init_c))
        self.substeps_last = 0

    @property
    def cell_centres_m(self) -> np.ndarray:
        """Position of each fluid cell's centre along the loop, from the inlet [m]."""
        dx = self.params.dx_m
        return (np.arange(self._na + self._np) + 0.5) * dx

    def set_steady_state(
        self,
        irradiance_w_m2: ArrayLike,
        t_in_c: ArrayLike,
        t_amb_c: ArrayLike,
        flow_total_l_s: ArrayLike,
    ) -> None:
        """Set every field to the steady profile of the same equations (all loops open)."""
        b = self.batch_size
        irr = _as_batch("irradiance_w_m2", irradiance_w_m2, b)
        tin = _as_batch("t_in_c", t_in_c, b)
        tam = _as_batch("t_amb_c", t_amb_c, b)
        q = _as_batch("flow_total_l_s", flow_total_l_s, b)
        x = self.cell_centres_m
        for i in range(b):
            tf, tm = steady_state_profile(self.params, irr[i], tin[i], tam[i], q[i], x)
            self.t_fluid_c[i] = tf
            self.t_metal_c[i] = tm[: self._na]

    def state(self) -> dict[str, np.ndarray]:
        """Copy of the state (fluid and metal temperatures, (B, L, cells))."""
        return {"t_fluid_c": self.t_fluid_c.copy(), "t_metal_c": self.t_metal_c.copy()}

    def step(
        self,
        flow_total_l_s: ArrayLike,
        irradiance_w_m2: ArrayLike,
        t_in_c: ArrayLike,
        t_amb_c: ArrayLike,
        loop_open: ArrayLike | None = None,
        optical_factor: ArrayLike | None = None,
        dt_s: float = 15.0,
    ) -> FieldOutput:
        """Advance every field by one sample.

        Parameters
        ----------
        flow_total_l_s : scalar or (B,)
            Total pump flow [l/s], held over the sample.
        irradiance_w_m2 : scalar or (B,)
            Effective direct irradiance on the aperture, DNI·cos(incidence) [W/m²].
        t_in_c, t_amb_c : scalar or (B,)
            Field inlet and ambient temperature [°C].
        loop_open : (L,) or (B, L) bool, optional
            Which loops are connected (default all). Closed loops get no flow and no sun.
        optical_factor : (L,) or (B, L), optional
            Multiplier of n0 per loop (soiling, partial defocus), default 1.
        dt_s : float
            Sample time [s].
        """
        p = self.params
        b = self.batch_size
        q_tot = _as_batch("flow_total_l_s", flow_total_l_s, b)
        if np.any(q_tot < 0):
            raise ValueError(f"flow_total_l_s must be >= 0, got {q_tot.min()!r}")
        irr = np.maximum(_as_batch("irradiance_w_m2", irradiance_w_m2, b), 0.0)
        tin = _as_batch("t_in_c", t_in_c, b)
        tam = _as_batch("t_amb_c", t_amb_c, b)
        is_open = _as_loops("loop_open", loop_open, b, p.n_loops, 1.0) > 0.5
        opt = _as_loops("optical_factor", optical_factor, b, p.n_loops, 1.0)
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")

        q_loop_l_s = split_flow(q_tot, is_open)
        q_loop = q_loop_l_s / L_S_PER_M3_S  # m³/s, (B, L)
        velocity = q_loop / p.fluid_area_m2  # m/s
        dx = p.dx_m
        # Each field takes the sub-steps its own fastest loop needs (CFL), so a field's
        # trajectory does not depend on what else is in the batch; fields that need the same
        # count (nearly always all of them) are integrated together.
        n_sub = np.maximum(
            math.ceil(dt_s / p.max_substep_s), np.ceil(velocity.max(axis=-1) * dt_s / (p.max_courant * dx))
        ).astype(int)
        absorbed_w_m = (p.optical_efficiency * p.aperture_width_m * irr[:, None] * opt * is_open)[..., None]
        q_ht = np.maximum(q_loop, p.ht_min_flow_m3_s)[..., None]
        tin3 = tin[:, None, None]
        tam3 = tam[:, None, None]
        groups = np.unique(n_sub)
        for n in groups:
            if len(groups) == 1:
                tf, tm = self.t_fluid_c, self.t_metal_c
                sel = slice(None)
            else:
                sel = np.flatnonzero(n_sub == n)
                tf, tm = self.t_fluid_c[sel], self.t_metal_c[sel]
            h = dt_s / int(n)
            courant = (velocity[sel] * h / dx)[..., None]
            args = (absorbed_w_m[sel], q_ht[sel], tam3[sel])
            # Strang splitting S(h/2) A(h) S(h/2) per sub-step, with the adjacent half exchange
            # steps of consecutive sub-steps merged into one full step (same order, half the work).
            tf, tm = self._exchange(tf, tm, 0.5 * h, *args)
            for i in range(int(n)):
                tf = self._advect(tf, courant, tin3[sel])
                tf, tm = self._exchange(tf, tm, h if i < n - 1 else 0.5 * h, *args)
            if len(groups) == 1:
                self.t_metal_c = tm
            else:
                self.t_fluid_c[sel], self.t_metal_c[sel] = tf, tm
        self.substeps_last = int(n_sub.max())

        loop_out = self.t_fluid_c[..., -1]
        weight = is_open * oil.volumetric_heat_capacity_j_m3_k(loop_out)
        wsum = weight.sum(axis=-1)
        mixed = np.where(
            wsum > 0,
            (weight * loop_out).sum(axis=-1) / np.where(wsum > 0, wsum, 1.0),
            loop_out.mean(axis=-1),
        )
        power = q_tot / L_S_PER_M3_S * (oil.volumetric_enthalpy_j_m3(mixed) - oil.volumetric_enthalpy_j_m3(tin))
        return FieldOutput(
            t_out_c=mixed, loop_t_out_c=loop_out.copy(), loop_flow_l_s=q_loop_l_s,
            flow_total_l_s=q_tot.copy(), power_w=power,
        )

    # Sub-step operators ----------------------------------------------------------------------
    def _exchange(
        self, tf_all: np.ndarray, tm: np.ndarray, tau: float, absorbed_w_m: np.ndarray, q_ht: np.ndarray, tam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Crank–Nicolson step of length ``tau`` for the local (non-advective) terms.

        ``tf_all`` (fluid, active then passive cells) is updated in place; the new metal
        temperatures are returned with it.
        """
        p = self.params
        na = self._na
        tf = tf_all[..., :na]
        cm = self._c_metal_j_m_k
        cf = oil.volumetric_heat_capacity_j_m3_k(tf) * p.fluid_area_m2
        hx = p.inner_perimeter_m * oil.metal_fluid_coefficient_w_m2_k(tf, q_ht)
        hl = p.aperture_width_m * oil.thermal_loss_coefficient_w_m2_k(tm, tam)
        # Crank–Nicolson on (Tm, Tf), each row multiplied by its capacity:
        #   (cm + l + g)·Tm' − g·Tf' = (cm − l − g)·Tm + g·Tf + τ·a + 2·l·Ta
        #   −g·Tm' + (cf + g)·Tf'    = g·Tm + (cf − g)·Tf
        # with g = τ/2·Li·Ht and l = τ/2·G·Hl; solved in closed form (det > 0 always).
        g = (0.5 * tau) * hx
        l = (0.5 * tau) * hl
        row1 = (cm - l - g) * tm + g * tf + tau * absorbed_w_m + 2.0 * l * tam
        row2 = g * tm + (cf - g) * tf
        a11 = cm + l + g
        a22 = cf + g
        inv_det = 1.0 / (a11 * a22 - g * g)
        tm_new = (a22 * row1 + g * row2) * inv_det
        tf_all[..., :na] = (a11 * row2 + g * row1) * inv_det
        if p.passive_loss_w_m_k > 0:
            tp = tf_all[..., na:]
            cp = oil.volumetric_heat_capacity_j_m3_k(tp) * p.fluid_area_m2
            tf_all[..., na:] = tam + (tp - tam) * np.exp(-p.passive_loss_w_m_k * tau / cp)
        return tf_all, tm_new

    @staticmethod
    def _advect(t: np.ndarray, courant: np.ndarray, tin: np.ndarray) -> np.ndarray:
        """Flux-limited (van Leer) Lax–Wendroff step of ∂T/∂t + v ∂T/∂x = 0, inflow T = Tin (in place)."""
        inlet = np.broadcast_to(tin, t.shape[:-1] + (1,))
        up = np.diff(t, axis=-1, prepend=inlet)  # T_i − T_{i−1}
        down = np.empty_like(t)
        down[..., :-1] = up[..., 1:]
        down[..., -1] = 0.0  # zero-gradient outflow
        slope = (up * np.abs(down) + np.abs(up) * down) / (np.abs(up) + np.abs(down) + 1e-300)
        face = t + 0.5 * (1.0 - courant) * slope  # value at face i+1/2
        inflow = np.concatenate([inlet, face[..., :-1]], axis=-1)
        t -= courant * (face - inflow)
        return t


# Steady state of the same equations ----------------------------------------------------------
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
    params: AcurexParameters,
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
        raise ValueError(f"flow_total_l_s must be positive for a steady state, got {flow_total_l_s!r}")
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
    params: AcurexParameters, irradiance_w_m2: float, t_in_c: float, t_amb_c: float, flow_total_l_s: float
) -> float:
    """Steady field outlet temperature [°C] at a given total flow (all loops open)."""
    tf, _ = steady_state_profile(params, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s)
    return float(tf[-1])


def steady_state_flow_l_s(
    params: AcurexParameters,
    irradiance_w_m2: float,
    t_in_c: float,
    t_amb_c: float,
    t_out_c: float,
    bracket_l_s: tuple[float, float] = (0.5, 60.0),
) -> float:
    """Total field flow [l/s] whose steady outlet temperature is ``t_out_c`` (all loops open).

    Raises
    ------
    ValueError
        If no flow in ``bracket_l_s`` reaches ``t_out_c`` (e.g. too little sun for that rise).
    """
    if not t_out_c > t_in_c:
        raise ValueError(f"t_out_c ({t_out_c}) must exceed t_in_c ({t_in_c}) for a heated steady state")

    def gap(q: float) -> float:
        return steady_state_outlet_c(params, irradiance_w_m2, t_in_c, t_amb_c, q) - t_out_c

    lo, hi = bracket_l_s
    g_lo, g_hi = gap(lo), gap(hi)
    if g_lo < 0 or g_hi > 0:
        raise ValueError(
            f"t_out_c={t_out_c} °C is not reachable with total flow in {bracket_l_s} l/s at "
            f"irradiance {irradiance_w_m2} W/m², t_in {t_in_c} °C, t_amb {t_amb_c} °C "
            f"(outlet spans {g_hi + t_out_c:.1f}..{g_lo + t_out_c:.1f} °C)"
        )
    return float(brentq(gap, lo, hi, xtol=1e-9, rtol=1e-12))


def calibrate_optical_efficiency(
    irradiance_w_m2: float = 920.0,
    t_in_c: float = 185.0,
    t_amb_c: float = 25.0,
    t_out_c: float = 260.0,
    flow_total_l_s: float = 7.0,
    params: AcurexParameters | None = None,
) -> float:
    """Optical efficiency n0 at which the steady state meets the anchor of DESIGN.md §2."""
    base = params or AcurexParameters()

    def gap(n0: float) -> float:
        p = AcurexParameters(**{**{f.name: getattr(base, f.name) for f in fields(base)}, "optical_efficiency": n0})
        return steady_state_outlet_c(p, irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s) - t_out_c

    return float(brentq(gap, 0.2, 1.0, xtol=1e-10))


__all__ = [
    "AcurexParameters",
    "AcurexField",
    "FieldOutput",
    "CALIBRATED_OPTICAL_EFFICIENCY",
    "split_flow",
    "steady_state_profile",
    "steady_state_outlet_c",
    "steady_state_flow_l_s",
    "calibrate_optical_efficiency",
]
