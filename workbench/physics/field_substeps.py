"""The sub-steps of one sample of the field PDE, as one array program over all fields.

:func:`integrate` advances the oil and metal of every loop of every field of a batch through
the sub-steps of one sample (the scheme of :mod:`workbench.physics.distributed`): Strang
splitting S(h/2) [A(h) S(h)]… A(h) S(h/2), with A the flux-limited (van Leer) Lax–Wendroff
advection and S the Crank–Nicolson metal–fluid exchange and losses, coefficients frozen over
the sub-step.

How it is laid out for speed, without changing what is computed:

- **cell-major**: the state is held as (cell, field, loop), so a shift along the loop
  (advection) and the active/passive split are contiguous blocks, and every operation is one
  long vectorised loop instead of one short loop per loop of every field;
- **in place**: each operation writes into a preallocated work array, no temporaries;
- **fields of different sub-step counts together**: each field takes ``n`` sub-steps of
  ``dt/n`` (its own CFL count); a batch runs the largest count, and the steps a field does
  not take are applied with zero Courant number and zero length, which leave its state
  unchanged (to rounding, ~1e-16 relative);
- **blocks that stay in cache**: the batch is cut into blocks of about
  :data:`BLOCK_CELLS` cells, each taken through all the sub-steps of the sample while its
  work arrays fit in the core's cache, and the blocks are shared among
  :func:`workbench.parallel.array_threads` threads (numpy releases the GIL inside its loops).

The Crank–Nicolson step on (Tm, Tf) per cell, each row multiplied by its capacity, with
g = τ/2·Li·Ht and l = τ/2·G·Hl (the absorbed power a, ambient Ta)::

    A x' = (2 D − A) x + c,   A = [[cm + l + g, −g], [−g, cf + g]],  D = diag(cm, cf),
    c = (τ a + 2 l Ta, 0)

is solved for the increment x' − x = 2 A⁻¹ ((D − A) x + c/2), in closed form (det A > 0
always); a step of zero length leaves the state exactly as it is.

Examples
--------
>>> import numpy as np
>>> from workbench.physics.field import NOMINAL_FIELD as p
>>> nc, na = p.n_active_cells + p.n_passive_cells, p.n_active_cells
>>> tf, tm = np.full((1, p.n_loops, nc), 200.0), np.full((1, p.n_loops, na), 200.0)
>>> shape = (1, p.n_loops)
>>> tf2, tm2 = integrate(p, tf, tm, velocity_m_s=np.full(shape, 1.0), n_sub=np.array([15]),
...                      absorbed_w_m=np.zeros(shape), q_ht_m3_s=np.full(shape, 5e-4),
...                      t_in_c=np.array([200.0]), t_amb_c=np.array([25.0]), dt_s=15.0)
>>> bool(tf2[0, 0, -1] < 200.0)  # no sun: the oil loses heat
True
"""

from __future__ import annotations

import functools

import math

import numpy as np

from workbench.parallel import array_pool, array_threads
from workbench.physics.field import FieldParameters
from workbench.physics.oil import CORRELATION_RANGE_C

__all__ = ["BLOCK_CELLS", "RHO_C_COEFFS", "HV_COEFFS", "EXPM1_SERIES", "series_decay_limit", "integrate"]

#: Cells (loop cells × loops × fields) per block taken through a sample at once: its work
#: arrays (sixteen of them) stay within a core's cache.
BLOCK_CELLS = 65536

#: ρf·Cf = (903 − 0.672 T)(1820 + 3.478 T) = RC0 + RC1 T + RC2 T² [J/(m³·K)], T in °C
#: (:func:`workbench.physics.oil.volumetric_heat_capacity_j_m3_k`).
RHO_C_COEFFS = (903.0 * 1820.0, 903.0 * 3.478 - 0.672 * 1820.0, -0.672 * 3.478)
#: The metal–fluid factor Hv(T) = HV0 + HV1 T + … + HV4 T⁴ (:func:`workbench.physics.oil.hv`).
HV_COEFFS = (2.17e6, -5.01e4, 4.53e2, -1.64, 2.1e-3)
_RC, _HV = RHO_C_COEFFS, HV_COEFFS
_T_RANGE_C = CORRELATION_RANGE_C
#: Coefficients of exp(x) − 1 = x(1 + x(1/2 + x(1/6 + … + x/7!))), highest first, in the
#: order the series is evaluated (Horner) by every integrator of the sub-steps.
EXPM1_SERIES = (1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0)


