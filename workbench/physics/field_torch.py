"""The field's sub-steps as torch operations on a device: the batched plant on a GPU.

:func:`integrate` takes the arguments of :func:`workbench.physics.field_substeps.integrate`
and computes the same scheme with the same operations, in float64, on the torch device
named by ``WORKBENCH_FIELD_DEVICE`` (default ``cuda`` where torch sees a GPU, else
``cpu``); the plant uses it when ``WORKBENCH_FIELD_KERNEL=torch``. Every sub-step is one
pass of elementwise tensor operations over all cells of all loops of all fields, held
cell-major, (cell, field·loop); a batch runs as many sub-steps as its most demanding field,
and a field with fewer takes the others with zero Courant number and zero length, which
leave it as it is. On a CPU each of those operations costs a dispatch, so this path pays
only on a GPU with a large batch; on the CPU the compiled kernel or the array program is
faster (``plant`` benchmark).

Examples
--------
>>> import numpy as np
>>> from workbench.physics.field import NOMINAL_FIELD as p
>>> from workbench.physics import field_substeps
>>> nc, na = p.n_active_cells + p.n_passive_cells, p.n_active_cells
>>> tf, tm = np.full((1, p.n_loops, nc), 200.0), np.full((1, p.n_loops, na), 200.0)
>>> shape = (1, p.n_loops)
>>> args = dict(velocity_m_s=np.full(shape, 1.0), n_sub=np.array([15]), absorbed_w_m=np.full(shape, 900.0),
...             q_ht_m3_s=np.full(shape, 5e-4), t_in_c=np.array([180.0]), t_amb_c=np.array([25.0]), dt_s=15.0)
>>> on_torch = integrate(p, tf, tm, **args, device="cpu")
>>> float(np.abs(on_torch[0] - field_substeps.integrate(p, tf, tm, **args)[0]).max()) < 1e-12
True
"""

from __future__ import annotations

import os

import numpy as np
import torch

from workbench.errors import ConfigError
from workbench.physics.field import FieldParameters
from workbench.physics.field_substeps import EXPM1_SERIES, HV_COEFFS, RHO_C_COEFFS, series_decay_limit
from workbench.physics.oil import CORRELATION_RANGE_C

__all__ = ["DEVICE_ENV", "plant_device", "integrate"]

#: Environment variable naming the torch device of the plant's torch integrator.
DEVICE_ENV = "WORKBENCH_FIELD_DEVICE"


