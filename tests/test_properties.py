"""Properties that hold for every input, checked with hypothesis (float64; derandomised, so
every run draws the same examples): the NSSNN step batched equals the step
looped, sigma points reproduce mean and covariance with weights summing to one, and the
stability projection is idempotent and lands inside the bound."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.estimation.sigma_points import MerweScaledSigmaPoints, unscented_transform
from workbench.model.nssnn import NSSNNConfig, step_flat, unflatten
from workbench.model.stability import DEFAULT_MARGIN, project_flat, stability_bound

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True)
configs = st.builds(NSSNNConfig, n_inputs=st.integers(1, 3), n_states=st.integers(1, 4), n_outputs=st.just(1),
                    input_in_tanh=st.booleans())


def _draw(config: NSSNNConfig, seed: int, batch: int, scale: float = 1.0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(batch, config.n_states, generator=g, dtype=torch.float64)
    u = torch.randn(batch, config.n_inputs, generator=g, dtype=torch.float64)
    theta = scale * torch.randn(batch, config.n_weights, generator=g, dtype=torch.float64)
    return x, u, theta


@SETTINGS
@given(config=configs, seed=st.integers(0, 2**31 - 1), batch=st.integers(1, 6))
def test_nssnn_step_batched_equals_looped(config, seed, batch):
    x, u, theta = _draw(config, seed, batch)
    batched = step_flat(x, u, theta, config)
    looped = torch.stack([step_flat(x[i], u[i], theta[i], config) for i in range(batch)])
    torch.testing.assert_close(batched, looped, rtol=1e-12, atol=1e-12)


@SETTINGS
@given(n=st.integers(1, 5), alpha=st.floats(0.05, 1.0), beta=st.floats(0.0, 3.0), kappa=st.floats(0.0, 3.0),
       seed=st.integers(0, 2**31 - 1))
def test_sigma_points_weights_sum_to_one_and_keep_the_moments(n, alpha, beta, kappa, seed):
    points = MerweScaledSigmaPoints(n, alpha=alpha, beta=beta, kappa=kappa)
    assert float(points.Wm.sum()) == pytest.approx(1.0, abs=1e-9)
    g = torch.Generator().manual_seed(seed)
    a = torch.randn(n, n, generator=g, dtype=torch.float64)
    P = a @ a.T + 0.5 * torch.eye(n, dtype=torch.float64)
    x = torch.randn(n, generator=g, dtype=torch.float64)
    mean, cov = unscented_transform(points.sigma_points(x, P), points.Wm, points.Wc)
    # an affine map's moments are kept exactly: the identity gives back x and P (the Wc0
    # correction 1 − α² + β weighs the centre point, which adds nothing to P)
    torch.testing.assert_close(mean, x, rtol=1e-7, atol=1e-7)
    torch.testing.assert_close(cov, P, rtol=1e-6, atol=1e-6)


@SETTINGS
@given(config=configs, seed=st.integers(0, 2**31 - 1), scale=st.floats(0.1, 5.0), kind=st.sampled_from(["paper", "strict"]))
def test_projection_is_idempotent_and_inside_the_bound(config, seed, scale, kind):
    _, _, theta = _draw(config, seed, 3, scale)
    once = project_flat(theta, config, kind)
    twice = project_flat(once, config, kind)
    torch.testing.assert_close(once, twice, rtol=0, atol=0)
    w = unflatten(once, config)
    bound = stability_bound(w["W_A"], w["W_D"], w["W_E"], kind)
    assert bool((bound <= (1.0 - DEFAULT_MARGIN) * (1 + 1e-9)).all())
    # weights already inside the bound are left alone
    inside = stability_bound(*(unflatten(theta, config)[k] for k in ("W_A", "W_D", "W_E")), kind) <= 1 - DEFAULT_MARGIN
    torch.testing.assert_close(once[inside], theta[inside], rtol=0, atol=0)
