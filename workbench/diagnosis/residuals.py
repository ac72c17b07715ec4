"""Residuals from analytical redundancy (DESIGN.md §6).

Each residual compares a measurement with what an independent model says it should be;
they react to different faults, so their pattern isolates them:

* ``innovation`` — outlet reading against the one-step prediction of the offline neural
  model (a frozen state filter, :class:`~workbench.estimation.dual_ukf.DualUKF`), divided by
  the predicted standard deviation √S: jumps with an outlet-sensor fault, reacts to inlet
  sensor faults (Tin is a model input) and, slowly, to parameter faults;
* ``energy_balance_c`` — outlet reading against a lumped energy-balance observer of the
  field (C dT/dt = η0S·I − Hl(T̄ − Ta) − q·ρc·(T − Tin), literature coefficients) [°C];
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

``step`` takes the observation of sample k and the total flow commanded at k−1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch

from workbench.control.base import Observation
from workbench.estimation.dual_ukf import DualUKF, DualUKFConfig
from workbench.model.checkpoint import load_checkpoint
from workbench.model.features import InputMap
from workbench.plant import oil
from workbench.plant.actuators import Pump, PumpConfig

RESIDUALS = ("innovation", "energy_balance_c", "flow_l_s", "inlet_rate_c")
#: Model of the innovation residual, whatever the controller's model. The shipped fault sets'
#: residuals, and so the classifiers trained on them, come from it: another one needs the
#: fault sets regenerated and the classifiers retrained.
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[2] / "checkpoints" / "acurex-physics.pt"
MEASURED = ("irradiance_w_m2", "t_in_c", "t_amb_c")


@dataclass(frozen=True)
class ResidualConfig:
    """Attributes
    ----------
    optical_area_m2, loss_w_k, capacity_j_k : float
        Lumped field model: η0·S [m²], Hl [W/K], heat capacity [J/K] (DESIGN.md §2: 1322 m²,
        1.05 kW/K, 2267 kJ/K).
    observer_gain : float
        Correction of the lumped observer per sample [-]: small, so that slow mismatch is
        followed and sudden faults stand out.
    sample_time_s : float
    r_output : float
        Measurement-noise variance of the frozen state filter [°C²].
    """

    optical_area_m2: float = 1322.0
    loss_w_k: float = 1050.0
    capacity_j_k: float = 2.267e6
    observer_gain: float = 0.1
    sample_time_s: float = 15.0
    r_output: float = 4.0


class ResidualGenerator:
    """``step(observation, flow_total_cmd_prev_l_s) -> dict`` of the residuals in :data:`RESIDUALS`."""

    def __init__(self, checkpoint: str | Path | None = None, config: ResidualConfig | None = None,
                 pump: PumpConfig | None = None) -> None:
        self.config = config or ResidualConfig()
        ckpt = load_checkpoint(checkpoint or DEFAULT_CHECKPOINT)
        self.inputs = InputMap(ckpt.inputs, "flow_cmd_l_s", MEASURED)
        # robust: a reading beyond the innovation gate is not used to correct the state (once)
        self.filter = DualUKF(ckpt.model, DualUKFConfig(r_output=self.config.r_output, reject_gated=True))
        self.filter.freeze()
        self.pump_config = pump or PumpConfig()
        self._pump: Pump | None = None
        self._inputs_prev = None
        self._t_lumped = float("nan")
        self._t_lumped_cmd = float("nan")
        self._t_lumped_raw = float("nan")
        self._t_in_prev = float("nan")
        self._last: dict[str, float] = {}
        self.y_pred_c = float("nan")  # ŷ(k|k−1)
        self.y_filt_c = float("nan")  # ŷ(k|k)
        self.y_prev_c = float("nan")  # ŷ(k−1|k−1)
        self.sigma_c = float("nan")
        self.delivered_l_s = float("nan")  # total flow the pump model says the last command delivered

    def _held(self, obs: Observation) -> dict[str, float]:
        out = {}
        for name in MEASURED:
            v = getattr(obs, name)
            if math.isfinite(v):
                self._last[name] = v
            out[name] = self._last.get(name, float("nan"))
        return out

    def _lumped_step(self, t_c: float, flow_total_l_s: float, signals: dict[str, float]) -> float:
        """One sample of C dT/dt = η0S·I − Hl(T̄ − Ta) − q·ρc·(T − Tin) from T = ``t_c`` [°C]."""
        c = self.config
        q_m3 = flow_total_l_s / 1000.0
        t_in, t_amb, irr = signals["t_in_c"], signals["t_amb_c"], signals["irradiance_w_m2"]
        power = (c.optical_area_m2 * max(irr, 0.0) - c.loss_w_k * (0.5 * (t_c + t_in) - t_amb)
                 - q_m3 * float(oil.volumetric_heat_capacity_j_m3_k(0.5 * (t_c + t_in))) * (t_c - t_in))
        return t_c + c.sample_time_s * power / c.capacity_j_k

    def step(self, obs: Observation, flow_total_cmd_prev_l_s: float, outlet_valid: bool = True,
             raw_t_out_c: float | None = None) -> dict[str, float]:
        """Residuals of sample k. ``outlet_valid=False`` runs the model without the outlet reading
        (when the supervisor knows it is faulty); the prediction is then the model's own.
        ``raw_t_out_c`` is the outlet reading before any correction (default: ``obs.t_out_c``)."""
        c = self.config
        signals = self._held(obs)
        y = obs.t_out_c if outlet_valid else float("nan")
        q_cmd = flow_total_cmd_prev_l_s / 10.0
        raw = obs.t_out_c if raw_t_out_c is None else raw_t_out_c
        res = {name: 0.0 for name in (*RESIDUALS, "energy_balance_cmd_c", "energy_balance_raw_c")}
        if self._inputs_prev is None:
            if not math.isfinite(obs.t_out_c):
                raise ValueError("ResidualGenerator: the first outlet reading must be finite")
            self.filter.initialise(torch.tensor([obs.t_out_c]))
            self._pump = Pump(self.pump_config, initial_l_s=min(max(obs.flow_l_s, self.pump_config.min_total_l_s),
                                                                 self.pump_config.max_total_l_s)
                              if math.isfinite(obs.flow_l_s) else None)
            self._t_lumped = self._t_lumped_cmd = obs.t_out_c
            self._t_lumped_raw = raw if math.isfinite(raw) else obs.t_out_c
            self.delivered_l_s = obs.flow_l_s
            self.y_pred_c = self.y_filt_c = self.y_prev_c = obs.t_out_c
        else:
            self.y_prev_c = self.y_filt_c
            est = self.filter.step(torch.tensor([y]), torch.as_tensor(self._inputs_prev))
            # an outlier is rejected once; a second one in a row is a real change to follow
            self.filter.xf.reject_gated = not (est.gated and not est.skipped and self.filter.xf.reject_gated)
            self.y_pred_c = float(est.y_pred[0])
            self.y_filt_c = float(est.y_filt[0])
            self.sigma_c = float(torch.sqrt(self.filter.xf.S[0, 0]) * self.filter.model.y_std[0]) if not est.skipped else self.sigma_c
            res["innovation"] = float(est.innovation[0] / self.sigma_c) if not est.skipped else 0.0
            delivered = self._pump.step(flow_total_cmd_prev_l_s, c.sample_time_s).flow_total_l_s if self._pump else q_cmd * 10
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
            res["flow_l_s"] = obs.flow_l_s - delivered if math.isfinite(obs.flow_l_s) else 0.0
            self.delivered_l_s = delivered
            if math.isfinite(obs.t_in_c) and math.isfinite(self._t_in_prev):
                res["inlet_rate_c"] = obs.t_in_c - self._t_in_prev
        if math.isfinite(obs.t_in_c):
            self._t_in_prev = obs.t_in_c
        self._inputs_prev = self.inputs.values(signals, q_cmd)
        return res
