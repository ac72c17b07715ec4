"""Neural state-space model of the paper (Cardoso et al., eq. 7).

    x(k+1) = W_D tanh(W_E x(k) [+ W_F u(k)]) + W_A x(k) + W_B u(k)
    y(k)   = W_C x(k)

in scaled units: u = (u_phys − u_mean)/u_std and y_phys = y·y_std + y_mean, with the scaling
stored in the model. The paper's configuration is one input (flow), two states, one output
(outlet temperature), hidden width equal to the state dimension and no input inside the
tanh: 16 weights. The generalisations (``n_hidden``, ``input_in_tanh``, ``volume_input``) are
off by default.

Volume step (``volume_input``, not in the paper): a field of collectors is a transport
process whose clock is the pumped volume, not time — at half the flow the oil needs twice
the samples to cross the loop. With ``volume_input = j`` (a flow F) the hyperstate advances
each sample by the fraction s(k) = clamp(F(k)/F_ref, 0, 1) of a nominal step,

    x(k+1) = x(k) + s(k) · (f(x(k), u(k)) − x(k)),     f the map of eq. (7),

so s is the sample's pumped volume over F_ref·Ts: a variable sample time proportional to
the volume. F_ref is the training data's largest flow (:func:`workbench.model.train.fit_scaling`
sets ``volume_scale`` from it and the input scaling). At s = 1 the step is eq. (7). For s in
[0, 1] it is a convex combination of x and f(x), so what the stability bounds
(:mod:`workbench.model.stability`) guarantee for f holds for it: a bounded free response,
and a contraction under the strict bound. The fixed points of f are those of the volume step.

The same map is available as a pure function ``f(x, u, θ)`` of a flat weight vector θ
(:func:`step_flat`), batched over leading dimensions of x, u and θ at once — what the
sigma points of the unscented Kalman filter need. The module stores θ itself (the weight
matrices are views of it) and its ``step`` *is* ``step_flat`` at θ, so the two agree bit
for bit; on a copy of θ in other memory the BLAS kernel may round differently (≤ 2 ulp).
Flat layout: W_A, W_B, W_C, W_D, W_E [, W_F], each row-major.

Examples
--------
>>> import torch
>>> config = NSSNNConfig(n_inputs=1)
>>> config.n_weights  # the paper's model: one input, two states, one output
16
>>> x = torch.zeros(2, dtype=torch.float64); u = torch.ones(1, dtype=torch.float64)
>>> step_flat(x, u, torch.zeros(16, dtype=torch.float64), config).tolist()  # all weights zero
[0.0, 0.0]
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from workbench.errors import ConfigError, DataError
from workbench.model.free_run import free_run

__all__ = ["NSSNNConfig", "unflatten", "weight_matrix", "volume_fraction", "step_flat", "output_flat", "NSSNN"]


@dataclass(frozen=True)
class NSSNNConfig:
    """Shape of the model.

    Attributes
    ----------
    n_inputs : int
        Nu, inputs (paper: 1, the flow).
    n_states : int
        Nn, hyperstate dimension (paper: 2).
    n_outputs : int
        Ny, outputs (paper: 1, the outlet temperature).
    n_hidden : int or None
        Width of the tanh layer; None = ``n_states`` (the paper).
    input_in_tanh : bool
        Add W_F u(k) inside the tanh (not in the paper): lets the model represent the
        bilinear flow × temperature physics.
    volume_input : int or None
        Index of the flow input whose pumped volume sets each sample's step (module
        docstring; not in the paper); None = eq. (7)'s fixed step.
    volume_scale : (float, float)
        (c0, c1): the step fraction s = clamp(c0 + c1·u_j, 0, 1) from the *scaled* volume
        input u_j; c0 = μ_j/F_ref and c1 = σ_j/F_ref give s = F/F_ref (set by ``fit_scaling``).
    """

    n_inputs: int = 1
    n_states: int = 2
    n_outputs: int = 1
    n_hidden: int | None = None
    input_in_tanh: bool = False
    volume_input: int | None = None
    volume_scale: tuple[float, float] = (0.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("n_inputs", "n_states", "n_outputs"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ConfigError(f"NSSNNConfig.{name} must be a positive integer, got {v!r}")
        if self.n_hidden is not None and (not isinstance(self.n_hidden, int) or self.n_hidden < 1):
            raise ConfigError(f"NSSNNConfig.n_hidden must be a positive integer or None, got {self.n_hidden!r}")
        v = self.volume_input
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < self.n_inputs):
            raise ConfigError(f"NSSNNConfig.volume_input must be None or an input index in [0, {self.n_inputs - 1}], got {v!r}")
        scale = tuple(float(c) for c in self.volume_scale)
        if len(scale) != 2 or not all(math.isfinite(c) for c in scale) or scale[1] <= 0:
            raise ConfigError(f"NSSNNConfig.volume_scale must be two finite numbers (c0, c1 > 0), got {self.volume_scale!r}")
        object.__setattr__(self, "volume_scale", scale)

    @property
    def hidden(self) -> int:
        return self.n_states if self.n_hidden is None else self.n_hidden

    def shapes(self) -> dict[str, tuple[int, int]]:
        """Weight name → (rows, columns), in the flat layout's order."""
        nu, nn_, ny, nh = self.n_inputs, self.n_states, self.n_outputs, self.hidden
        shapes = {"W_A": (nn_, nn_), "W_B": (nn_, nu), "W_C": (ny, nn_), "W_D": (nn_, nh), "W_E": (nh, nn_)}
        if self.input_in_tanh:
            shapes["W_F"] = (nh, nu)
        return shapes

    @property
    def n_weights(self) -> int:
        return sum(r * c for r, c in self.shapes().values())

    def to_dict(self) -> dict:
        """The configuration as plain data."""
        return asdict(self)


