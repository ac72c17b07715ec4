"""The distributed-parameter model of the ACUREX field: the PDE of each loop, as functions.

Along the active tube (x), per loop (Camacho, Berenguel and Rubio, *Advanced Control of
Solar Plants*, 1997)::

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
sub-step. Three integrators compute the same operations: a fused loop compiled from C
(:mod:`workbench.physics.field_kernel`, used where a C compiler is found), an array
program over all fields (:mod:`workbench.physics.field_substeps`) and tensor operations on
a torch device (:mod:`workbench.physics.field_torch`, for a GPU). All arrays are shaped
``(batch, loop, cell)``: many independent fields at once.

These are pure functions of a state ``(t_fluid_c, t_metal_c)``: the simulator
(:class:`workbench.sim.field.AcurexField`) holds the plant's state, and any model of the
field (the diagnosis' field model, the exact-model bound) holds its own.

Examples
--------
>>> from workbench.physics.field import NOMINAL_FIELD
>>> tf, tm = uniform_state(NOMINAL_FIELD, batch_size=1, t_c=200.0)
>>> step = advance(NOMINAL_FIELD, tf, tm, flow_total_l_s=6.0, irradiance_w_m2=0.0, t_in_c=200.0,
...                t_amb_c=25.0)
>>> bool(step.output.t_out_c[0] < 200.0)  # no sun: the oil loses heat on its way
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from workbench.errors import ConfigError, DataError
from workbench.physics import field_kernel, field_substeps, field_torch, oil
from workbench.physics.field import L_S_PER_M3_S, FieldParameters
from workbench.physics.steady_state import steady_state_nodes

__all__ = ["FieldOutput", "FieldStep", "as_batch", "split_flow", "uniform_state", "steady_state",
           "cell_centres_m", "advance"]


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


@dataclass
class FieldStep:
    """The state after one sample, what the field returned, and the sub-steps it took.

    Attributes
    ----------
    t_fluid_c : (B, L, active + passive cells) oil temperature [°C].
    t_metal_c : (B, L, active cells) tube-wall temperature [°C].
    output : FieldOutput
    substeps : int
        Largest number of sub-steps a field of the batch took [-].
    """

    t_fluid_c: np.ndarray
    t_metal_c: np.ndarray
    output: FieldOutput
    substeps: int


def as_batch(name: str, value: ArrayLike, batch: int) -> np.ndarray:
    """``value`` as a finite (B,) array: a scalar is repeated over the batch."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(batch, float(arr))
    if arr.shape != (batch,):
        raise DataError(f"{name} must be a scalar or shape ({batch},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name} must be finite, got {arr[~np.isfinite(arr)][0]!r}")
    return arr


def _as_loops(name: str, value: ArrayLike | None, batch: int, n_loops: int, default: float) -> np.ndarray:
    if value is None:
        return np.full((batch, n_loops), default)
    arr = np.asarray(value, dtype=float)
    arr = np.broadcast_to(arr, (batch, n_loops)) if arr.ndim <= 2 else arr
    if arr.shape != (batch, n_loops):
        raise DataError(f"{name} must broadcast to ({batch}, {n_loops}), got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name} must be finite")
    return arr


def _optional_factor(name: str, value: ArrayLike | None, batch: int, n_loops: int) -> np.ndarray | None:
    """A per-loop factor >= 0 as (B, L), or None when not given (the nominal path)."""
    if value is None:
        return None
    arr = _as_loops(name, value, batch, n_loops, 1.0)
    if np.any(arr < 0):
        raise DataError(f"{name} must be >= 0, got {arr.min()!r}")
    return arr


def split_flow(flow_total_l_s: np.ndarray, loop_open: np.ndarray, share: np.ndarray | None = None) -> np.ndarray:
    """Flow per loop [l/s], shape (B, L): the total split among the open loops, equally, or in
    proportion to ``share`` (B, L) (the loops' hydraulic conductances; renormalised over the
    open loops).

    Examples
    --------
    >>> split_flow(np.array([6.0]), np.array([[True, True, False]])).tolist()
    [[3.0, 3.0, 0.0]]
    >>> split_flow(np.array([6.0]), np.array([[True, True, False]]), np.array([[2.0, 1.0, 5.0]])).tolist()
    [[4.0, 2.0, 0.0]]
    """
    if share is not None:
        weight = share * loop_open
        wsum = weight.sum(axis=-1, keepdims=True)
        return np.divide(flow_total_l_s[:, None] * weight, wsum, out=np.zeros_like(weight, dtype=float),
                         where=wsum > 0)
    n_open = loop_open.sum(axis=-1, keepdims=True)
    per_loop = np.divide(flow_total_l_s[:, None], n_open, out=np.zeros_like(n_open, dtype=float), where=n_open > 0)
    return per_loop * loop_open


def cell_centres_m(params: FieldParameters) -> np.ndarray:
    """Position of each fluid cell's centre along the loop, from the inlet [m]."""
    return (np.arange(params.n_active_cells + params.n_passive_cells) + 0.5) * params.dx_m


def uniform_state(params: FieldParameters, batch_size: int, t_c: float) -> tuple[np.ndarray, np.ndarray]:
    """Oil and metal of every loop of ``batch_size`` fields at one temperature ``t_c`` [°C]."""
    if isinstance(batch_size, bool) or not float(batch_size).is_integer() or batch_size < 1:
        raise ConfigError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    shape = (int(batch_size), params.n_loops)
    return (np.full(shape + (params.n_active_cells + params.n_passive_cells,), float(t_c)),
            np.full(shape + (params.n_active_cells,), float(t_c)))


