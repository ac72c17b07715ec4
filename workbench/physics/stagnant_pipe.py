"""Cooling of the stagnant oil in the passive pipe of a disconnected loop.

A disconnected loop gets no flow; the oil in its insulated passive pipe (the 30 m between
the collectors and the field's outlet header) cools towards ambient by the pipe's losses,
the passive-pipe equation of :mod:`workbench.physics.distributed` with q = 0:

    ρf(T) Cf(T) Af dT/dt = −Up (T − Ta).

When the loop is reconnected this oil is the first to reach the outlet header. The
equation is integrated in sub-steps of at most ``max_step_s``, each the exact exponential
decay with the heat capacity at the sub-step's start temperature; after 47 min the result
is within 0.1 °C of the distributed model's last passive cell (tested).

Examples
--------
>>> round(stagnant_pipe_c(255.0, 30.0, 0.0), 6)
255.0
>>> round(stagnant_pipe_c(255.0, 30.0, 2820.0), 1)  # paper-5.3's 47 min out, ambient 30 °C
80.9
"""

from __future__ import annotations

import math

from workbench.errors import ConfigError
from workbench.physics import oil
from workbench.physics.field import NOMINAL_FIELD, FieldParameters

__all__ = ["stagnant_pipe_c"]


def stagnant_pipe_c(t_start_c: float, t_amb_c: float, duration_s: float, params: FieldParameters = NOMINAL_FIELD,
                    max_step_s: float = 60.0) -> float:
    """Temperature [°C] of stagnant passive-pipe oil after ``duration_s`` [s] without flow.

    Parameters
    ----------
    t_start_c : float
        Oil temperature when the flow stopped [°C].
    t_amb_c : float
        Ambient temperature, held [°C].
    duration_s : float
        Time without flow [s], >= 0.
    params : FieldParameters
        The field's pipe (fluid cross-section Af, loss Up per metre and kelvin).
    max_step_s : float
        Longest sub-step [s].

    Returns
    -------
    float
        T(duration_s) [°C].
    """
    for name, v in (("t_start_c", t_start_c), ("t_amb_c", t_amb_c), ("duration_s", duration_s),
                    ("max_step_s", max_step_s)):
        if not math.isfinite(v):
            raise ConfigError(f"stagnant_pipe_c: {name} must be finite, got {v!r}")
    if duration_s < 0 or max_step_s <= 0:
        raise ConfigError(f"stagnant_pipe_c: duration_s must be >= 0 and max_step_s > 0, got {duration_s!r} and "
                          f"{max_step_s!r}")
    n = max(1, math.ceil(duration_s / max_step_s))
    h = duration_s / n
    t = float(t_start_c)
    for _ in range(n):
        rate = params.passive_loss_w_m_k / (params.fluid_area_m2 * float(oil.volumetric_heat_capacity_j_m3_k(t)))
        t = t_amb_c + (t - t_amb_c) * math.exp(-rate * h)
    return t