@functools.lru_cache(maxsize=64)
def _layout(config: NSSNNConfig) -> tuple[tuple[str, ...], tuple[int, ...], tuple[tuple[int, int], ...]]:
    """Names, sizes and shapes of the weight matrices in the flat layout's order."""
    shapes = config.shapes()
    return tuple(shapes), tuple(r * c for r, c in shapes.values()), tuple(shapes.values())


@functools.lru_cache(maxsize=64)
def _offsets(config: NSSNNConfig) -> dict[str, tuple[int, int, int]]:
    """Start in the flat layout, rows and columns of each weight matrix."""
    out, i = {}, 0
    for name, (r, c) in config.shapes().items():
        out[name] = (i, r, c)
        i += r * c
    return out


def weight_matrix(theta: Tensor, config: NSSNNConfig, name: str) -> Tensor:
    """One weight matrix ``name`` (..., rows, columns) as a view of the flat weights
    (..., n_weights): cheaper than :func:`unflatten` where one or two matrices are needed."""
    start, r, c = _offsets(config)[name]
    return theta[..., start : start + r * c].unflatten(-1, (r, c))


def unflatten(theta: Tensor, config: NSSNNConfig) -> dict[str, Tensor]:
    """Views of a flat weight vector (..., n_weights) as matrices (..., rows, columns)."""
    names, sizes, shapes = _layout(config)
    if theta.shape[-1] != sum(sizes):
        raise ValueError(f"theta has {theta.shape[-1]} weights, the model needs {sum(sizes)}")
    lead = theta.shape[:-1]
    return {name: part.reshape(*lead, *shape) for name, part, shape in zip(names, theta.split(sizes, -1), shapes)}


def _mv(m: Tensor, v: Tensor) -> Tensor:
    """m v over the last dimensions, m (..., r, c), v (..., c): one matrix product for a single m."""
    if m.dim() == 2:
        return v @ m.mT
    return (m @ v.unsqueeze(-1)).squeeze(-1)


