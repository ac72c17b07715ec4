"""Residuals from analytical redundancy.

Each residual compares a measurement with what an independent model says it should be;
they react to different faults, so their pattern isolates them:

* ``innovation`` — outlet reading against the one-step prediction of the offline neural
  model (a frozen state filter, :class:`~workbench.estimation.dual_ukf.DualUKF`), divided by
  the predicted standard deviation √S: jumps with an outlet-sensor fault, reacts to inlet
  sensor faults (Tin is a model input) and, slowly, to parameter faults;
* ``energy_balance_c`` — outlet reading against a lumped energy-balance observer of the
  field (:mod:`workbench.physics.lumped`, the literature's nominal coefficients) [°C];
* ``flow_l_s`` — measured total flow against the pump model's response to the command
  [l/s]: actuator and flow-meter faults;
* ``inlet_rate_c`` — change of the inlet reading over one sample [°C]: the tank cannot move
  10 °C in 15 s, a sensor can.

Besides these, ``energy_balance_cmd_c`` is the energy balance driven by the pump model's
delivered flow instead of the measured one: with a flow residual, whichever of the two
balances fits the outlet says whether the pump or the flow meter is at fault. And
``energy_balance_raw_c`` is the same observer fed with the outlet reading as the sensor
gave it (``raw_t_out_c``) rather than the supervisor's corrected one: while an outlet bias
is being subtracted, whichever of the two fits the physics says whether the bias is real.
Likewise ``energy_balance_raw_inlet_c`` is fed with the inlet reading as the sensor gave it
(``raw_t_in_c``): after an inlet step, the outlet answers a real change of the inlet as
this balance says, and does not answer a sensor's step.

:meth:`ResidualGenerator.in_model_range` says whether the readings are within the range the
neural model was trained on (its inputs' mean ± :data:`MODEL_RANGE_SIGMA` standard
deviations): outside it the innovation says nothing of faults.

``step`` takes the observation of sample k and the total flow commanded at k−1. The
generator's models are given explicitly: the neural model, the lumped field and the pump's
limits, all nominal (what a user of a real field knows), never the simulator's.

Examples
--------
>>> from workbench.loop import Observation
>>> from workbench.resources import DEFAULT_RESIDUAL_MODEL, shipped_checkpoint
>>> gen = ResidualGenerator.from_checkpoint(shipped_checkpoint(DEFAULT_RESIDUAL_MODEL))
>>> obs = Observation(43200.0, t_out_c=250.0, t_in_c=180.0, irradiance_w_m2=900.0, t_amb_c=28.0, flow_l_s=6.0)
>>> sorted(gen.step(obs, 6.0))[:2]
['energy_balance_c', 'energy_balance_cmd_c']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from workbench.errors import DataError
from workbench.estimation.dual_ukf import DualEstimate, DualUKF, DualUKFConfig
from workbench.estimation.dual_ukf_batch import step_many
from workbench.loop import Observation
from workbench.model.checkpoint import Checkpoint, load_checkpoint
from workbench.model.features import InputMap
from workbench.physics.field import N_LOOPS
from workbench.physics.lumped import LUMPED_ACUREX, LumpedField
from workbench.physics.pump import ACUREX_PUMP, PumpConfig, pump_response
from workbench.signals import SIGNALS, HeldReadings
from workbench.validation import require_positive, require_range

__all__ = ["RESIDUALS", "EXTRA_RESIDUALS", "MODEL_RANGE_SIGMA", "MEASURED", "ResidualConfig", "ResidualGenerator", "replay_residuals"]

#: The residuals the detectors watch.
RESIDUALS = ("innovation", "energy_balance_c", "flow_l_s", "inlet_rate_c")
#: The two further energy balances (see the module docstring).
EXTRA_RESIDUALS = ("energy_balance_cmd_c", "energy_balance_raw_c", "energy_balance_raw_inlet_c")
#: Half-width of the neural model's range, in standard deviations of its training inputs.
MODEL_RANGE_SIGMA = 3.0
#: The measured disturbances the models read.
MEASURED = ("irradiance_w_m2", "t_in_c", "t_amb_c")


@dataclass(frozen=True)
class ResidualConfig:
    """Settings of the residual generator.

    Attributes
    ----------
    observer_gain : float
        Correction of the lumped observer per sample [-]: small, so that slow mismatch is
        followed and sudden faults stand out.
    sample_time_s : float
    r_output : float
        Measurement-noise variance of the frozen state filter [°C²].
    """

    observer_gain: float = 0.1
    sample_time_s: float = 15.0
    r_output: float = 4.0

    def __post_init__(self) -> None:
        require_range(self, "observer_gain", 0.0, 1.0)
        require_positive(self, "sample_time_s", "r_output")


class ResidualGenerator:
    """``step(observation, flow_total_cmd_prev_l_s) -> dict`` of :data:`RESIDUALS` and
    :data:`EXTRA_RESIDUALS`.

    Parameters
    ----------
    checkpoint : Checkpoint
        The offline neural model of the innovation residual (copied into a frozen filter).
    lumped : LumpedField
        The lumped field model of the energy balances (nominal coefficients).
    pump : PumpConfig
        The pump's nominal limits, for the flow the command should deliver.
    config : ResidualConfig, optional
    """

    def __init__(self, checkpoint: Checkpoint, lumped: LumpedField, pump: PumpConfig,
                 config: ResidualConfig | None = None) -> None:
        self.config = config or ResidualConfig()
        self.lumped = lumped
        ckpt = checkpoint
        self.inputs = InputMap(ckpt.inputs, "flow_cmd_l_s", MEASURED)
        # robust: a reading beyond the innovation gate is not used to correct the state (once)
        self.filter = DualUKF(ckpt.model, DualUKFConfig(r_output=self.config.r_output, reject_gated=True))
        self.filter.freeze()
        self.pump_config = pump
        self._pump_flow_l_s: float | None = None  # the pump model's delivered flow (None: unknown)
        self._inputs_prev = None
        self._t_lumped = float("nan")
        self._t_lumped_cmd = float("nan")
        self._t_lumped_raw = float("nan")
        self._t_lumped_raw_inlet = float("nan")
        self._t_in_prev = float("nan")
        model = ckpt.model
        self._range = {name: (float(model.u_mean[i] - MODEL_RANGE_SIGMA * model.u_std[i]),
                              float(model.u_mean[i] + MODEL_RANGE_SIGMA * model.u_std[i]))
                       for i, name in enumerate(ckpt.inputs) if name in MEASURED}
        self._held = HeldReadings("ResidualGenerator")
        self.y_pred_c = float("nan")  # ŷ(k|k−1)
        self.y_filt_c = float("nan")  # ŷ(k|k)
        self.y_prev_c = float("nan")  # ŷ(k−1|k−1)
        self.sigma_c = float("nan")
        self.delivered_l_s = float("nan")  # total flow the pump model says the last command delivered

    @classmethod
    def from_checkpoint(cls, path: str | Path, lumped: LumpedField = LUMPED_ACUREX, pump: PumpConfig = ACUREX_PUMP,
                        config: ResidualConfig | None = None) -> "ResidualGenerator":
        """The generator on the neural model of a checkpoint file (nominal lumped model and pump
        unless given)."""
        return cls(load_checkpoint(path), lumped, pump, config)

    def in_model_range(self, obs: Observation) -> bool:
        """True when every measured input of the neural model is within its training range
        (missing readings count as in range)."""
        for name, (lo, hi) in self._range.items():
            value = getattr(obs, name)
            if math.isfinite(value) and not lo <= value <= hi:
                return False
        return True

    def _readings(self, obs: Observation) -> dict[str, float]:
        nan = float("nan")
        return {name: self._held.hold(name, getattr(obs, name), default=nan) for name in MEASURED}

    def _lumped_step(self, t_c: float, flow_total_l_s: float, signals: dict[str, float]) -> float:
        """One sample of the lumped balance from T = ``t_c`` [°C]."""
        return float(self.lumped.step_c(t_c, flow_total_l_s, signals["irradiance_w_m2"], signals["t_in_c"],
                                        signals["t_amb_c"], self.config.sample_time_s))

    def step(self, obs: Observation, flow_total_cmd_prev_l_s: float, outlet_valid: bool = True,
             raw_t_out_c: float | None = None, raw_t_in_c: float | None = None) -> dict[str, float]:
        """Residuals of sample k. ``outlet_valid=False`` runs the model without the outlet reading
        (when the supervisor knows it is faulty); the prediction is then the model's own.
        ``raw_t_out_c`` and ``raw_t_in_c`` are the outlet and inlet readings before any
        correction (default: those of ``obs``)."""
        signals, measured = self._begin(obs, outlet_valid, raw_t_out_c)
        est = None if measured is None else self.filter.step(*measured)
        return self._end(est, obs, signals, flow_total_cmd_prev_l_s, outlet_valid, raw_t_out_c, raw_t_in_c)

    @classmethod
    def step_batch(cls, generators: Sequence["ResidualGenerator"], calls: Sequence[dict]) -> list[dict[str, float]]:
        """:meth:`step` of several generators (``calls``: each one's keyword arguments): the
        frozen filters of one checkpoint step together
        (:func:`workbench.estimation.dual_ukf_batch.step_many`), the same estimates as one by one."""
        begun = [g._begin(c["obs"], c.get("outlet_valid", True), c.get("raw_t_out_c")) for g, c in zip(generators, calls)]
        estimates: list[DualEstimate | None] = [None] * len(generators)
        groups: dict[tuple, list[int]] = {}
        for i, (g, (_, measured)) in enumerate(zip(generators, begun)):
            if measured is not None:
                groups.setdefault(g.filter.batch_key, []).append(i)
        for members in groups.values():
            if len(members) == 1:
                estimates[members[0]] = generators[members[0]].filter.step(*begun[members[0]][1])
                continue
            y = torch.stack([begun[i][1][0] for i in members])
            u = torch.stack([begun[i][1][1] for i in members])
            for i, est in zip(members, step_many([generators[i].filter for i in members], y, u)):
                estimates[i] = est
        return [g._end(est, c["obs"], signals, c["flow_total_cmd_prev_l_s"], c.get("outlet_valid", True),
                       c.get("raw_t_out_c"), c.get("raw_t_in_c"))
                for g, c, est, (signals, _) in zip(generators, calls, estimates, begun)]

    def _begin(self, obs: Observation, outlet_valid: bool,
               raw_t_out_c: float | None) -> tuple[dict[str, float], tuple | None]:
        """The held readings of sample k and the filter's (y(k), u(k−1)); on the first sample
        the generator is initialised and there is nothing to filter (None)."""
        signals = self._readings(obs)
        if self._inputs_prev is not None:
            self.y_prev_c = self.y_filt_c
            y = obs.t_out_c if outlet_valid else float("nan")
            return signals, (torch.tensor([y], dtype=torch.float64), torch.as_tensor(self._inputs_prev))
        if not math.isfinite(obs.t_out_c):
            raise DataError("ResidualGenerator: the first outlet reading must be finite")
        self.filter.initialise(torch.tensor([obs.t_out_c], dtype=torch.float64))
        # the pump model starts at the flow read, or at its minimum without a reading
        self._pump_flow_l_s = (self.pump_config.clip(obs.flow_l_s) if math.isfinite(obs.flow_l_s)
                               else self.pump_config.min_total_l_s)
        self._t_lumped = self._t_lumped_cmd = obs.t_out_c
        raw = obs.t_out_c if raw_t_out_c is None else raw_t_out_c
        self._t_lumped_raw = raw if math.isfinite(raw) else obs.t_out_c
        self._t_lumped_raw_inlet = obs.t_out_c
        self.delivered_l_s = obs.flow_l_s
        self.y_pred_c = self.y_filt_c = self.y_prev_c = obs.t_out_c
        return signals, None

    def _end(self, est: DualEstimate | None, obs: Observation, signals: dict[str, float],
             flow_total_cmd_prev_l_s: float, outlet_valid: bool, raw_t_out_c: float | None,
             raw_t_in_c: float | None) -> dict[str, float]:
        """The residuals of sample k from the filter's estimate (None on the first sample)."""
        c = self.config
        q_cmd = flow_total_cmd_prev_l_s / N_LOOPS
        raw = obs.t_out_c if raw_t_out_c is None else raw_t_out_c
        res = {name: 0.0 for name in (*RESIDUALS, *EXTRA_RESIDUALS)}
        if est is not None:
            # an outlier is rejected once; a second one in a row is a real change to follow
            self.filter.xf.reject_gated = not (est.gated and not est.skipped and self.filter.xf.reject_gated)
            self.y_pred_c = float(est.y_pred[0])
            self.y_filt_c = float(est.y_filt[0])
            self.sigma_c = float(torch.sqrt(self.filter.xf.S[0, 0]) * self.filter.model.y_std[0]) if not est.skipped else self.sigma_c
            res["innovation"] = float(est.innovation[0] / self.sigma_c) if not est.skipped else 0.0
            delivered = pump_response(self._pump_flow_l_s, flow_total_cmd_prev_l_s, c.sample_time_s,
                                      self.pump_config).flow_total_l_s
            self._pump_flow_l_s = delivered
            # lumped energy-balance observer, driven by the measured flow and disturbances
            outlet_ok = outlet_valid and math.isfinite(obs.t_out_c)
            measured_l_s = obs.flow_l_s if math.isfinite(obs.flow_l_s) else flow_total_cmd_prev_l_s
            predicted = self._lumped_step(self._t_lumped, measured_l_s, signals)
            res["energy_balance_c"] = (obs.t_out_c - predicted) if outlet_ok else 0.0
            self._t_lumped = predicted + (c.observer_gain * res["energy_balance_c"])
            # the same observer driven by the flow the pump model says the command delivered:
            # it is the right one when the flow meter, not the pump, is at fault
            predicted = self._lumped_step(self._t_lumped_cmd, delivered, signals)
            res["energy_balance_cmd_c"] = (obs.t_out_c - predicted) if outlet_ok else 0.0
            self._t_lumped_cmd = predicted + (c.observer_gain * res["energy_balance_cmd_c"])
            # and the one fed with the uncorrected reading
            predicted = self._lumped_step(self._t_lumped_raw, measured_l_s, signals)
            res["energy_balance_raw_c"] = (raw - predicted) if outlet_ok and math.isfinite(raw) else 0.0
            self._t_lumped_raw = predicted + (c.observer_gain * res["energy_balance_raw_c"])
            # and the one fed with the uncorrected inlet reading
            raw_inlet = dict(signals)
            if raw_t_in_c is not None and math.isfinite(raw_t_in_c):
                raw_inlet["t_in_c"] = raw_t_in_c
            predicted = self._lumped_step(self._t_lumped_raw_inlet, measured_l_s, raw_inlet)
            res["energy_balance_raw_inlet_c"] = (obs.t_out_c - predicted) if outlet_ok else 0.0
            self._t_lumped_raw_inlet = predicted + (c.observer_gain * res["energy_balance_raw_inlet_c"])
            res["flow_l_s"] = obs.flow_l_s - delivered if math.isfinite(obs.flow_l_s) else 0.0
            self.delivered_l_s = delivered
            if math.isfinite(obs.t_in_c) and math.isfinite(self._t_in_prev):
                res["inlet_rate_c"] = obs.t_in_c - self._t_in_prev
        if math.isfinite(obs.t_in_c):
            self._t_in_prev = obs.t_in_c
        self._inputs_prev = self.inputs.values(signals, q_cmd)
        return res


def replay_residuals(generator: ResidualGenerator, time_s: np.ndarray, readings: dict[str, np.ndarray],
                     flow_total_cmd_l_s: np.ndarray) -> dict[str, np.ndarray]:
    """The residuals of a logged run, sample by sample, as :meth:`ResidualGenerator.step` gives
    them on the raw readings (no supervisor's corrections).

    Parameters
    ----------
    generator : ResidualGenerator
        A fresh generator (it keeps the run's state).
    time_s : (K,)
        Sample times [s of day].
    readings : dict
        Each name of :data:`workbench.signals.SIGNALS` → (K,) the readings.
    flow_total_cmd_l_s : (K,)
        Total flow commanded at each sample [l/s]; sample k's residuals take the command of
        k−1 (at k = 0 the flow read, or 5 l/s without one).

    Returns
    -------
    dict
        Each of :data:`RESIDUALS` and :data:`EXTRA_RESIDUALS` → (K,).
    """
    k_total = len(time_s)
    out = {name: np.empty(k_total) for name in (*RESIDUALS, *EXTRA_RESIDUALS)}
    columns = {name: np.asarray(readings[name], dtype=float) for name in SIGNALS}
    cmd = np.asarray(flow_total_cmd_l_s, dtype=float)
    for k in range(k_total):
        obs = Observation(float(time_s[k]), **{name: float(columns[name][k]) for name in SIGNALS})
        if k > 0 and math.isfinite(cmd[k - 1]):
            prev = float(cmd[k - 1])
        else:
            prev = obs.flow_l_s if math.isfinite(obs.flow_l_s) else 5.0
        res = generator.step(obs, prev, outlet_valid=math.isfinite(obs.t_out_c))
        for name, value in res.items():
            out[name][k] = value
    return out
