"""The field's sub-steps written the plain way (one operation per term, (batch, loop, cell)
arrays, fields grouped by their sub-step count): the reference the fast array program of
:mod:`workbench.physics.field_substeps` is checked against."""

import numpy as np

from workbench.physics import oil
from workbench.physics.field import FieldParameters


def integrate(p, t_fluid_c, t_metal_c, velocity_m_s, n_sub, absorbed_w_m, q_ht_m3_s, t_in_c, t_amb_c, dt_s,
              heat_loss_factor=None):
    """Same arguments and result as :func:`workbench.physics.field_substeps.integrate`."""
    loss = np.ones(velocity_m_s.shape) if heat_loss_factor is None else heat_loss_factor
    return _integrate(p, t_fluid_c.copy(), t_metal_c.copy(), velocity_m_s, n_sub, absorbed_w_m[..., None],
                      q_ht_m3_s[..., None], t_in_c[:, None, None], t_amb_c[:, None, None], dt_s, loss[..., None])


def _integrate(p: FieldParameters, t_fluid: np.ndarray, t_metal: np.ndarray, velocity: np.ndarray, n_sub: np.ndarray,
               absorbed_w_m: np.ndarray, q_ht: np.ndarray, tin3: np.ndarray, tam3: np.ndarray,
               dt_s: float, loss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sub-steps of one sample, in place on ``t_fluid``; fields that need the same count
    of sub-steps (nearly always all of them) are integrated together."""
    groups = np.unique(n_sub)
    for n in groups:
        if len(groups) == 1:
            tf, tm = t_fluid, t_metal
            sel: slice | np.ndarray = slice(None)
        else:
            sel = np.flatnonzero(n_sub == n)
            tf, tm = t_fluid[sel], t_metal[sel]
        h = dt_s / int(n)
        courant = (velocity[sel] * h / p.dx_m)[..., None]
        args = (absorbed_w_m[sel], q_ht[sel], tam3[sel], loss[sel])
        # Strang splitting S(h/2) A(h) S(h/2) per sub-step, with the adjacent half exchange
        # steps of consecutive sub-steps merged into one full step (same order, half the work).
        tf, tm = _exchange(p, tf, tm, 0.5 * h, *args)
        for i in range(int(n)):
            tf = _advect(tf, courant, tin3[sel])
            tf, tm = _exchange(p, tf, tm, h if i < n - 1 else 0.5 * h, *args)
        if len(groups) == 1:
            t_metal = tm
        else:
            t_fluid[sel], t_metal[sel] = tf, tm
    return t_fluid, t_metal


# Sub-step operators --------------------------------------------------------------------------
def _exchange(p: FieldParameters, tf_all: np.ndarray, tm: np.ndarray, tau: float, absorbed_w_m: np.ndarray,
              q_ht: np.ndarray, tam: np.ndarray, loss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Crank–Nicolson step of length ``tau`` for the local (non-advective) terms.

    ``tf_all`` (fluid, active then passive cells) is updated in place; the new metal
    temperatures are returned with it.
    """
    na = p.n_active_cells
    tf = tf_all[..., :na]
    cm = p.metal_capacity_j_m_k
    cf = oil.volumetric_heat_capacity_j_m3_k(tf) * p.fluid_area_m2
    hx = p.inner_perimeter_m * oil.metal_fluid_coefficient_w_m2_k(tf, q_ht)
    hl = loss * p.aperture_width_m * oil.thermal_loss_coefficient_w_m2_k(tm, tam)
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
        tf_all[..., na:] = tam + (tp - tam) * np.exp(-loss * p.passive_loss_w_m_k * tau / cp)
    return tf_all, tm_new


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