def volume_fraction(u: Tensor, config: NSSNNConfig) -> Tensor:
    """s(k) = clamp(c0 + c1·u_j, 0, 1) (..., 1): the step fraction of a volume step
    (``volume_input`` j, ``volume_scale`` (c0, c1)) from the scaled inputs u (..., Nu)."""
    j = config.volume_input
    c0, c1 = config.volume_scale
    return (c0 + c1 * u[..., j : j + 1]).clamp(0.0, 1.0)


def _step(w: dict[str, Tensor], x: Tensor, u: Tensor, config: NSSNNConfig) -> Tensor:
    pre = _mv(w["W_E"], x)
    if config.input_in_tanh:
        pre = pre + _mv(w["W_F"], u)
    f = _mv(w["W_D"], torch.tanh(pre)) + _mv(w["W_A"], x) + _mv(w["W_B"], u)
    if config.volume_input is None:
        return f
    return x + volume_fraction(u, config) * (f - x)


def step_flat(x: Tensor, u: Tensor, theta: Tensor, config: NSSNNConfig) -> Tensor:
    """f(x, u, θ): the next hyperstate (eq. 7, or its volume step), batched over the
    broadcast leading dimensions.

    Parameters
    ----------
    x : (..., Nn) scaled hyperstate.
    u : (..., Nu) scaled inputs.
    theta : (..., n_weights) flat weights.
    """
    return _step(unflatten(theta, config), x, u, config)


def output_flat(x: Tensor, theta: Tensor, config: NSSNNConfig) -> Tensor:
    """y = W_C x (scaled), batched like :func:`step_flat`."""
    n_weights = sum(_layout(config)[1])
    if theta.shape[-1] != n_weights:
        raise ValueError(f"theta has {theta.shape[-1]} weights, the model needs {n_weights}")
    return _mv(weight_matrix(theta, config, "W_C"), x)


