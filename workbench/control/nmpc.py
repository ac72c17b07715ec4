"""The paper's adaptive neural MPC as a loop component: estimate, linearise, optimise.

Each sample: the dual UKF filters the outlet reading with the inputs of the last sample
(adapting the weights, or the optical factor, unless frozen or disabled); the adapted
model is linearised at the filtered state, the current flow and the measured
disturbances; the offset compensator (optional) shifts the reference; the constrained MPC
returns the flow. Controllers of the registry: ``nmpc-fixed`` (offline model, no
adaptation), ``nmpc`` (adaptation, paper 5.1; by default of the field's optical factor, not
the weights), ``nmpc-oc`` (adaptation of the weights + offset compensation, paper 5.2),
``nmpc-fixed-oc`` (offset compensation without adaptation). The controllers of a
campaign's batched plant step together (:meth:`NeuralMPC.step_batch`: one batched filter
sample, linearisation and closed-form MPC solve for all of them).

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
from typing import NamedTuple, Sequence

import numpy as np
import torch

from workbench.control.inlet_transient import InletTransient
from workbench.control.linearize import LinearModel, linearize, linearize_many
from workbench.control.mpc import MPC, MPCConfig, MPCResult, prediction_matrices, prediction_matrices_many
from workbench.control.offset import OffsetCompensator, OffsetConfig
from workbench.errors import ConfigError, DataError
from workbench.estimation.dual_ukf import DualEstimate, DualUKF, DualUKFConfig
from workbench.estimation.dual_ukf_batch import step_many
from workbench.loop import ControlAction, Observation, Reference, reference_ahead, reference_now
from workbench.model.checkpoint import Checkpoint, load_checkpoint
from workbench.model.features import InputMap, inputs_proportional_to
from workbench.physics.field import N_LOOPS
from workbench.signals import HeldReadings
from workbench.validation import require_int, require_positive

__all__ = ["FLOW_SIGNAL", "MEASURED_SIGNALS", "NeuralMPCConfig", "NeuralMPC"]

#: The manipulated signal (flow per loop [l/s]) and the measured signals the controller can
#: give the model; checkpoint inputs are these names or expressions of them.
FLOW_SIGNAL = "flow_cmd_l_s"
MEASURED_SIGNALS = ("irradiance_w_m2", "t_in_c", "t_amb_c")
#: The measured signal whose inputs the optical factor η multiplies (``adapted = "optics"``).
IRRADIANCE_SIGNAL = "irradiance_w_m2"


class _LinearPrediction(NamedTuple):
    """One sample's operating point (measured signals, model inputs u0), the affine model
    there and the predictions ŷ = F + G·U over the horizon."""

    signals: dict[str, float]
    u0: np.ndarray
    lin: LinearModel
    F: np.ndarray
    G: np.ndarray


class _Problem(NamedTuple):
    """One sample's MPC problem: the measured signals, the predictions ŷ = F + G·U, the
    target over the horizon, the shifted set point [°C] and the outlet reading [°C]."""

    signals: dict[str, float]
    F: np.ndarray
    G: np.ndarray
    target: float | np.ndarray
    shifted_c: float
    y_c: float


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
    optics_hold_window_samples : int
        With ``filter.adapted = "optics"``, the optical factor η holds while the inlet
        readings of the last ``optics_hold_window_samples`` span more than
        ``optics_hold_range_c`` (:class:`~workbench.control.inlet_transient.InletTransient`):
        the outlet's error then is the disturbance passing through the loops, which η,
        adapting a hundred times faster than the weights, would otherwise learn. 40 samples
        (10 min at Ts = 15 s) cover the oil's passage through a loop after the inlet settles;
        the compensator's 5 min do not (docs/control.md).
    optics_hold_range_c : float
        The inlet span [°C] of that test.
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
    optics_hold_window_samples: int = 40
    optics_hold_range_c: float = 3.0
    reset_keep: float = 0.5

    def __post_init__(self) -> None:
        require_int(self, "optics_hold_window_samples")
        require_positive(self, "optics_hold_range_c")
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
        sun = inputs_proportional_to(ckpt.inputs, IRRADIANCE_SIGNAL) if self.config.filter.adapted == "optics" else ()
        self.filter = DualUKF(self.model, self.config.filter, sun_inputs=sun)
        c = self.config
        self._inlet = InletTransient(c.optics_hold_window_samples, c.optics_hold_range_c) if sun else None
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
        """The affine model at the filtered state and the inputs u0 (physical, times the
        filter's input gains g(η̂), as the filter feeds them to the model)."""
        gains = self.filter.input_gains.numpy()
        return linearize(self.model, self.filter.xf.x, torch.as_tensor(u0 * gains),
                         flow_gradient=self.inputs.flow_gradient(signals, self._u_prev) * gains, flow=self._u_prev)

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
        r_now = reference_now(reference_c)  # a bad set point is refused before the filter moves
        pending = self._begin(observation)
        estimate = self.filter.step(*pending) if pending is not None else None
        return self._decide(observation, reference_c, r_now, estimate)

    @classmethod
    def step_batch(cls, controllers: Sequence["NeuralMPC"], observations: Sequence[Observation],
                   references: Sequence[Reference]) -> list[ControlAction]:
        """:meth:`step` of several controllers (one per field of a batched plant): per group
        of controllers on one checkpoint (its model inputs too) with one filter configuration
        and one horizon, the dual filters step together
        (:func:`~workbench.estimation.dual_ukf_batch.step_many`) and the models are
        linearised and predicted together (:func:`linearize_many`,
        :func:`prediction_matrices_many`); the MPCs of one horizon then solve together
        (:meth:`MPC.solve_affine_many`: in closed form at once, each its own solve where a
        bound binds). The actions are those each controller's own ``step`` returns, to
        rounding (about 1e-12 relative: the batched products sum in another order); a group
        of one steps alone."""
        r_now = [reference_now(ref) for ref in references]  # refused before any filter moves
        pending = [ctrl._begin(obs) for ctrl, obs in zip(controllers, observations)]
        estimates: list[DualEstimate | None] = [None] * len(controllers)
        linear: list[_LinearPrediction | None] = [None] * len(controllers)
        groups: dict[tuple, list[int]] = {}
        for i, (ctrl, p) in enumerate(zip(controllers, pending)):
            if p is not None:
                groups.setdefault((ctrl.filter.batch_key, tuple(ctrl.inputs.specs), ctrl.inputs.flow,
                                   ctrl.config.mpc.horizon_p, ctrl.config.mpc.control_m), []).append(i)
        for members in groups.values():
            if len(members) == 1:  # one filter: its own step (faster than a batch of one, same numbers)
                (i,) = members
                estimates[i] = controllers[i].filter.step(*pending[i])
                continue
            group = [controllers[i] for i in members]
            ys = torch.stack([pending[i][0] for i in members])
            us = torch.stack([pending[i][1] for i in members])
            for i, est in zip(members, step_many([ctrl.filter for ctrl in group], ys, us)):
                estimates[i] = est
            for i, lp in zip(members, cls._linear_predictions(group, [observations[i] for i in members])):
                linear[i] = lp
        problems = [ctrl._problem(obs, ref, r, lp)
                    for ctrl, obs, ref, r, lp in zip(controllers, observations, references, r_now, linear)]
        results: list[MPCResult | None] = [None] * len(controllers)
        shapes: dict[tuple, list[int]] = {}
        for i, problem in enumerate(problems):
            shapes.setdefault(problem.G.shape, []).append(i)
        for members in shapes.values():  # the MPCs of one horizon and move count solve together
            solved = MPC.solve_affine_many([controllers[i].mpc for i in members],
                                           np.stack([problems[i].F for i in members]),
                                           np.stack([problems[i].G for i in members]),
                                           [problems[i].target for i in members],
                                           [controllers[i]._u_prev for i in members])
            for i, result in zip(members, solved):
                results[i] = result
        return [ctrl._act(problem, result, est) for ctrl, problem, result, est in zip(controllers, problems, results, estimates)]

    @staticmethod
    def _linear_predictions(controllers: list["NeuralMPC"], observations: list[Observation]) -> list[_LinearPrediction]:
        """:meth:`_linear_prediction` of controllers of one checkpoint, filter settings and
        horizons, linearised and predicted together (:func:`linearize_many`,
        :func:`prediction_matrices_many`)."""
        signals = [ctrl._signals(obs) for ctrl, obs in zip(controllers, observations)]
        flow = np.array([ctrl._u_prev for ctrl in controllers])
        inputs = controllers[0].inputs  # one checkpoint: one set of model inputs
        columns = {name: np.array([s[name] for s in signals]) for name in inputs.needed}
        u0 = inputs.values_array(columns, flow)
        grad = inputs.flow_gradient_array(columns, flow)
        gains = torch.stack([ctrl.filter.input_gains for ctrl in controllers]).numpy()
        x0 = torch.stack([ctrl.filter.xf.x for ctrl in controllers])
        lins = linearize_many([ctrl.model for ctrl in controllers], x0, u0 * gains, grad * gains, flow)
        c = controllers[0].config.mpc
        F, G = prediction_matrices_many(lins, x0.numpy(), c.horizon_p, c.control_m)
        return [_LinearPrediction(signals[i], u0[i], lins[i], F[i], G[i]) for i in range(len(controllers))]

    def _linear_prediction(self, observation: Observation) -> _LinearPrediction:
        """The sample's operating point, the affine model there and its predictions F, G."""
        signals = self._signals(observation)
        u0 = self.inputs.values(signals, self._u_prev)
        lin = self._linearize(signals, u0)
        F, G = self._predictions(lin)
        return _LinearPrediction(signals, u0, lin, F, G)

    def _begin(self, observation: Observation) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The first sample initialises the filter (None); after it, the measurement y(k) and
        the inputs u(k−1) the dual filter steps with."""
        y = observation.t_out_c
        if self._inlet is not None:  # η holds while the inlet is in transient
            self.filter.held = self._inlet.update(observation.t_in_c)
        if self._inputs_prev is not None:
            return torch.tensor([y], dtype=torch.float64), torch.as_tensor(self._inputs_prev)
        c = self.config.mpc
        if not math.isfinite(y):
            raise DataError("NeuralMPC: the first outlet reading must be finite")
        self.filter.initialise(torch.tensor([y], dtype=torch.float64))
        flow = observation.flow_l_s / N_LOOPS if math.isfinite(observation.flow_l_s) else c.u_min_l_s
        self._u_prev = min(max(flow, c.u_min_l_s), c.u_max_l_s)
        return None

    def _decide(self, observation: Observation, reference_c: Reference, r_now: float, est: DualEstimate | None,
                linear: _LinearPrediction | None = None) -> ControlAction:
        """The rest of :meth:`step` after the filter: linearise (unless ``linear`` holds this
        sample's, formed in a batch), check, shift, optimise; ``r_now`` is r(k) of ``reference_c``."""
        problem = self._problem(observation, reference_c, r_now, linear)
        return self._act(problem, self.mpc.solve_affine(problem.F, problem.G, problem.target, self._u_prev), est)

    def _problem(self, observation: Observation, reference_c: Reference, r_now: float,
                 linear: _LinearPrediction | None) -> _Problem:
        """The sample's MPC problem: the predictions (after a reset of a non-physical model),
        the shifted set point and the target over the horizon."""
        y = observation.t_out_c
        c = self.config.mpc
        signals, u0, lin, F, G = linear if linear is not None else self._linear_prediction(observation)
        if self.config.adapt and not self._physical(G):
            # adaptation has turned the model's flow gain non-physical (more flow, hotter
            # outlet): an MPC on it drives the field the wrong way. Restart the weights (or η)
            # part of the way back to the offline ones, keeping reset_keep of what was learnt.
            self.filter.reset_parameters(self.config.reset_keep)
            self.model_resets += 1
            lin = self._linearize(signals, u0)
            F, G = self._predictions(lin)
        shifted = self.offset.step(r_now, y, observation.t_in_c) if self.offset is not None else r_now
        target: float | np.ndarray = shifted
        if self.preview_samples:
            # the compensator's shift ε applies to the whole previewed schedule: r(k+i) + ε
            target = shifted + (reference_ahead(reference_c, c.horizon_p) - r_now)
        return _Problem(signals, F, G, target, float(shifted), y)

    def _act(self, problem: _Problem, result: MPCResult, est: DualEstimate | None) -> ControlAction:
        """The MPC's decision applied: the flow and the inputs the filter steps with next, and
        the sample's record."""
        self._u_prev = result.u
        self._inputs_prev = self.inputs.values(problem.signals, result.u)
        info = {
            "mpc_ok": float(result.ok),
            "mpc_closed_form": float(result.closed_form),
            "solve_ms": result.solve_time_s * 1e3,
            "solver_ms": result.solver_time_s * 1e3,
            "y_pred_next_c": float(result.y_pred[0]),
            "slack_c": result.slack_max,
            "reference_mpc_c": problem.shifted_c,
            "offset_c": self.offset.offset_c if self.offset is not None else 0.0,
            "adapting": float(est.adapting) if est is not None else 0.0,
            "nis": float(est.nis) if est is not None else float("nan"),
            "y_filt_c": float(est.y_filt[0]) if est is not None else float(problem.y_c),
            "model_resets": float(self.model_resets),
            "optics_factor": self.filter.optics_factor,
        }
        return ControlAction(result.u, info)
