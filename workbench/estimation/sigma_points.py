"""Sigma points and the unscented transform, in torch (float64 by default).

* :class:`MerweScaledSigmaPoints` — the scaled unscented transform of van der Merwe
  (α, β, κ): λ = α²(n + κ) − n, points x ± columns of chol((n + λ)P), weights
  Wm0 = λ/(n + λ), Wc0 = Wm0 + 1 − α² + β, Wi = 1/(2(n + λ)).
* :class:`JulierSigmaPoints` — Julier's original set with κ: W0 = κ/(n + κ), Wi = 1/(2(n + κ)).

Both order the points as filterpy does (x, x + Lᵢ, x − Lᵢ with L the lower Cholesky
factor, i.e. the rows of filterpy's upper factor), so the two libraries agree point for
point. The matrix square root is a Cholesky factorisation with a jitter fallback: when
P is not numerically positive definite, εI is added with ε growing tenfold from
1e-12·(trace/n) until it factors; each repair is counted in ``jitter_repairs``.

Examples
--------
>>> import torch
>>> points = MerweScaledSigmaPoints(2, alpha=0.5)
>>> float(points.Wm.sum())
1.0
>>> points.sigma_points(torch.zeros(2, dtype=torch.float64), torch.eye(2, dtype=torch.float64)).shape
torch.Size([5, 2])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import Tensor

from workbench.errors import ConfigError


def symmetrize(P: Tensor) -> Tensor:
    """(P + Pᵀ)/2 over the last two dimensions."""
    return 0.5 * (P + P.transpose(-1, -2))


@dataclass
class CholeskyWithJitter:
    """Lower Cholesky factor with a counted jitter fallback."""

    max_tries: int = 12
    jitter_repairs: int = 0

    def __call__(self, P: Tensor) -> Tensor:
        L, info = torch.linalg.cholesky_ex(P)
        if not bool((info != 0).any()):
            return L
        n = P.shape[-1]
        scale = float(torch.diagonal(P, dim1=-2, dim2=-1).abs().mean()) or 1.0
        eye = torch.eye(n, dtype=P.dtype)
        eps = 1e-12 * scale
        for _ in range(self.max_tries):
            L, info = torch.linalg.cholesky_ex(P + eps * eye)
            if not bool((info != 0).any()):
                self.jitter_repairs += 1
                return L
            eps *= 10.0
        raise torch.linalg.LinAlgError(f"covariance is not positive definite even with jitter {eps / 10:.3g}")


@dataclass
class MerweScaledSigmaPoints:
    """Van der Merwe's scaled sigma points for an n-dimensional state.

    Parameters
    ----------
    n : int
    alpha, beta, kappa : float
        Spread (0 < α ≤ 1), prior knowledge (β = 2 for Gaussians) and secondary scaling.
    """

    n: int
    alpha: float = 1e-3
    beta: float = 2.0
    kappa: float = 0.0
    dtype: torch.dtype = torch.float64
    sqrt: CholeskyWithJitter = field(default_factory=CholeskyWithJitter)

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ConfigError(f"n must be >= 1, got {self.n}")
        if not (0 < self.alpha <= 1):
            raise ConfigError(f"alpha must be in (0, 1], got {self.alpha}")
        lam = self.alpha**2 * (self.n + self.kappa) - self.n
        if self.n + lam <= 0:
            raise ConfigError(f"n + λ must be positive (n={self.n}, λ={lam})")
        self.lam = lam
        c = 0.5 / (self.n + lam)
        Wm = torch.full((2 * self.n + 1,), c, dtype=self.dtype)
        Wc = Wm.clone()
        Wm[0] = lam / (self.n + lam)
        Wc[0] = lam / (self.n + lam) + (1 - self.alpha**2 + self.beta)
        self.Wm, self.Wc = Wm, Wc

    def num_sigmas(self) -> int:
        """2n + 1."""
        return 2 * self.n + 1

    def sigma_points(self, x: Tensor, P: Tensor) -> Tensor:
        """Sigma points (2n + 1, n) of mean x (n,) and covariance P (n, n)."""
        L = self.sqrt((self.n + self.lam) * P)
        cols = L.transpose(-1, -2)  # rows = columns of L
        return torch.cat([x.unsqueeze(0), x + cols, x - cols], dim=0)

    def sigma_points_batch(self, x: Tensor, P: Tensor, sqrts: list[CholeskyWithJitter] | None = None) -> Tensor:
        """Sigma points (B, 2n + 1, n) of B means x (B, n) and covariances P (B, n, n).

        Each case's points are :meth:`sigma_points` of its own (x, P), from one batched
        factorisation; a covariance that is not numerically positive definite is factored
        by its case's own jitter fallback, ``sqrts[i]`` (default: this object's), which
        counts the repair.

        Examples
        --------
        >>> pts = MerweScaledSigmaPoints(2, alpha=1.0)
        >>> x, P = torch.zeros(3, 2, dtype=torch.float64), torch.eye(2, dtype=torch.float64).expand(3, 2, 2)
        >>> bool(torch.equal(pts.sigma_points_batch(x, P)[1], pts.sigma_points(x[1], P[1])))
        True
        """
        scaled = (self.n + self.lam) * P
        L, info = torch.linalg.cholesky_ex(scaled)
        for i in torch.nonzero(info).flatten().tolist():
            L[i] = (sqrts[i] if sqrts is not None else self.sqrt)(scaled[i])
        cols = L.transpose(-1, -2)
        xs = x.unsqueeze(-2)
        return torch.cat([xs, xs + cols, xs - cols], dim=-2)


@dataclass
class JulierSigmaPoints:
    """Julier's sigma points with parameter κ (n + κ > 0)."""

    n: int
    kappa: float = 0.0
    dtype: torch.dtype = torch.float64
    sqrt: CholeskyWithJitter = field(default_factory=CholeskyWithJitter)

    def __post_init__(self) -> None:
        if self.n < 1 or self.n + self.kappa <= 0:
            raise ConfigError(f"need n >= 1 and n + kappa > 0, got n={self.n}, kappa={self.kappa}")
        W = torch.full((2 * self.n + 1,), 0.5 / (self.n + self.kappa), dtype=self.dtype)
        W[0] = self.kappa / (self.n + self.kappa)
        self.Wm, self.Wc = W, W.clone()

    def num_sigmas(self) -> int:
        """2n + 1."""
        return 2 * self.n + 1

    def sigma_points(self, x: Tensor, P: Tensor) -> Tensor:
        """Sigma points (2n + 1, n) of mean x (n,) and covariance P (n, n)."""
        L = self.sqrt((self.n + self.kappa) * P)
        cols = L.transpose(-1, -2)
        return torch.cat([x.unsqueeze(0), x + cols, x - cols], dim=0)


def unscented_transform(sigmas: Tensor, Wm: Tensor, Wc: Tensor, noise_cov: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Mean and covariance of transformed sigma points (..., N, m), plus optional additive
    noise: mean (..., m), covariance (..., m, m), batched over the leading dimensions."""
    mean = Wm @ sigmas
    d = sigmas - mean.unsqueeze(-2)
    cov = (d.transpose(-1, -2) * Wc) @ d
    if noise_cov is not None:
        cov = cov + noise_cov
    return mean, symmetrize(cov)


def cross_covariance(sx: Tensor, x: Tensor, sz: Tensor, z: Tensor, Wc: Tensor) -> Tensor:
    """Σ Wcᵢ (sxᵢ − x)(szᵢ − z)ᵀ, batched over the leading dimensions."""
    return ((sx - x.unsqueeze(-2)).transpose(-1, -2) * Wc) @ (sz - z.unsqueeze(-2))


__all__ = [
    "MerweScaledSigmaPoints", "JulierSigmaPoints", "CholeskyWithJitter", "unscented_transform",
    "cross_covariance", "symmetrize",
]
