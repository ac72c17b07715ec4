"""Unscented Kalman filter in torch, with filterpy's names and semantics.

``x``, ``P`` (state and covariance), ``Q``, ``R`` (process and measurement noise),
``predict(**fx_args)``, ``update(z, **hx_args)``, and after an update ``K``, ``y``
(innovation), ``S`` (innovation covariance), ``x_prior``/``P_prior``,
``x_post``/``P_post``. As in filterpy (2.x), ``predict`` ends by drawing fresh sigma points
from the prior (x, P including Q), which ``update`` maps through ``hx``; on a linear model
this makes the filter the Kalman filter exactly. Unlike filterpy,
``fx`` and ``hx`` receive *all* sigma points at once, (N, n) → (N, m): one batched call.

Robustness: covariances are symmetrised after every step and factored with a jitter
fallback (counted); a measurement with any NaN skips the update (counted and flagged); the
normalised innovation squared yᵀS⁻¹y is kept as ``nis`` and compared with ``gate``; with
``reject_gated`` a measurement beyond the gate is treated as an outlier (no update).

Examples
--------
>>> import torch
>>> from workbench.estimation.sigma_points import MerweScaledSigmaPoints
>>> ukf = UnscentedKalmanFilter(dim_x=1, dim_z=1, fx=lambda s: s, hx=lambda s: s,
...                             points=MerweScaledSigmaPoints(1, alpha=1.0))
>>> ukf.Q = torch.zeros(1, 1, dtype=torch.float64)
>>> ukf.predict(); _ = ukf.update(torch.tensor([2.0], dtype=torch.float64))
>>> round(float(ukf.x[0]), 6)  # prior and measurement of equal variance: the gain is 1/2
1.0
"""

from __future__ import annotations

from typing import Callable

import torch
from torch import Tensor

from workbench.estimation.sigma_points import cross_covariance, symmetrize, unscented_transform

__all__ = ["UnscentedKalmanFilter"]

BatchFn = Callable[..., Tensor]


class UnscentedKalmanFilter:
    """UKF over batched transition ``fx(sigmas, **kw)`` and measurement ``hx(sigmas, **kw)``.

    Parameters
    ----------
    dim_x, dim_z : int
    fx, hx : callables mapping (N, dim_x) → (N, dim_x) and (N, dim_x) → (N, dim_z).
    points : sigma-point object with ``sigma_points(x, P)``, ``Wm``, ``Wc``.
    gate : float
        NIS above which an innovation is flagged (default: 99.9 % χ² quantile for dim_z = 1).
    """

    def __init__(self, dim_x: int, dim_z: int, fx: BatchFn, hx: BatchFn, points, gate: float = 10.83,
                 dtype: torch.dtype = torch.float64, reject_gated: bool = False) -> None:
        self.dim_x, self.dim_z = dim_x, dim_z
        self.fx, self.hx = fx, hx
        self.points = points
        self.gate = gate
        self.reject_gated = reject_gated
        self.x = torch.zeros(dim_x, dtype=dtype)
        self.P = torch.eye(dim_x, dtype=dtype)
        self.Q = torch.eye(dim_x, dtype=dtype)
        self.R = torch.eye(dim_z, dtype=dtype)
        self.K = torch.zeros(dim_x, dim_z, dtype=dtype)
        self.y = torch.zeros(dim_z, dtype=dtype)
        self.S = torch.zeros(dim_z, dim_z, dtype=dtype)
        self.nis = 0.0
        self.sigmas_f: Tensor | None = None
        self.skipped_updates = 0
        self.gated = 0
        self.last_skipped = False
        self.last_gated = False
        self.x_prior, self.P_prior = self.x.clone(), self.P.clone()
        self.x_post, self.P_post = self.x.clone(), self.P.clone()

    @property
    def jitter_repairs(self) -> int:
        return self.points.sqrt.jitter_repairs

    def predict(self, **fx_args) -> None:
        """Time update: propagate sigma points through ``fx``; P ← UT + Q."""
        sigmas = self.points.sigma_points(self.x, self.P)
        self.sigmas_f = self.fx(sigmas, **fx_args)
        self.x, self.P = unscented_transform(self.sigmas_f, self.points.Wm, self.points.Wc, self.Q)
        self.sigmas_f = self.points.sigma_points(self.x, self.P)
        self.x_prior, self.P_prior = self.x.clone(), self.P.clone()

    def update(self, z: Tensor, redraw: bool = False, **hx_args) -> bool:
        """Measurement update with z (dim_z,); returns False (and changes nothing) if z has a NaN.

        ``redraw`` draws the sigma points from the current (x, P) instead of those left by
        ``predict`` — for filters whose prior is set directly (the dual filter's weights).
        """
        z = torch.as_tensor(z, dtype=self.x.dtype).reshape(self.dim_z)
        self.last_skipped = bool(torch.isnan(z).any())
        if self.last_skipped:
            self.skipped_updates += 1
            self.x_post, self.P_post = self.x.clone(), self.P.clone()
            return False
        if redraw or self.sigmas_f is None:
            self.sigmas_f = self.points.sigma_points(self.x, self.P)
        sigmas_h = self.hx(self.sigmas_f, **hx_args)
        zp, self.S = unscented_transform(sigmas_h, self.points.Wm, self.points.Wc, self.R)
        Pxz = cross_covariance(self.sigmas_f, self.x, sigmas_h, zp, self.points.Wc)
        self.y = z - zp
        if self.dim_z == 1:  # S⁻¹ of a scalar innovation: a division
            self.K = Pxz / self.S
            self.nis = float(self.y * self.y / self.S[0, 0])
        else:
            self.K = torch.linalg.solve(self.S, Pxz.transpose(0, 1)).transpose(0, 1)  # Pxz S⁻¹ (S symmetric)
            self.nis = float(self.y @ torch.linalg.solve(self.S, self.y))
        self.last_gated = self.nis > self.gate
        self.gated += int(self.last_gated)
        if self.last_gated and self.reject_gated:  # an outlier: keep the prior
            self.x_post, self.P_post = self.x.clone(), self.P.clone()
            return False
        self.x = self.x + self.K @ self.y
        self.P = symmetrize(self.P - self.K @ self.S @ self.K.transpose(0, 1))
        self.x_post, self.P_post = self.x.clone(), self.P.clone()
        return True