@functools.lru_cache(maxsize=8)
def series_decay_limit(p: FieldParameters, x_max: float = 1e-2) -> float:
    """|τ/2 · 2Up · loss| [J/(m·K)] below which the passive pipe's decay share exp(x) − 1,
    x = −Up τ/ρc, is taken from its Taylor series to x⁷ (:data:`EXPM1_SERIES`).

    Below it every cell's |x| is under ``x_max`` (ρf·Cf·Af at its least over the property
    fits' range), where the series' remainder, under |x|⁷/8!, is a fraction of a unit in the
    last place: the series is the exact decay to rounding, and vectorises where ``expm1``
    is a library call per cell. Every integrator decides per loop by this limit, so they
    take the same branch.

    Examples
    --------
    >>> from workbench.physics.field import FieldParameters
    >>> round(series_decay_limit(FieldParameters()), 3)   # 1 % of the least ρf·Cf·Af [J/(m·K)]
    8.328
    """
    af = p.fluid_area_m2
    # ρf·Cf is concave in T (RC2 < 0): its least over an interval is at an end
    return x_max * min((_RC[2] * af * t + _RC[1] * af) * t + _RC[0] * af for t in _T_RANGE_C)


def expm1_series(x: np.ndarray) -> np.ndarray:
    """exp(x) − 1 by the Taylor series to x⁷, in place on ``x`` (for |x| < 1e-2: exact to
    rounding), in the operations and order of the compiled kernel.

    Examples
    --------
    >>> x = np.array([-6e-4, 0.0, 1e-3])
    >>> bool(np.allclose(expm1_series(x.copy()), np.expm1(x), rtol=2e-16, atol=0))
    True
    """
    share = x * EXPM1_SERIES[0]
    for c in EXPM1_SERIES[1:]:
        share += c
        share *= x
    x[...] = share
    return x


class _Work:
    """Preallocated work arrays of one block, cell-major."""

    def __init__(self, n_active: int, n_cells: int, fields: int, loops: int) -> None:
        a, f = (n_active, fields, loops), (n_cells, fields, loops)
        self.t, self.cf, self.g, self.l, self.r1, self.r2 = (np.empty(a) for _ in range(6))
        self.a11, self.a22, self.det, self.tmp = (np.empty(a) for _ in range(4))
        self.up, self.au, self.slope, self.face, self.ftmp = (np.empty(f) for _ in range(5))


class _StepTerms:
    """The per-loop (fields × loops) factors of one exchange step of length 2·``half_tau``,
    formed once for the sub-steps that share that length."""

    def __init__(self, p: FieldParameters, half_tau: np.ndarray, kq: np.ndarray, absorbed: np.ndarray,
                 tam: np.ndarray, loss: np.ndarray | None) -> None:
        self.g_factor = half_tau * kq
        # l = τ/2·G·max(0.00249 (Tm − Ta) − 0.06133, 0) (oil.thermal_loss_coefficient_w_m2_k)
        self.l_slope = half_tau * (p.aperture_width_m * 0.00249)
        self.l_intercept = half_tau * (p.aperture_width_m * (-0.00249 * tam - 0.06133))
        self.absorbed = half_tau * absorbed
        decay = (-2.0 * p.passive_loss_w_m_k) * half_tau
        self.passive_decay = decay if loss is None else decay * loss
        self.series = np.abs(self.passive_decay) < series_decay_limit(p)  # (fields, loops)


