"""The residuals of many logged runs at once: :func:`~workbench.diagnosis.residuals.replay_residuals`
batched over cases.

A fault set replays thousands of runs through the residual generator. One run at a time,
each sample is a few dozen tensor operations on a hyperstate of two, and the interpreter's
overhead is nearly all the cost. Here every operation acts on all B cases of a batch: the
frozen state filter of the innovation residual (an unscented Kalman filter on the neural
model, with the generator's outlier rule: a reading beyond the gate is not used once, a
second in a row is followed), the lumped energy-balance observers and the pump model.
Each case's residuals equal those of the one-run generator on its raw readings to
rounding (the tests hold them to 1e-9), and do not depend on the other cases of the batch.

Examples
--------
>>> import numpy as np
>>> from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
>>> from workbench.model.checkpoint import load_checkpoint
>>> k = 20
>>> readings = {"t_out_c": np.full((2, k), 250.0), "t_in_c": np.full((2, k), 180.0),
...             "irradiance_w_m2": np.full((2, k), 900.0), "t_amb_c": np.full((2, k), 28.0),
...             "flow_l_s": np.full((2, k), 6.0)}
>>> res = replay_residuals_batch(load_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL)),
...                              readings, np.full((2, k), 6.0))
>>> res["innovation"].shape, float(res["flow_l_s"][0, -1])
((2, 20), 0.0)
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import torch
from torch import Tensor

from workbench.errors import ConfigError, DataError
from workbench.estimation.dual_ukf import DualUKFConfig
from workbench.estimation.sigma_points import MerweScaledSigmaPoints, symmetrize
from workbench.model.checkpoint import Checkpoint
from workbench.model.features import InputMap
from workbench.model.nssnn import output_flat, step_flat
from workbench.physics.field import N_LOOPS
from workbench.physics.lumped import LUMPED_ACUREX, LumpedField
from workbench.physics.pump import ACUREX_PUMP, PumpConfig, delivered_flow_l_s
from workbench.diagnosis.residuals import EXTRA_RESIDUALS, MEASURED, RESIDUALS, ResidualConfig

__all__ = ["replay_residuals_batch"]

#: Readings the replay needs, each (B, K).
_READINGS = ("t_out_c", "t_in_c", "irradiance_w_m2", "t_amb_c", "flow_l_s")
#: Total flow [l/s] taken as the previous command where none is known (as the one-run replay).
_DEFAULT_COMMAND_L_S = 5.0


def _held(values: np.ndarray) -> np.ndarray:
    """Each row's last finite value at every sample (NaN before the first): a missing
    reading reads as the last one, as :class:`~workbench.signals.HeldReadings` holds it."""
    k = values.shape[1]
    index = np.where(np.isfinite(values), np.arange(k), 0)
    np.maximum.accumulate(index, axis=1, out=index)
    return np.take_along_axis(values, index, axis=1)


def _previous_command(cmd: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """The total command of sample k−1 at each k; at k = 0, or where it is missing, the flow
    read at k (or 5 l/s without one)."""
    fallback = np.where(np.isfinite(flow), flow, _DEFAULT_COMMAND_L_S)
    prev = np.empty_like(cmd)
    prev[:, 0] = fallback[:, 0]
    prev[:, 1:] = np.where(np.isfinite(cmd[:, :-1]), cmd[:, :-1], fallback[:, 1:])
    return prev


class _BatchedStateFilter:
    """The generator's frozen state filter (:class:`~workbench.estimation.dual_ukf.DualUKF`
    frozen, with ``reject_gated``) for B cases: x (B, n), P (B, n, n)."""

    def __init__(self, checkpoint: Checkpoint, r_output: float, y0_c: np.ndarray) -> None:
        model = checkpoint.model
        c = DualUKFConfig(r_output=r_output, reject_gated=True)
        self.config = model.config
        self.dtype = dtype = model.theta.dtype
        self.points = MerweScaledSigmaPoints(self.config.n_states, c.alpha, c.beta, c.kappa, dtype=dtype)
        self.theta = model.flat_weights()
        self.u_mean, self.u_std = model.u_mean.detach(), model.u_std.detach()
        self.y_mean, self.y_std = model.y_mean.detach()[0], model.y_std.detach()[0]
        self.gate = c.gate
        n, b = self.config.n_states, len(y0_c)
        eye = torch.eye(n, dtype=dtype)
        self.Q = c.q_x * eye
        self.R = torch.full((1, 1), c.r_output, dtype=dtype) / self.y_std**2
        ys = (torch.as_tensor(y0_c, dtype=dtype) - self.y_mean) / self.y_std
        pinv = torch.linalg.pinv(model.W_C.detach())  # initialise: W_C x̂ = y(0), least norm
        self.x = (pinv[None] @ ys.reshape(b, 1, 1)).reshape(b, n)
        self.P = (c.p_xx0 * eye).expand(b, n, n).clone()
        self.reject = torch.ones(b, dtype=torch.bool)  # reject the next gated reading

    def _transform(self, sigmas: Tensor, noise: Tensor) -> tuple[Tensor, Tensor]:
        mean = (self.points.Wm[None, :, None] * sigmas).sum(dim=1)
        d = sigmas - mean[:, None]
        return mean, symmetrize((d.transpose(-1, -2) * self.points.Wc) @ d + noise)

    def step(self, y_c: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predict with inputs u (B, Nu) (physical, of the last sample), then update with the
        readings y_c (B,) [°C] (NaN: no update). Returns the innovation [°C], its standard
        deviation √S [°C] and whether the reading was missing, each (B,)."""
        u_s = (torch.as_tensor(u, dtype=self.dtype) - self.u_mean) / self.u_std
        if not torch.isfinite(u_s).all():
            bad = int(torch.nonzero(~torch.isfinite(u_s).all(dim=1))[0, 0])
            raise DataError(f"DualUKF.step: input u must be finite, got {u[bad].tolist()} (case {bad} of the batch)")
        sigmas = self.points.sigma_points_batch(self.x, self.P)
        x_prior, P_prior = self._transform(step_flat(sigmas, u_s[:, None, :], self.theta, self.config), self.Q)
        sigmas = self.points.sigma_points_batch(x_prior, P_prior)
        sigmas_h = output_flat(sigmas, self.theta, self.config)
        zp, S = self._transform(sigmas_h, self.R)
        Pxz = ((sigmas - x_prior[:, None]).transpose(-1, -2) * self.points.Wc) @ (sigmas_h - zp[:, None])
        K = Pxz / S  # (B, n, 1): Pxz S⁻¹ with S a 1×1 matrix
        y_s = (torch.as_tensor(y_c, dtype=self.dtype) - self.y_mean) / self.y_std
        missing = torch.isnan(y_s)
        innovation = torch.where(missing, 0.0, y_s)[:, None] - zp
        nis = (innovation * (innovation / S[:, :, 0]))[:, 0]
        gated = ~missing & (nis > self.gate)
        use = ~missing & ~(gated & self.reject)
        x_post = x_prior + (K @ innovation[:, :, None])[:, :, 0]
        P_post = symmetrize(P_prior - K @ S @ K.transpose(-1, -2))
        self.x = torch.where(use[:, None], x_post, x_prior)
        self.P = torch.where(use[:, None, None], P_post, P_prior)
        # an outlier is rejected once; a second one in a row is a real change to follow
        self.reject = ~(gated & self.reject)
        sigma = torch.sqrt(S[:, 0, 0]) * self.y_std
        return (self.y_std * innovation[:, 0]).numpy(), sigma.numpy(), missing.numpy()