def plant_device() -> torch.device:
    """The device of the torch integrator: ``WORKBENCH_FIELD_DEVICE``, else a GPU where torch
    sees one, else the CPU.

    Examples
    --------
    >>> plant_device().type in ("cpu", "cuda", "mps", "xpu")
    True
    """
    name = os.environ.get(DEVICE_ENV) or ("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
        torch.empty(0, device=dev)
    except (RuntimeError, AssertionError) as exc:
        raise ConfigError(f"{DEVICE_ENV} must name a torch device this machine has, got {name!r}: {exc}") from exc
    return dev


def _exchange(p: FieldParameters, tf: torch.Tensor, tm: torch.Tensor, half_tau: torch.Tensor, kq: torch.Tensor,
              absorbed: torch.Tensor, tam: torch.Tensor, loss: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Crank–Nicolson step of the local terms (per-loop rows (N,) broadcast over the cells)."""
    na, af = p.n_active_cells, p.fluid_area_m2
    rc, hv = RHO_C_COEFFS, HV_COEFFS
    tfa = tf[:na]
    t = tfa.clamp(*CORRELATION_RANGE_C)
    cf = (t * (rc[2] * af) + rc[1] * af) * t + rc[0] * af
    g = ((((t * hv[4] + hv[3]) * t + hv[2]) * t + hv[1]) * t + hv[0]) * (half_tau * kq)
    l_intercept = half_tau * (p.aperture_width_m * (-0.00249 * tam - 0.06133))
    l = (tm * (half_tau * (p.aperture_width_m * 0.00249)) + l_intercept).clamp_min(0.0) * loss
    gd = (tfa - tm) * g
    rho1 = (tam - tm) * l + gd + half_tau * absorbed
    a11 = l + g + p.metal_capacity_j_m_k
    a22 = cf + g
    two_over_det = 2.0 / (a11 * a22 - g * g)
    tm = tm + (a22 * rho1 - g * gd) * two_over_det
    tfa = tfa + (g * rho1 - a11 * gd) * two_over_det
    tp = tf[na:]
    if p.passive_loss_w_m_k > 0 and tp.shape[0]:
        tc = tp.clamp(*CORRELATION_RANGE_C)
        cp = (tc * (rc[2] * af) + rc[1] * af) * tc + rc[0] * af
        decay = ((-2.0 * p.passive_loss_w_m_k) * half_tau) * loss
        x = decay / cp
        share = x * EXPM1_SERIES[0]
        for c in EXPM1_SERIES[1:]:  # the Taylor series, where the array program takes it
            share = (share + c) * x
        series = (decay.abs() < series_decay_limit(p)).expand_as(x)
        tp = tp + (tp - tam) * torch.where(series, share, torch.expm1(x))
    return torch.cat([tfa, tp]), tm


def _advect(tf: torch.Tensor, courant: torch.Tensor, tin: torch.Tensor) -> torch.Tensor:
    """Flux-limited (van Leer) Lax–Wendroff step along the cell axis, inflow ``tin``."""
    up = torch.cat([tf[:1] - tin, tf[1:] - tf[:-1]])
    au = up.abs()
    slope = (up[:-1] * au[1:] + au[:-1] * up[1:]) / (au[:-1] + au[1:] + 1e-300)
    slope = torch.cat([slope, torch.zeros_like(slope[:1])])
    face = slope * (0.5 * (1.0 - courant)) + tf
    return torch.cat([tf[:1] - courant * (face[:1] - tin), tf[1:] - (face[1:] - face[:-1]) * courant])


def integrate(p: FieldParameters, t_fluid_c: np.ndarray, t_metal_c: np.ndarray, velocity_m_s: np.ndarray,
              n_sub: np.ndarray, absorbed_w_m: np.ndarray, q_ht_m3_s: np.ndarray, t_in_c: np.ndarray,
              t_amb_c: np.ndarray, dt_s: float, heat_loss_factor: np.ndarray | None = None,
              device: torch.device | str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One sample of ``dt_s`` [s] in ``n_sub`` sub-steps per field on a torch device; the
    arguments (and ``device``, default :func:`plant_device`) and the result as
    :func:`workbench.physics.field_substeps.integrate`."""
    dev = torch.device(device) if device is not None else plant_device()
    b, loops = t_fluid_c.shape[:2]
    per_loop = (b, loops)

    def rows(a: np.ndarray) -> torch.Tensor:  # (B, L) -> (B·L,) on the device
        return torch.as_tensor(np.array(np.broadcast_to(a, per_loop), dtype=float).reshape(-1), device=dev)

    def cell_major(a: np.ndarray) -> torch.Tensor:  # (B, L, cells) -> (cells, B·L)
        return torch.as_tensor(np.ascontiguousarray(a, dtype=float).reshape(b * loops, -1).T.copy(), device=dev)

    h_np = np.broadcast_to((dt_s / n_sub.astype(float))[:, None], per_loop)
    courant, h = rows(velocity_m_s * h_np / p.dx_m), rows(h_np)
    kq = rows(p.inner_perimeter_m * np.asarray(q_ht_m3_s, dtype=float) ** 0.8)
    absorbed, tin = rows(absorbed_w_m), rows(t_in_c[:, None])
    tam, loss = rows(t_amb_c[:, None]), rows(np.ones(per_loop) if heat_loss_factor is None else heat_loss_factor)
    n = rows(n_sub[:, None].astype(float))
    tf, tm = cell_major(t_fluid_c), cell_major(t_metal_c)
    zero = torch.zeros_like(h)
    tf, tm = _exchange(p, tf, tm, 0.25 * h, kq, absorbed, tam, loss)
    for i in range(int(n_sub.max())):
        c_i = torch.where(i < n, courant, zero)
        half_tau = torch.where(i < n - 1, 0.5 * h, torch.where(i == n - 1, 0.25 * h, zero))
        tf = _advect(tf, c_i, tin)
        tf, tm = _exchange(p, tf, tm, half_tau, kq, absorbed, tam, loss)
    out_tf = tf.T.cpu().numpy().reshape(b, loops, -1)
    out_tm = tm.T.cpu().numpy().reshape(b, loops, -1)
    return np.ascontiguousarray(out_tf), np.ascontiguousarray(out_tm)
