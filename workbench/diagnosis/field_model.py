"""The field-model residual: outlet reading against the distributed-parameter field model.

The lumped energy balance of :mod:`workbench.diagnosis.residuals` has no transport delay:
when a cloud passes, the oil heated under it takes minutes to reach the outlet, and the
lumped model's error then swamps a fault of a few degrees (on cloudy days its residual is
several times larger than on clear ones). This residual runs the field's own PDE
(:class:`~workbench.plant.acurex.AcurexField`, DESIGN.md §2), open loop, driven by the
readings (total flow, effective irradiance, inlet and ambient temperature), and compares its
outlet with the outlet reading. The ten loops are identical and see the same sun, so the
model is one representative loop taking a tenth of the total flow.

On the simulated field the model is the plant's own equations with its parameters, so the
fault-free residual is the sensors' noise carried through the field (about 0.26 °C rms on
clear and cloudy days alike); on a real field its floor is the model's error instead
(unmeasured here), of which the bias tracker takes up the slow part.

A slowly tracked bias b absorbs a steady model–plant mismatch; the residual is
r(k) = y(k) − ŷ(k) − b(k−1), and the tracker steps by the residual clipped to ±c,
b(k) = b(k−1) + g·clip(r(k), −c, c) (g = ``bias_gain``, c = ``bias_step_limit_c``). The
clip keeps a fault out of the bias: a residual of tens of degrees moves it by at most g·c
per sample (0.01 °C, 2.4 °C/h), so the residual keeps the fault's size for as long as it
lasts, and falls back to its floor when the fault clears. Unclipped, the tracker took up
about half of a 20-min fault and then showed it with the opposite sign for more than half
an hour after it had cleared (on the fault sets of 2026-12-13: post-fault residuals of
10–20 °C decaying over 150 samples). A missing reading is replaced by the last valid one (the flow by the
commanded flow), and a missing outlet gives r = 0 and leaves b.

Batched over independent fields (cases): every array is shaped (B,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from workbench.plant.acurex import AcurexField, AcurexParameters


@dataclass(frozen=True)
class FieldModelConfig:
    """Attributes
    ----------
    n_loops : int
        Loops sharing the total flow [-] (ACUREX: 10).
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

    n_loops: int = 10
    cell_length_m: float = 2.0
    bias_gain: float = 0.01
    bias_step_limit_c: float = 1.0
    sample_time_s: float = 15.0

    def __post_init__(self) -> None:
        if not (isinstance(self.n_loops, int) and self.n_loops >= 1):
            raise ValueError(f"FieldModelConfig.n_loops must be a positive integer, got {self.n_loops!r}")
        if not (math.isfinite(self.cell_length_m) and self.cell_length_m > 0):
            raise ValueError(f"FieldModelConfig.cell_length_m must be positive, got {self.cell_length_m!r}")
        if not (math.isfinite(self.bias_gain) and 0 <= self.bias_gain < 1):
            raise ValueError(f"FieldModelConfig.bias_gain must be in [0, 1), got {self.bias_gain!r}")
        if not (self.bias_step_limit_c > 0):  # inf allowed, NaN not
            raise ValueError(f"FieldModelConfig.bias_step_limit_c must be positive, got {self.bias_step_limit_c!r}")
        if not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0):
            raise ValueError(f"FieldModelConfig.sample_time_s must be positive, got {self.sample_time_s!r}")


class FieldModelResidual:
    """``step(t_out_c, flow_total_l_s, flow_total_cmd_l_s, irradiance_w_m2, t_in_c, t_amb_c)
    -> residual [°C]``, each argument (B,) the readings of sample k.

    The first call initialises the model to the steady state of the first readings (they
    must be finite) and returns zeros.
    """

    def __init__(self, batch_size: int = 1, config: FieldModelConfig | None = None,
                 params: AcurexParameters | None = None) -> None:
        self.config = config or FieldModelConfig()
        base = params or AcurexParameters()
        self.params = replace(base, n_loops=1, cell_length_m=self.config.cell_length_m)
        self.batch_size = int(batch_size)
        self.field = AcurexField(self.params, batch_size=self.batch_size)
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
        n = self.config.n_loops
        new = np.stack([irr, t_in, t_amb, flow_cmd])
        if self._held is None:
            flow0 = np.where(np.isfinite(flow), flow, flow_cmd)
            if not (np.all(np.isfinite(new)) and np.all(np.isfinite(flow0)) and np.all(np.isfinite(y))):
                raise ValueError("FieldModelResidual: the first readings must be finite")
            self.field.set_steady_state(irr, t_in, t_amb, flow0 / n)
            self.bias_c = y - self.field.t_fluid_c[:, 0, -1]
            self._held = new
            return np.zeros(self.batch_size)
        prev = self._held
        flow_used = np.where(np.isfinite(flow), flow, prev[3])
        out = self.field.step(np.maximum(flow_used / n, 0.0), prev[0], prev[1], prev[2],
                              dt_s=self.config.sample_time_s)
        ok = np.isfinite(y)
        residual = np.where(ok, y - out.t_out_c - self.bias_c, 0.0)
        c = self.config
        self.bias_c = self.bias_c + c.bias_gain * np.clip(residual, -c.bias_step_limit_c, c.bias_step_limit_c)
        self._held = np.where(np.isfinite(new), new, prev)
        return residual


#: A run's columns :func:`field_model_residuals` reads, in :meth:`FieldModelResidual.step`'s order.
READINGS = ("t_out_c", "flow_l_s", "flow_total_cmd_l_s", "irradiance_w_m2", "t_in_c", "t_amb_c")


def field_model_residuals(readings: dict[str, np.ndarray], config: FieldModelConfig | None = None) -> np.ndarray:
    """The residual over whole runs at once: ``readings`` maps each of :data:`READINGS` to a
    (B, K) array (B runs of K samples; a run's signals table has these columns); returns
    (B, K) [°C], equal to stepping :class:`FieldModelResidual` through the samples."""
    names = READINGS
    missing = [n for n in names if n not in readings]
    if missing:
        raise ValueError(f"field_model_residuals: missing readings {missing}")
    arrays = [np.asarray(readings[n], dtype=float) for n in names]
    shape = arrays[0].shape
    if len(shape) != 2 or any(a.shape != shape for a in arrays):
        raise ValueError(f"field_model_residuals: readings must share one (B, K) shape, got "
                         f"{ {n: a.shape for n, a in zip(names, arrays)} }")
    observer = FieldModelResidual(shape[0], config)
    return np.stack([observer.step(*(a[:, k] for a in arrays)) for k in range(shape[1])], axis=1)