def replay_residuals_batch(checkpoint: Checkpoint, readings: Mapping[str, np.ndarray],
                           flow_total_cmd_l_s: np.ndarray, lumped: LumpedField = LUMPED_ACUREX,
                           pump: PumpConfig = ACUREX_PUMP, config: ResidualConfig | None = None) -> dict[str, np.ndarray]:
    """The residuals of B logged runs of K samples, as
    :func:`~workbench.diagnosis.residuals.replay_residuals` gives each on its raw readings.

    Parameters
    ----------
    checkpoint : Checkpoint
        The neural model of the innovation residual (not changed).
    readings : dict
        ``t_out_c``, ``t_in_c``, ``irradiance_w_m2``, ``t_amb_c``, ``flow_l_s`` → (B, K)
        readings [°C, W/m², l/s]; NaN where a reading is missing.
    flow_total_cmd_l_s : (B, K)
        Total flow commanded at each sample [l/s]; sample k's residuals take that of k−1.
    lumped, pump : the nominal lumped field and pump (what the user knows of the plant).
    config : ResidualConfig, optional

    Returns
    -------
    dict
        Each of :data:`~workbench.diagnosis.residuals.RESIDUALS` and
        :data:`~workbench.diagnosis.residuals.EXTRA_RESIDUALS` → (B, K).

    Raises
    ------
    DataError
        A case's first outlet reading is missing, or a model input has no reading yet.
    """
    c = config or ResidualConfig()
    if checkpoint.model.config.n_outputs != 1:
        raise ConfigError(f"the residual model must have one output, got {checkpoint.model.config.n_outputs}")
    r = {name: np.asarray(readings[name], dtype=float) for name in _READINGS}
    cmd = np.asarray(flow_total_cmd_l_s, dtype=float)
    b, k_total = r["t_out_c"].shape
    if any(v.shape != (b, k_total) for v in (*r.values(), cmd)):
        raise DataError(f"replay_residuals_batch: every reading and the command must be ({b}, {k_total})")
    if not np.all(np.isfinite(r["t_out_c"][:, 0])):
        raise DataError("ResidualGenerator: the first outlet reading must be finite")
    held = {name: _held(r[name]) for name in MEASURED}
    prev_cmd = _previous_command(cmd, r["flow_l_s"])
    # each sample's model inputs, from the held readings and the last command per loop
    inputs = InputMap(checkpoint.inputs, "flow_cmd_l_s", MEASURED).values_array(held, prev_cmd / N_LOOPS)
    out = {name: np.zeros((b, k_total)) for name in (*RESIDUALS, *EXTRA_RESIDUALS)}
    state = _BatchedStateFilter(checkpoint, c.r_output, r["t_out_c"][:, 0])
    sigma = np.full(b, np.nan)
    pump_l_s = np.where(np.isfinite(r["flow_l_s"][:, 0]),
                        np.clip(r["flow_l_s"][:, 0], pump.min_total_l_s, pump.max_total_l_s), pump.min_total_l_s)
    t_lumped = r["t_out_c"][:, 0].copy()
    t_lumped_cmd = t_lumped.copy()
    for k in range(1, k_total):
        t_out = r["t_out_c"][:, k]
        innovation, s, missing = state.step(t_out, inputs[:, k - 1])
        sigma = np.where(missing, sigma, s)
        out["innovation"][:, k] = np.where(missing, 0.0, innovation / sigma)
        delivered = delivered_flow_l_s(pump_l_s, prev_cmd[:, k], c.sample_time_s, pump)
        pump_l_s = delivered
        ok = np.isfinite(t_out)
        flow = r["flow_l_s"][:, k]
        measured = np.where(np.isfinite(flow), flow, prev_cmd[:, k])
        disturbances = (held["irradiance_w_m2"][:, k], held["t_in_c"][:, k], held["t_amb_c"][:, k], c.sample_time_s)
        predicted = lumped.step_c(t_lumped, measured, *disturbances)
        res = np.where(ok, t_out - predicted, 0.0)
        out["energy_balance_c"][:, k] = res
        t_lumped = predicted + c.observer_gain * res
        predicted = lumped.step_c(t_lumped_cmd, delivered, *disturbances)
        res = np.where(ok, t_out - predicted, 0.0)
        out["energy_balance_cmd_c"][:, k] = res
        t_lumped_cmd = predicted + c.observer_gain * res
        out["flow_l_s"][:, k] = np.where(np.isfinite(flow), flow - delivered, 0.0)
    # on raw readings the balances on the uncorrected outlet and inlet are the measured-flow one
    out["energy_balance_raw_c"] = out["energy_balance_c"].copy()
    out["energy_balance_raw_inlet_c"] = out["energy_balance_c"].copy()
    t_in, t_in_before = r["t_in_c"][:, 1:], _held(r["t_in_c"])[:, :-1]
    both = np.isfinite(t_in) & np.isfinite(t_in_before)
    out["inlet_rate_c"][:, 1:] = np.where(both, t_in - np.where(both, t_in_before, 0.0), 0.0)
    return out
