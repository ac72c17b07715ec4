"""The paper's adaptive neural MPC as a loop component: estimate, linearise, optimise.

Each sample: the dual UKF filters the outlet reading with the inputs of the last sample
(adapting the weights unless frozen or disabled); the adapted model is linearised at the
filtered state, the current flow and the measured disturbances; the offset compensator
(optional) shifts the reference; the constrained MPC returns the flow. Controllers of the
registry: ``nmpc-fixed`` (offline model, no adaptation), ``nmpc`` (adaptation, paper 5.1),
``nmpc-oc`` (adaptation + offset compensation, paper 5.2).

Examples
--------
>>> from workbench.model.checkpoint import load_checkpoint
>>> from workbench.resources import DEFAULT_CONTROL_MODEL, shipped_checkpoint
>>> from workbench.loop import Observation
>>> ctrl = NeuralMPC(load_checkpoint(shipped_checkpoint(DEFAULT_CONTROL_MODEL)))
>>> obs = Observation(43200.0, t_out_c=250.0, t_in_c=180.0, irradiance_w_m2=900.0, t_amb_c=28.0, flow_l_s=6.0)
>>> 0.2 <= ctrl.step(obs, 255.0).flow_per_loop_l_s <= 1.2
True
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from workbench.control.linearize import LinearModel, linearize
from workbench.control.mpc import MPC, MPCConfig, prediction_matrices
from workbench.control.offset import OffsetCompensator, OffsetConfig
from workbench.errors import ConfigError, DataError
from workbench.estimation.dual_ukf import DualUKF, DualUKFConfig
from workbench.loop import ControlAction, Observation, Reference, reference_ahead, reference_now
from workbench.model.checkpoint import Checkpoint, load_checkpoint
from workbench.model.features import InputMap
from workbench.physics.field import N_LOOPS
from workbench.signals import HeldReadings

__all__ = ["FLOW_SIGNAL", "MEASURED_SIGNALS", "NeuralMPCConfig", "NeuralMPC"]

#: The manipulated signal (flow per loop [l/s]) and the measured signals the controller can
#: give the model; checkpoint inputs are these names or expressions of them.
FLOW_SIGNAL = "flow_cmd_l_s"
MEASURED_SIGNALS = ("irradiance_w_m2", "t_in_c", "t_amb_c")


@dataclass(frozen=True)
class NeuralMPCConfig:
    """Attributes
    ----------
    adapt : bool
        Run the weight filter (online adaptation).
    offset : bool
        Use the offset compensator.
    mpc : MPCConfig
    filter : DualUKFConfig
    offset_config : OffsetConfig
    reset_keep : float
        Share [-] of the adapted weights' change from the offline weights that a model reset
        keeps, in [0, 1): when adaptation has turned the model's flow gain non-physical, the
        weights restart from θ_offline + reset_keep·(θ − θ_offline). 0 restarts from the
        offline weights and forgets all the adaptation has learnt (of a drifted plant, say);
        the default 0.5 halves the change, and a sample that is still non-physical after
        the next update halves it again (docs/control.md has the measurements).
    """

    adapt: bool = True
    offset: bool = False
    mpc: MPCConfig = MPCConfig()
    filter: DualUKFConfig = DualUKFConfig()
    offset_config: OffsetConfig = OffsetConfig()
    reset_keep: float = 0.5

    def __post_init__(self) -> None:
        keep = self.reset_keep
        if isinstance(keep, bool) or not isinstance(keep, (int, float)) or not 0.0 <= keep < 1.0:
            raise ConfigError(f"NeuralMPCConfig.reset_keep must be a number in [0, 1), got {keep!r}")


class NeuralMPC:
    """``step(observation, reference_c) -> ControlAction``.

    A missing outlet reading (NaN) is not an error: the filter predicts without it, and the
    MPC controls on that estimate (``predicts_without_outlet``).

    Parameters
    ----------
    checkpoint : Checkpoint
        The offline-trained model to start from (copied; the checkpoint is not changed).
    config : NeuralMPCConfig
    name : str
    """

    #: The supervisor may hand it a lost outlet reading as missing (see the class docstring).
    predicts_without_outlet = True

    def __init__(self, checkpoint: Checkpoint, config: NeuralMPCConfig | None = None, name: str = "nmpc") -> None:
        if not isinstance(checkpoint, Checkpoint):
            raise TypeError(f"NeuralMPC needs a Checkpoint (NeuralMPC.from_checkpoint loads a file), got {checkpoint!r}")
        ckpt = checkpoint
        self.inputs = InputMap(ckpt.inputs, FLOW_SIGNAL, MEASURED_SIGNALS)
        self.name = name
        self.config = config or NeuralMPCConfig()
        self.checkpoint = ckpt
        self.model = copy.deepcopy(ckpt.model)
        self.filter = DualUKF(self.model, self.config.filter)
        self._theta_offline = self.model.flat_weights().detach().clone()
        self.model_resets = 0
        if not self.config.adapt:
            self.filter.freeze()
        self.mpc = MPC(self.config.mpc)
        self.offset = OffsetCompensator(self.config.offset_config) if self.config.offset else None
        self._inputs_prev: np.ndarray | None = None
        self._u_prev = float("nan")
        self._held = HeldReadings("NeuralMPC")
        #: future set points the runner passes (MPCConfig.reference_preview): r(k+1..k+P)
        self.preview_samples = self.config.mpc.horizon_p if self.config.mpc.reference_preview else 0

    @classmethod
    def from_checkpoint(cls, path: str | Path, config: NeuralMPCConfig | None = None,
                        name: str = "nmpc") -> "NeuralMPC":
        """The controller on the model of a checkpoint file."""
        return cls(load_checkpoint(path), config, name)

    # Supervisor hooks -------------------------------------------------------------------------
    def freeze(self) -> None:
        """Stop adaptation (e.g. on a fault alarm)."""
        self.filter.freeze()

    def unfreeze(self) -> None:
        """Resume adaptation (if the controller adapts at all)."""
        if self.config.adapt:
            self.filter.unfreeze()

    def _signals(self, obs: Observation) -> dict[str, float]:
        """Measured signals the model needs, holding the last finite value of a missing one."""
        return {name: self._held.hold(name, getattr(obs, name)) for name in self.inputs.needed}

    def _linearize(self, signals: dict[str, float], u0: np.ndarray) -> LinearModel:
        return linearize(self.model, self.filter.xf.x, torch.as_tensor(u0),
                         flow_gradient=self.inputs.flow_gradient(signals, self._u_prev), flow=self._u_prev)

    def _predictions(self, lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
        """F and G of ŷ = F + G·U over the horizon, from the filtered state."""
        c = self.config.mpc
        return prediction_matrices(lin, self.filter.xf.x.numpy(), c.horizon_p, c.control_m)

    @staticmethod
    def _physical(G: np.ndarray) -> bool:
        """More flow must cool the outlet: the model's response over the horizon to a step
        of the flow (the last row of G, summed over the moves) is negative."""
        return bool(G[-1].sum() < 0)

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """u(k) [l/s per loop] for the readings of sample k and the set point r(k) [°C]."""
        r_now = reference_now(reference_c)
        y = observation.t_out_c
        c = self.config.mpc
        if self._inputs_prev is None:
            if not math.isfinite(y):
                raise DataError("NeuralMPC: the first outlet reading must be finite")
            self.filter.initialise(torch.tensor([y], dtype=torch.float64))
            flow = observation.flow_l_s / N_LOOPS if math.isfinite(observation.flow_l_s) else c.u_min_l_s
            self._u_prev = min(max(flow, c.u_min_l_s), c.u_max_l_s)
            est = None
        else:
            est = self.filter.step(torch.tensor([y], dtype=torch.float64), torch.as_tensor(self._inputs_prev))
        signals = self._signals(observation)
        u0 = self.inputs.values(signals, self._u_prev)
        lin = self._linearize(signals, u0)
        F, G = self._predictions(lin)
        if self.config.adapt and not self._physical(G):
            # adaptation has turned the model's flow gain non-physical (more flow, hotter
            # outlet): an MPC on it drives the field the wrong way. Restart the weights part of
            # the way back to the offline ones, keeping reset_keep of what was learnt.
            learnt = self.model.flat_weights().detach() - self._theta_offline
            self.filter.reset_weights(self._theta_offline + self.config.reset_keep * learnt)
            self.model_resets += 1
            lin = self._linearize(signals, u0)
            F, G = self._predictions(lin)
        shifted = self.offset.step(r_now, y, observation.t_in_c) if self.offset is not None else r_now
        target: float | np.ndarray = shifted
        if self.preview_samples:
            # the compensator's shift ε applies to the whole previewed schedule: r(k+i) + ε
            target = shifted + (reference_ahead(reference_c, c.horizon_p) - r_now)
        result = self.mpc.solve_affine(F, G, target, self._u_prev)
        self._u_prev = result.u
        self._inputs_prev = self.inputs.values(signals, result.u)
        info = {
            "mpc_ok": float(result.ok),
            "solve_ms": result.solve_time_s * 1e3,
            "solver_ms": result.solver_time_s * 1e3,
            "y_pred_next_c": float(result.y_pred[0]),
            "slack_c": result.slack_max,
            "reference_mpc_c": float(shifted),
            "offset_c": self.offset.offset_c if self.offset is not None else 0.0,
            "adapting": float(est.adapting) if est is not None else 0.0,
            "nis": float(est.nis) if est is not None else float("nan"),
            "y_filt_c": float(est.y_filt[0]) if est is not None else float(y),
            "model_resets": float(self.model_resets),
        }
        return ControlAction(result.u, info)