class NSSNN(nn.Module):
    """The model of eq. (7) with its input/output scaling.

    Parameters
    ----------
    config : NSSNNConfig
    dtype : torch.dtype
        float64 by default (reference tests, filters); training may use float32.
    seed : int or None
        Seed of the weight initialisation (small random weights, W_A near 0.9·I so the
        initial model is stable and slow, like the plant).
    """

    def __init__(self, config: NSSNNConfig | None = None, dtype: torch.dtype = torch.float64, seed: int | None = 0) -> None:
        super().__init__()
        self.config = config or NSSNNConfig()
        gen = torch.Generator().manual_seed(seed) if seed is not None else None
        c = self.config
        parts = []
        for name, (r, col) in c.shapes().items():
            w = torch.randn(r, col, generator=gen, dtype=dtype) * 0.5 / math.sqrt(max(col, 1))
            if name == "W_A":
                w = 0.9 * torch.eye(r, dtype=dtype) + 0.02 * torch.randn(r, col, generator=gen, dtype=dtype)
            if name == "W_D":
                w = w * 0.1
            parts.append(w.reshape(-1))
        #: θ: all weights in one flat parameter; the matrices are views of it, so the module
        #: and the functional form f(x, u, θ) are the same arithmetic.
        self.theta = nn.Parameter(torch.cat(parts))
        self.register_buffer("u_mean", torch.zeros(c.n_inputs, dtype=dtype))
        self.register_buffer("u_std", torch.ones(c.n_inputs, dtype=dtype))
        self.register_buffer("y_mean", torch.zeros(c.n_outputs, dtype=dtype))
        self.register_buffer("y_std", torch.ones(c.n_outputs, dtype=dtype))

    # Scaling -------------------------------------------------------------------------------
    def set_scaling(self, u_mean: Tensor, u_std: Tensor, y_mean: Tensor, y_std: Tensor) -> None:
        """Store physical-unit scaling; standard deviations must be positive."""
        for name, v, n in (("u_mean", u_mean, self.config.n_inputs), ("u_std", u_std, self.config.n_inputs),
                           ("y_mean", y_mean, self.config.n_outputs), ("y_std", y_std, self.config.n_outputs)):
            v = torch.as_tensor(v, dtype=self.theta.dtype).reshape(-1)
            if v.shape != (n,) or not torch.isfinite(v).all():
                raise DataError(f"scaling {name} must be {n} finite values, got {v.tolist()}")
            if name.endswith("std") and not (v > 0).all():
                raise DataError(f"scaling {name} must be positive, got {v.tolist()}")
            getattr(self, name).copy_(v)

    def scale_u(self, u_phys: Tensor) -> Tensor:
        """Physical inputs to the model's scaled units."""
        return (u_phys - self.u_mean) / self.u_std

    def unscale_y(self, y: Tensor) -> Tensor:
        """Scaled outputs to physical units."""
        return y * self.y_std + self.y_mean

    def scale_y(self, y_phys: Tensor) -> Tensor:
        """Physical outputs to the model's scaled units."""
        return (y_phys - self.y_mean) / self.y_std

    # Weights -------------------------------------------------------------------------------
    def weights(self) -> dict[str, Tensor]:
        """The weight matrices, as views of :attr:`theta` (writes go through)."""
        return unflatten(self.theta, self.config)

    def __getattr__(self, name: str):
        if name in ("W_A", "W_B", "W_C", "W_D", "W_E", "W_F"):
            weights = self.weights()
            if name in weights:
                return weights[name]
        return super().__getattr__(name)

    def flat_weights(self) -> Tensor:
        """θ, the weights as one flat vector (a detached copy)."""
        return self.theta.detach().clone()

    @torch.no_grad()
    def load_flat_weights(self, theta: Tensor) -> None:
        """Set the weights from a flat vector θ."""
        theta = torch.as_tensor(theta, dtype=self.theta.dtype)
        if theta.shape != self.theta.shape:
            raise ValueError(f"theta must have shape {tuple(self.theta.shape)}, got {tuple(theta.shape)}")
        self.theta.copy_(theta)

    # Dynamics (scaled units) ---------------------------------------------------------------
    def step(self, x: Tensor, u: Tensor) -> Tensor:
        """x(k+1) from x(k) (..., Nn) and scaled u(k) (..., Nu): :func:`step_flat` at θ."""
        return step_flat(x, u, self.theta, self.config)

    def output(self, x: Tensor) -> Tensor:
        """y(k) = W_C x(k), scaled."""
        return output_flat(x, self.theta, self.config)

    def simulate(self, x0: Tensor, u: Tensor) -> tuple[Tensor, Tensor]:
        """Free run from x0 (B, Nn) over scaled inputs u (B, T, Nu).

        Returns the scaled outputs y (B, T, Ny) with y[:, k] = W_C x(k), and the states
        (B, T + 1, Nn). Differentiable: backprop through it is BPTT.
        """
        w = self.weights()
        xs = [x0]
        x = x0
        for k in range(u.shape[1]):
            x = _step(w, x, u[:, k], self.config)
            xs.append(x)
        states = torch.stack(xs, dim=1)
        return _mv(w["W_C"], states[:, :-1]), states

    def forward(self, x0: Tensor, u: Tensor) -> Tensor:
        """Free run from ``x0`` (B, Nn) over the scaled inputs ``u`` (B, K, Nu): scaled outputs (B, K, Ny).

        The arithmetic of :meth:`simulate` (to rounding), with its gradient computed by the
        adjoint recursion of :mod:`workbench.model.free_run` instead of autograd's graph.
        """
        c = self.config
        fraction = volume_fraction(u, c) if c.volume_input is not None else None
        return free_run(x0, u, self.weights(), fraction)

    def equilibrium(self, u: Tensor, iterations: int = 200) -> Tensor:
        """Fixed point x = f(x, u) for scaled u (..., Nu), by iteration (a contraction).

        A volume step has the same fixed point; at a small step fraction s it needs about
        1/s times the iterations.
        """
        x = torch.zeros(*u.shape[:-1], self.config.n_states, dtype=u.dtype)
        for _ in range(iterations):
            x = self.step(x, u)
        return x