def _exchange(p: FieldParameters, tf: np.ndarray, tm: np.ndarray, terms: _StepTerms, tam: np.ndarray,
              loss: np.ndarray | None, w: _Work) -> np.ndarray:
    """Crank–Nicolson step of the local terms (lengths and per-loop factors in ``terms``), in
    place on the fluid ``tf`` and the metal ``tm`` (returned); ``loss`` multiplies the heat
    losses of each loop (None: the nominal losses)."""
    na, af, cm = p.n_active_cells, p.fluid_area_m2, p.metal_capacity_j_m_k
    tfa = tf[:na]
    t = np.clip(tfa, *_T_RANGE_C, out=w.t)
    cf = np.multiply(t, _RC[2] * af, out=w.cf)
    cf += _RC[1] * af
    cf *= t
    cf += _RC[0] * af
    g = np.multiply(t, _HV[4], out=w.g)  # Horner form of Hv
    for c in _HV[3:0:-1]:
        g += c
        g *= t
    g += _HV[0]
    g *= terms.g_factor
    l = np.multiply(tm, terms.l_slope, out=w.l)
    l += terms.l_intercept
    np.maximum(l, 0.0, out=l)
    if loss is not None:
        l *= loss
    # The increment x' − x = 2 A⁻¹ ρ with ρ = (D − A) x + c/2: exactly zero for a step of
    # zero length, which a field with fewer sub-steps than its batch takes.
    gd = np.subtract(tfa, tm, out=w.r2)
    gd *= g  # g (Tf − Tm); ρ2 = −gd
    rho1 = np.subtract(tam, tm, out=w.r1)
    rho1 *= l
    rho1 += gd
    rho1 += terms.absorbed
    a11 = np.add(l, g, out=w.a11)
    a11 += cm
    a22 = np.add(cf, g, out=w.a22)
    two_over_det = np.multiply(a11, a22, out=w.det)
    two_over_det -= np.multiply(g, g, out=w.tmp)
    np.divide(2.0, two_over_det, out=two_over_det)
    d_metal = np.multiply(a22, rho1, out=a22)
    d_metal -= np.multiply(g, gd, out=w.tmp)
    d_metal *= two_over_det
    tm += d_metal
    d_fluid = np.multiply(g, rho1, out=rho1)
    d_fluid -= np.multiply(a11, gd, out=a11)
    d_fluid *= two_over_det
    tfa += d_fluid
    if p.passive_loss_w_m_k > 0:  # passive pipe: exact decay towards ambient at frozen ρc
        tp = tf[na:]
        tc = np.clip(tp, *_T_RANGE_C)
        cp = tc * (_RC[2] * af)
        cp += _RC[1] * af
        cp *= tc
        cp += _RC[0] * af
        x = np.divide(terms.passive_decay, cp, out=cp)  # −Up τ/ρc
        exact = np.expm1(x) if not terms.series.all() else None
        share = expm1_series(x)  # exp(x) − 1
        if exact is not None:
            np.copyto(share, exact, where=~np.broadcast_to(terms.series, share.shape))
        tc = np.subtract(tp, tam, out=tc)
        tc *= share
        tp += tc
    return tm


def _advect(tf: np.ndarray, courant: np.ndarray, tin: np.ndarray, w: _Work) -> None:
    """Flux-limited (van Leer) Lax–Wendroff step of ∂T/∂t + v ∂T/∂x = 0 along the cell axis,
    inflow T = Tin, zero-gradient outflow (in place)."""
    up, au, slope, tmp = w.up, w.au, w.slope, w.ftmp
    np.subtract(tf[0], tin, out=up[0])  # T_i − T_{i−1}
    np.subtract(tf[1:], tf[:-1], out=up[1:])
    np.abs(up, out=au)
    s, t2 = slope[:-1], tmp[:-1]  # the downstream difference of cell i is up[i + 1]
    np.multiply(up[:-1], au[1:], out=s)
    s += np.multiply(au[:-1], up[1:], out=t2)
    np.add(au[:-1], au[1:], out=t2)
    t2 += 1e-300
    s /= t2
    slope[-1] = 0.0
    face = np.multiply(slope, 0.5 * (1.0 - courant), out=w.face)  # value at face i + 1/2
    face += tf
    tf[0] -= courant * (face[0] - tin)
    flux = np.subtract(face[1:], face[:-1], out=tmp[1:])
    flux *= courant
    tf[1:] -= flux


