"""Offline training by backprop-through-time on the free-run simulation error.

Multiple shooting: the data are cut into windows of ``window`` samples; each window gets
its own initial hyperstate, a free parameter optimised together with the weights, and the
model runs free over the whole window. The loss is the mean squared free-run output error
(scaled units). Adam, then optionally an L-BFGS polish; the stability projection
(:mod:`workbench.model.stability`) after every optimiser step; early stopping on the
validation free-run RMSE (:func:`workbench.model.evaluate.evaluate`), restoring the best
weights. Seeded and reproducible on the CPU.

Optional level augmentation (``TrainConfig.level_shifts_c``): copies of every training
window with the outputs and the level inputs (e.g. the inlet temperature) shifted by a
common δ [°C]. A loop's temperature rise does not depend on the temperature level once the
inputs carry the level's physics (the rise term's c_p(T_in)); the copies teach the model
that, so it extrapolates to days colder than those it was trained on instead of bending its
tanh branch to the training days' level.

Optional linear warm-up (``TrainConfig.linear_warmup``): Adam steps that fit only the
model's linear part (W_A, W_B, W_C and the windows' initial states, with W_D held at 0 so
the tanh branch is off) before the full model is trained from there, at
``TrainConfig.nonlinear_lr``. Nonlinear state-space identification is initialised from the
best linear approximation in the same way (Paduart et al., "Identification of nonlinear
systems using polynomial nonlinear state space models", Automatica 46, 2010); the full
phase then only adds what the linear model misses, and its early stopping starts from the
linear model, which it keeps if the full phase never validates better.

Examples
--------
>>> import numpy as np
>>> from workbench.model.data import Segment
>>> from workbench.model.nssnn import NSSNNConfig
>>> k = 120
>>> u = np.sin(np.arange(k) / 10.0)[:, None]
>>> seg = Segment("sine", 15.0 * np.arange(k), u, 200.0 + 10.0 * u)
>>> result = train([seg], NSSNNConfig(n_inputs=1), TrainConfig(iterations=20, window=60, stride=30))
>>> result.best_val_rmse < 10.0
True
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Sequence

import numpy as np
import torch

from workbench.errors import ConfigError, DataError, DivergenceError
from workbench.model.data import Segment, windows
from workbench.model.evaluate import evaluate, initial_state_guess
from workbench.model.nssnn import NSSNN, NSSNNConfig, unflatten
from workbench.model.stability import Bound, project
from workbench.parallel import torch_threads
from workbench.progress import ProgressCallback, report
from workbench.validation import require_int, require_range

__all__ = ["TrainConfig", "TrainResult", "fit_scaling", "level_augmented", "train"]


@dataclass(frozen=True)
class TrainConfig:
    """Training settings.

    Attributes
    ----------
    window : int
        Samples per multiple-shooting window.
    stride : int
        Samples between window starts.
    iterations : int
        Adam steps (full batch over all windows), at most.
    lr : float
        Adam learning rate.
    lbfgs_iterations : int
        L-BFGS polish steps after Adam (0 = none).
    eval_every : int
        Validation every this many Adam steps.
    patience : int
        Stop after this many validations without improvement.
    bound : {'paper', 'strict'}
        Stability bound enforced by projection.
    margin : float
        Projection target 1 − margin.
    seed : int
    level_shifts_c : tuple of float
        Level augmentation: for each δ [°C], a copy of every training window with the
        outputs and the ``level_inputs`` shifted by δ (empty = none; see the module's notes).
    level_inputs : tuple of int
        Indices of the inputs shifted with the outputs (temperatures, e.g. the inlet's).
    linear_warmup : int
        Adam steps at ``lr`` fitting the linear part only (W_D held at 0) before the full
        training (0 = none; see the module's notes).
    nonlinear_lr : float or None
        Adam learning rate of the full training after a linear warm-up (None = ``lr``).
    """

    window: int = 120
    stride: int = 30
    iterations: int = 600
    lr: float = 0.01
    lbfgs_iterations: int = 0
    eval_every: int = 20
    patience: int = 8
    bound: Bound = "paper"
    margin: float = 0.01
    seed: int = 0
    level_shifts_c: tuple[float, ...] = ()
    level_inputs: tuple[int, ...] = ()
    linear_warmup: int = 0
    nonlinear_lr: float | None = None

    def __post_init__(self) -> None:
        for name in ("window", "stride", "iterations", "eval_every", "patience"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ConfigError(f"TrainConfig.{name} must be a positive integer, got {v!r}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ConfigError(f"TrainConfig.lr must be positive, got {self.lr!r}")
        require_int(self, "lbfgs_iterations", "seed", minimum=0)
        require_range(self, "margin", 0.0, 1.0, low_open=True, high_open=True)
        if not isinstance(self.linear_warmup, int) or self.linear_warmup < 0:
            raise ConfigError(f"TrainConfig.linear_warmup must be an integer >= 0, got {self.linear_warmup!r}")
        if self.nonlinear_lr is not None and not (
                isinstance(self.nonlinear_lr, (int, float)) and math.isfinite(self.nonlinear_lr) and self.nonlinear_lr > 0):
            raise ConfigError(f"TrainConfig.nonlinear_lr must be positive or None, got {self.nonlinear_lr!r}")
        if self.nonlinear_lr is not None and self.linear_warmup == 0:
            raise ConfigError("TrainConfig.nonlinear_lr needs linear_warmup > 0: it is the learning rate after the warm-up")
        if self.bound not in ("paper", "strict"):
            raise ConfigError(f"TrainConfig.bound must be 'paper' or 'strict', got {self.bound!r}")
        shifts, levels = tuple(self.level_shifts_c), tuple(self.level_inputs)
        if not all(isinstance(d, (int, float)) and math.isfinite(d) for d in shifts):
            raise ConfigError(f"TrainConfig.level_shifts_c must be finite numbers [°C], got {self.level_shifts_c!r}")
        if not all(isinstance(i, int) and i >= 0 for i in levels):
            raise ConfigError(f"TrainConfig.level_inputs must be input indices (integers >= 0), got {self.level_inputs!r}")
        if shifts and not levels:
            raise ConfigError("TrainConfig.level_shifts_c needs level_inputs: the inputs that are temperatures "
                             "(e.g. the inlet's), shifted with the outputs")
        object.__setattr__(self, "level_shifts_c", tuple(float(d) for d in shifts))
        object.__setattr__(self, "level_inputs", levels)


@dataclass
class TrainResult:
    """The trained model and its learning curves.

    Attributes
    ----------
    model : NSSNN, with the best validation weights.
    history : list of dict(iteration, train_loss, val_free_run_rmse); iteration 0 is the
        model after the linear warm-up, when there is one.
    best_val_rmse : float, output unit.
    best_iteration : int
    wall_time_s : float
    config : TrainConfig
    """

    model: NSSNN
    history: list[dict[str, float]] = field(default_factory=list)
    best_val_rmse: float = float("inf")
    best_iteration: int = 0
    wall_time_s: float = 0.0
    config: TrainConfig | None = None

    def to_dict(self) -> dict:
        """The training summary as plain data (for the checkpoint)."""
        return {"history": self.history, "best_val_rmse": self.best_val_rmse, "best_iteration": self.best_iteration,
                "wall_time_s": self.wall_time_s, "config": asdict(self.config) if self.config else None}


def fit_scaling(model: NSSNN, segments: Sequence[Segment]) -> None:
    """Set the model's scaling to the mean and standard deviation of the training data.

    For a volume-step model (``NSSNNConfig.volume_input`` j) also the reference flow F_ref,
    the training data's largest flow: the model's config gets ``volume_scale`` =
    (μ_j/F_ref, σ_j/F_ref), so that its step fraction is F/F_ref.
    """
    u = np.concatenate([s.inputs for s in segments])
    y = np.concatenate([s.outputs for s in segments])
    u_std = np.where(u.std(0) > 1e-12, u.std(0), 1.0)
    y_std = np.where(y.std(0) > 1e-12, y.std(0), 1.0)
    j = model.config.volume_input
    if j is not None:
        flow_ref = float(u[:, j].max())
        if not flow_ref > 0:
            raise DataError(f"volume input {j}: the training data's largest flow must be positive, got {flow_ref}")
    model.set_scaling(torch.tensor(u.mean(0)), torch.tensor(u_std), torch.tensor(y.mean(0)), torch.tensor(y_std))
    if j is not None:
        model.config = replace(model.config, volume_scale=(float(u[:, j].mean()) / flow_ref, float(u_std[j]) / flow_ref))


def level_augmented(u: np.ndarray, y: np.ndarray, shifts_c: Sequence[float],
                    level_inputs: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """The windows ``u`` (N, T, Nu) and ``y`` (N, T, Ny) followed by one copy per shift δ
    [°C] with ``y`` and the inputs ``level_inputs`` shifted by δ (the others unchanged)."""
    n_inputs = u.shape[-1]
    bad = [i for i in level_inputs if not 0 <= i < n_inputs]
    if bad:
        raise ConfigError(f"TrainConfig.level_inputs {bad} out of range for {n_inputs} inputs")
    us, ys = [u], [y]
    for d in shifts_c:
        shifted = u.copy()
        shifted[..., list(level_inputs)] += d
        us.append(shifted)
        ys.append(y + d)
    return np.concatenate(us), np.concatenate(ys)


def _adam_step(opt: torch.optim.Optimizer, loss_fn, model: NSSNN, config: TrainConfig, iteration: int) -> torch.Tensor:
    """One optimiser step on the loss, then the stability projection; returns the loss."""
    opt.zero_grad()
    loss = loss_fn()
    if not torch.isfinite(loss):
        raise DivergenceError(f"training loss became {loss.item()} at iteration {iteration}")
    loss.backward()
    opt.step()
    project(model, config.bound, config.margin)
    return loss


def _fit_linear_part(model: NSSNN, x0: torch.Tensor, loss_fn, config: TrainConfig,
                     progress: ProgressCallback | None, total: int) -> None:
    """``config.linear_warmup`` Adam steps on W_A, W_B, W_C and ``x0`` with W_D held at 0."""
    with torch.no_grad():
        model.weights()["W_D"].zero_()
        keep = torch.ones_like(model.theta)
        unflatten(keep, model.config)["W_D"].zero_()  # a view of keep, as weights() is of θ
    hook = model.theta.register_hook(lambda grad: grad * keep)
    opt = torch.optim.Adam([model.theta, x0], lr=config.lr)
    try:
        for it in range(1, config.linear_warmup + 1):
            _adam_step(opt, loss_fn, model, config, it)
            report(progress, it, total)
    finally:
        hook.remove()


def _polish_lbfgs(model: NSSNN, x0: torch.Tensor, loss_fn, config: TrainConfig, val: Sequence[Segment],
                  result: "TrainResult", best_state: dict) -> None:
    """L-BFGS iterations from the best Adam state, kept only if they validate better."""
    lbfgs = torch.optim.LBFGS([model.theta, x0], lr=0.5, max_iter=config.lbfgs_iterations, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        lbfgs.zero_grad()
        value = loss_fn()
        value.backward()
        return value

    lbfgs.step(closure)
    project(model, config.bound, config.margin)
    rmse = evaluate(model, val)["free_run_rmse"]
    result.history.append({"iteration": config.iterations + 1, "train_loss": float(loss_fn().item()),
                           "val_free_run_rmse": rmse})
    if rmse < result.best_val_rmse:
        result.best_val_rmse, result.best_iteration = rmse, config.iterations + 1
    else:
        model.load_state_dict(best_state)


def train(
    segments: Sequence[Segment],
    model_config: NSSNNConfig,
    config: TrainConfig | None = None,
    val_segments: Sequence[Segment] | None = None,
    progress: ProgressCallback | None = None,
    model: NSSNN | None = None,
) -> TrainResult:
    """Train an NSSNN on ``segments`` (validation on ``val_segments``, else on ``segments``).

    ``progress(done, total)`` is called after each Adam iteration (warm-up included); training
    may stop early, before ``done`` reaches ``total``.

    A given ``model`` is trained further (its scaling kept); otherwise a new one is made with
    ``model_config`` and scaling fitted to the data. Runs on one torch thread (the
    recurrence is made of tiny operations, which a second thread only slows down).
    """
    with torch_threads(1):
        return _train(segments, model_config, config or TrainConfig(), val_segments, progress, model)


def _train(segments: Sequence[Segment], model_config: NSSNNConfig, config: TrainConfig,
           val_segments: Sequence[Segment] | None, progress: ProgressCallback | None,
           model: NSSNN | None) -> TrainResult:
    torch.manual_seed(config.seed)
    started = time.perf_counter()
    if model is None:
        model = NSSNN(model_config, dtype=torch.float64, seed=config.seed)
        fit_scaling(model, segments)
    project(model, config.bound, config.margin)
    val = list(val_segments) if val_segments else list(segments)
    longest = max(len(s) for s in segments)
    if config.window > longest:
        raise ConfigError(f"TrainConfig.window of {config.window} samples is longer than the data (the longest "
                          f"segment has {longest} samples)")
    window = min(config.window, min(len(s) for s in segments))
    u_np, y_np = windows(segments, window, config.stride)
    if config.level_shifts_c:
        u_np, y_np = level_augmented(u_np, y_np, config.level_shifts_c, config.level_inputs)
    dtype = model.theta.dtype
    u = model.scale_u(torch.as_tensor(u_np, dtype=dtype))
    y = model.scale_y(torch.as_tensor(y_np, dtype=dtype))
    with torch.no_grad():
        x0 = torch.nn.Parameter(initial_state_guess(model, y[:, 0]))

    def loss_fn() -> torch.Tensor:
        return ((model(x0, u) - y) ** 2).mean()

    result = TrainResult(model=model, config=config)
    total_iterations = config.linear_warmup + config.iterations
    best_state = copy.deepcopy(model.state_dict())
    lr = config.lr
    if config.linear_warmup > 0:
        _fit_linear_part(model, x0, loss_fn, config, progress, total_iterations)
        lr = config.nonlinear_lr or config.lr
        with torch.no_grad():
            loss = loss_fn()
        result.best_val_rmse = evaluate(model, val)["free_run_rmse"]
        result.history.append({"iteration": 0, "train_loss": float(loss.item()), "val_free_run_rmse": result.best_val_rmse})
        best_state = copy.deepcopy(model.state_dict())
    opt = torch.optim.Adam([model.theta, x0], lr=lr)
    stale = 0
    for it in range(1, config.iterations + 1):
        loss = _adam_step(opt, loss_fn, model, config, it)
        report(progress, config.linear_warmup + it, total_iterations)
        if it % config.eval_every == 0 or it == config.iterations:
            rmse = evaluate(model, val)["free_run_rmse"]
            result.history.append({"iteration": it, "train_loss": float(loss.item()), "val_free_run_rmse": rmse})
            if rmse < result.best_val_rmse:
                result.best_val_rmse, result.best_iteration = rmse, it
                best_state = copy.deepcopy(model.state_dict())
                stale = 0
            else:
                stale += 1
                if stale >= config.patience:
                    break
    model.load_state_dict(best_state)
    if config.lbfgs_iterations > 0:
        _polish_lbfgs(model, x0, loss_fn, config, val, result, best_state)
    result.wall_time_s = time.perf_counter() - started
    return result