def steady_state(params: FieldParameters, irradiance_w_m2: ArrayLike, t_in_c: ArrayLike, t_amb_c: ArrayLike,
                 flow_total_l_s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The steady profile of every field of the batch (all loops open): ``(t_fluid_c, t_metal_c)``.

    Each argument is a scalar or (B,); the batch size is the longest of them.
    """
    b = max(np.size(a) for a in (irradiance_w_m2, t_in_c, t_amb_c, flow_total_l_s))
    irr, tin, tam, q = (as_batch(n, a, b) for n, a in (("irradiance_w_m2", irradiance_w_m2), ("t_in_c", t_in_c),
                                                        ("t_amb_c", t_amb_c), ("flow_total_l_s", flow_total_l_s)))
    _, tf, tm = steady_state_nodes(params, irr, tin, tam, q)
    centres = slice(1, None, 2)  # the nodes every half cell: faces and centres in turn
    na = params.n_active_cells
    shape = (b, params.n_loops, tf.shape[1] // 2)
    t_fluid = np.broadcast_to(tf[:, None, centres], shape).copy()
    t_metal = np.broadcast_to(tm[:, None, centres][..., :na], shape[:2] + (na,)).copy()
    return t_fluid, t_metal


def _outputs(loop_out: np.ndarray, is_open: np.ndarray, q_tot: np.ndarray, q_loop_l_s: np.ndarray,
             tin: np.ndarray) -> FieldOutput:
    """The field's outputs from the loops' outlets: the open loops mixed by heat-capacity flow."""
    weight = is_open * oil.volumetric_heat_capacity_j_m3_k(loop_out)
    wsum = weight.sum(axis=-1)
    mixed = np.where(
        wsum > 0,
        (weight * loop_out).sum(axis=-1) / np.where(wsum > 0, wsum, 1.0),
        loop_out.mean(axis=-1),
    )
    power = q_tot / L_S_PER_M3_S * (oil.volumetric_enthalpy_j_m3(mixed) - oil.volumetric_enthalpy_j_m3(tin))
    return FieldOutput(t_out_c=mixed, loop_t_out_c=loop_out.copy(), loop_flow_l_s=q_loop_l_s,
                      flow_total_l_s=q_tot.copy(), power_w=power)


def advance(
    params: FieldParameters,
    t_fluid_c: np.ndarray,
    t_metal_c: np.ndarray,
    flow_total_l_s: ArrayLike,
    irradiance_w_m2: ArrayLike,
    t_in_c: ArrayLike,
    t_amb_c: ArrayLike,
    loop_open: ArrayLike | None = None,
    optical_factor: ArrayLike | None = None,
    dt_s: float = 15.0,
    heat_loss_factor: ArrayLike | None = None,
    flow_share: ArrayLike | None = None,
) -> FieldStep:
    """Advance every field of the batch by one sample; the given state is not changed.

    Parameters
    ----------
    params : FieldParameters
        Physics and grid.
    t_fluid_c, t_metal_c : (B, L, cells)
        State at the start of the sample [°C].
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
    heat_loss_factor : (L,) or (B, L), optional
        Multiplier of each loop's heat losses (worn insulation, a receiver's lost vacuum),
        default 1.
    flow_share : (L,) or (B, L), optional
        Relative hydraulic conductance of each loop: the flow splits in proportion among the
        open loops (default equal shares).

    Returns
    -------
    FieldStep
        The state at the end of the sample and the field's outputs.
    """
    p = params
    b = t_fluid_c.shape[0]
    q_tot = as_batch("flow_total_l_s", flow_total_l_s, b)
    if np.any(q_tot < 0):
        raise DataError(f"flow_total_l_s must be >= 0, got {q_tot.min()!r}")
    irr = np.maximum(as_batch("irradiance_w_m2", irradiance_w_m2, b), 0.0)
    tin = as_batch("t_in_c", t_in_c, b)
    tam = as_batch("t_amb_c", t_amb_c, b)
    is_open = _as_loops("loop_open", loop_open, b, p.n_loops, 1.0) > 0.5
    opt = _as_loops("optical_factor", optical_factor, b, p.n_loops, 1.0)
    loss, share = (_optional_factor(n, v, b, p.n_loops) for n, v in (("heat_loss_factor", heat_loss_factor),
                                                                      ("flow_share", flow_share)))
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ConfigError(f"dt_s must be positive, got {dt_s!r}")

    q_loop_l_s = split_flow(q_tot, is_open, share)
    q_loop = q_loop_l_s / L_S_PER_M3_S  # m³/s, (B, L)
    velocity = q_loop / p.fluid_area_m2  # m/s
    # Each field takes the sub-steps its own fastest loop needs (CFL), so a field's
    # trajectory does not depend on what else is in the batch.
    n_sub = np.maximum(
        math.ceil(dt_s / p.max_substep_s), np.ceil(velocity.max(axis=-1) * dt_s / (p.max_courant * p.dx_m))
    ).astype(int)
    absorbed_w_m = p.optical_efficiency * p.aperture_width_m * irr[:, None] * opt * is_open
    q_ht = np.maximum(q_loop, p.ht_min_flow_m3_s)
    integrate = {"c": field_kernel.integrate, "numpy": field_substeps.integrate,
                 "torch": field_torch.integrate}[field_kernel.selected()]
    t_fluid, t_metal = integrate(p, t_fluid_c, t_metal_c, velocity, n_sub, absorbed_w_m, q_ht, tin, tam, dt_s, loss)
    output = _outputs(t_fluid[..., -1], is_open, q_tot, q_loop_l_s, tin)
    return FieldStep(t_fluid, t_metal, output, int(n_sub.max()))
