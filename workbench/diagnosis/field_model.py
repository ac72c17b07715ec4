"""The field-model residual: outlet reading against the distributed-parameter field model.

The lumped energy balance of :mod:`workbench.diagnosis.residuals` has no transport delay:
when a cloud passes, the oil heated under it takes minutes to reach the outlet, and the
lumped model's error then swamps a fault of a few degrees (on cloudy days its residual is
several times larger than on clear ones). This residual runs the field's PDE
(:mod:`workbench.physics.distributed`) with the field's nominal parameters, open loop,
driven by the readings (total flow, effective irradiance, inlet and ambient temperature),
and compares its outlet with the outlet reading. The loops of the nominal field are
identical and see the same sun, so the model is one representative loop taking its share of
the total flow.

On a plant that is the nominal field, the fault-free residual is the sensors' noise carried
through the field (about 0.26 °C rms on clear and cloudy days alike); on any other plant
its floor is the model's error, of which the bias tracker takes up the slow part.

A slowly tracked bias b absorbs a steady model–plant mismatch; the residual is
r(k) = y(k) − ŷ(k) − b(k−1), and the tracker steps by the residual clipped to ±c,
b(k) = b(k−1) + g·clip(r(k), −c, c) (g = ``bias_gain``, c = ``bias_step_limit_c``). The
clip keeps a fault out of the bias: a residual of tens of degrees moves it by at most g·c
per sample (0.01 °C, 2.4 °C/h), so the residual keeps the fault's size for as long as it
lasts, and falls back to its floor when the fault clears; an unclipped tracker would take
up a long fault and then show it with the opposite sign after it has cleared. A missing
reading is replaced by the last valid one (the flow by the commanded flow), and a missing
outlet gives r = 0 and leaves b.

Batched over independent fields (cases): every array is shaped (B,).

Examples
--------
>>> from workbench.physics.field import NOMINAL_FIELD
>>> observer = FieldModelResidual(NOMINAL_FIELD, batch_size=1)
>>> readings = (250.0, 6.0, 6.0, 900.0, 180.0, 28.0)
>>> observer.step(*readings).tolist()  # the first call initialises the model
[0.0]
>>> abs(float(observer.step(*readings)[0])) < 5.0
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from workbench.errors import ConfigError, DataError
from workbench.physics import distributed
from workbench.physics.field import FieldParameters

__all__ = ["FieldModelConfig", "FieldModelResidual", "READINGS", "field_model_residuals"]


@dataclass(frozen=True)
class FieldModelConfig:
    """Settings of the field-model residual.

    Attributes
    ----------
    cell_length_m : float
        Grid of the representative loop [m].
    bias_gain : float
        Per-sample gain g of the bias tracker, in [0, 1) [-]: 0.01 follows a steady mismatch
        over about 25 min, much slower than any fault's onset.
    bias_step_limit_c : float
        c, the residual's clip in the tracker's step [°C], positive (``inf``: no clip). 1 °C
        is about four times the simulated field's fault-free residual (0.26 °C rms), so
        noise is tracked as unclipped and a fault at g·c per sample.
    sample_time_s : float
    """

    cell_length_m: float = 2.0
    bias_gain: float = 0.01
    bias_step_limit_c: float = 1.0
    sample_time_s: float = 15.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_length_m) and self.cell_length_m > 0):
            raise ConfigError(f"FieldModelConfig.cell_length_m must be positive, got {self.cell_length_m!r}")
        if not (math.isfinite(self.bias_gain) and 0 <= self.bias_gain < 1):
            raise ConfigError(f"FieldModelConfig.bias_gain must be in [0, 1), got {self.bias_gain!r}")
        if not (self.bias_step_limit_c > 0):  # inf allowed, NaN not
            raise ConfigError(f"FieldModelConfig.bias_step_limit_c must be positive, got {self.bias_step_limit_c!r}")
        if not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0):
            raise ConfigError(f"FieldModelConfig.sample_time_s must be positive, got {self.sample_time_s!r}")


class FieldModelResidual:
    """``step(t_out_c, flow_total_l_s, flow_total_cmd_l_s, irradiance_w_m2, t_in_c, t_amb_c)
    -> residual [°C]``, each argument (B,) the readings of sample k.

    The first call initialises the model to the steady state of the first readings (they
    must be finite) and returns zeros.

    Parameters
    ----------
    params : FieldParameters
        The field's nominal parameters (the model is one loop of this field).
    batch_size : int
        Independent fields (cases) observed at once.
    config : FieldModelConfig, optional
    """

    def __init__(self, params: FieldParameters, batch_size: int = 1, config: FieldModelConfig | None = None) -> None:
        self.config = config or FieldModelConfig()
        self.n_loops = params.n_loops
        self.params = replace(params, n_loops=1, cell_length_m=self.config.cell_length_m)
        self.t_fluid_c, self.t_metal_c = distributed.uniform_state(self.params, batch_size, 150.0)
        self.batch_size = self.t_fluid_c.shape[0]
        self.bias_c = np.zeros(self.batch_size)
        # (4, B): irradiance, t_in, t_amb and commanded total flow of k−1 (last valid values)
        self._held: np.ndarray | None = None

    def step(self, t_out_c: ArrayLike, flow_total_l_s: ArrayLike, flow_total_cmd_l_s: ArrayLike,
             irradiance_w_m2: ArrayLike, t_in_c: ArrayLike, t_amb_c: ArrayLike) -> np.ndarray:
        """Residual of sample k (B,) [°C].

        The model steps from k−1 to k on the sun, inlet and ambient readings of k−1 and on
        the flow read at k (the flow meter reports what the pump delivered since k−1; when
        the reading is missing, the total flow commanded at k−1).
        """
        args = [np.broadcast_to(np.asarray(a, dtype=float), (self.batch_size,))
                for a in (t_out_c, flow_total_l_s, flow_total_cmd_l_s, irradiance_w_m2, t_in_c, t_amb_c)]
        y, flow, flow_cmd, irr, t_in, t_amb = args
        n = self.n_loops
        new = np.stack([irr, t_in, t_amb, flow_cmd])
        if self._held is None:
            flow0 = np.where(np.isfinite(flow), flow, flow_cmd)
            if not (np.all(np.isfinite(new)) and np.all(np.isfinite(flow0)) and np.all(np.isfinite(y))):
                raise DataError("FieldModelResidual: the first readings must be finite")
            b = self.batch_size
            self.t_fluid_c, self.t_metal_c = distributed.steady_state(
                self.params, *(distributed.as_batch(nm, a, b) for nm, a in
                               (("irradiance_w_m2", irr), ("t_in_c", t_in), ("t_amb_c", t_amb),
                                ("flow_total_l_s", flow0 / n))))
            self.bias_c = y - self.t_fluid_c[:, 0, -1]
            self._held = new
            return np.zeros(self.batch_size)
        prev = self._held
        flow_used = np.where(np.isfinite(flow), flow, prev[3])
        step = distributed.advance(self.params, self.t_fluid_c, self.t_metal_c, np.maximum(flow_used / n, 0.0),
                                   prev[0], prev[1], prev[2], dt_s=self.config.sample_time_s)
        self.t_fluid_c, self.t_metal_c = step.t_fluid_c, step.t_metal_c
        out = step.output
        ok = np.isfinite(y)
        residual = np.where(ok, y - out.t_out_c - self.bias_c, 0.0)
        c = self.config
        self.bias_c = self.bias_c + c.bias_gain * np.clip(residual, -c.bias_step_limit_c, c.bias_step_limit_c)
        self._held = np.where(np.isfinite(new), new, prev)
        return residual


#: A run's columns :func:`field_model_residuals` reads, in :meth:`FieldModelResidual.step`'s order.
READINGS = ("t_out_c", "flow_l_s", "flow_total_cmd_l_s", "irradiance_w_m2", "t_in_c", "t_amb_c")


def field_model_residuals(params: FieldParameters, readings: dict[str, np.ndarray],
                          config: FieldModelConfig | None = None) -> np.ndarray:
    """The residual over whole runs at once: ``readings`` maps each of :data:`READINGS` to a
    (B, K) array (B runs of K samples; a run's signals table has these columns); returns
    (B, K) [°C], equal to stepping :class:`FieldModelResidual` of the nominal ``params``
    through the samples."""
    names = READINGS
    missing = [n for n in names if n not in readings]
    if missing:
        raise DataError(f"field_model_residuals: missing readings {missing}")
    arrays = [np.asarray(readings[n], dtype=float) for n in names]
    shape = arrays[0].shape
    if len(shape) != 2 or any(a.shape != shape for a in arrays):
        raise DataError(f"field_model_residuals: readings must share one (B, K) shape, got "
                         f"{ {n: a.shape for n, a in zip(names, arrays)} }")
    observer = FieldModelResidual(params, shape[0], config)
    return np.stack([observer.step(*(a[:, k] for a in arrays)) for k in range(shape[1])], axis=1)