def _integrate_block(p: FieldParameters, tf: np.ndarray, tm: np.ndarray, courant: np.ndarray, n_sub: np.ndarray,
                     h: np.ndarray, kq: np.ndarray, absorbed: np.ndarray, tin: np.ndarray,
                     tam: np.ndarray, loss: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """All sub-steps of one sample for one block (cell-major arrays, per-loop (F, L) ones)."""
    w = _Work(p.n_active_cells, tf.shape[0], tf.shape[1], tf.shape[2])
    n_max = int(n_sub.max())
    uniform = bool(np.all(n_sub == n_max))
    n = n_sub[:, None].astype(float)
    quarter = _StepTerms(p, 0.25 * h, kq, absorbed, tam, loss)  # the first and the last half step
    half = _StepTerms(p, 0.5 * h, kq, absorbed, tam, loss) if uniform and n_max > 1 else None
    tm = _exchange(p, tf, tm, quarter, tam, loss, w)
    for i in range(n_max):
        if uniform:
            c_i, terms = courant, (half if i < n_max - 1 else quarter)
        else:  # the steps a field does not take: zero Courant number, zero length
            c_i = np.where(i < n, courant, 0.0)
            half_tau = np.where(i < n - 1, 0.5 * h, np.where(i == n - 1, 0.25 * h, 0.0))
            terms = _StepTerms(p, half_tau, kq, absorbed, tam, loss)
        _advect(tf, c_i, tin, w)
        tm = _exchange(p, tf, tm, terms, tam, loss, w)
    return tf, tm


def integrate(p: FieldParameters, t_fluid_c: np.ndarray, t_metal_c: np.ndarray, velocity_m_s: np.ndarray,
              n_sub: np.ndarray, absorbed_w_m: np.ndarray, q_ht_m3_s: np.ndarray, t_in_c: np.ndarray,
              t_amb_c: np.ndarray, dt_s: float,
              heat_loss_factor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One sample of ``dt_s`` [s] in ``n_sub`` sub-steps per field; new ``(t_fluid_c, t_metal_c)``.

    Parameters
    ----------
    p : FieldParameters
    t_fluid_c : (B, L, active + passive cells) and t_metal_c : (B, L, active cells), °C.
    velocity_m_s : (B, L) oil velocity in each loop [m/s].
    n_sub : (B,) sub-steps of each field.
    absorbed_w_m : (B, L) absorbed solar power per metre of tube [W/m].
    q_ht_m3_s : (B, L) flow of the heat-transfer coefficient (floored) [m³/s].
    t_in_c, t_amb_c : (B,) inlet and ambient temperature [°C].
    dt_s : float, sample time [s].
    heat_loss_factor : (B, L), optional: multiplier of each loop's heat losses (default 1).
    """
    b, loops = t_fluid_c.shape[:2]
    tf = np.moveaxis(t_fluid_c, -1, 0).copy()  # a copy always: the caller's state is not changed
    tm = np.moveaxis(t_metal_c, -1, 0).copy()
    per_loop = (b, loops)
    h = np.broadcast_to((dt_s / n_sub.astype(float))[:, None], per_loop)
    args = (np.ascontiguousarray(velocity_m_s * h / p.dx_m), n_sub, np.ascontiguousarray(h),
            p.inner_perimeter_m * np.ascontiguousarray(q_ht_m3_s) ** 0.8, np.ascontiguousarray(absorbed_w_m),
            np.ascontiguousarray(np.broadcast_to(t_in_c[:, None], per_loop)),
            np.ascontiguousarray(np.broadcast_to(t_amb_c[:, None], per_loop)))
    # blocks of at most about BLOCK_CELLS cells, as many as a multiple of the threads and of
    # equal size, so that no thread waits for another's larger share
    threads = max(1, array_threads())
    cells_per_field = tf.shape[0] * loops
    n_blocks = math.ceil(b * cells_per_field / BLOCK_CELLS)
    n_blocks = min(b, threads * math.ceil(n_blocks / threads)) if n_blocks > 1 else 1
    step = math.ceil(b / n_blocks)
    blocks = [slice(i, min(i + step, b)) for i in range(0, b, step)]

    def run(block: slice) -> None:
        loss = None if heat_loss_factor is None else np.ascontiguousarray(heat_loss_factor[block])
        tf_block, tm_block = _integrate_block(p, np.ascontiguousarray(tf[:, block]), np.ascontiguousarray(tm[:, block]),
                                              *(a[block] for a in args), loss)
        tf[:, block], tm[:, block] = tf_block, tm_block

    threads = min(threads, len(blocks))
    if threads > 1:
        list(array_pool(threads).map(run, blocks))
    else:
        for block in blocks:
            run(block)
    return np.ascontiguousarray(np.moveaxis(tf, 0, -1)), np.ascontiguousarray(np.moveaxis(tm, 0, -1))

