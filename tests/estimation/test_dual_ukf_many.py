"""Batched dual UKF: step_many of B filters against each filter's own step (two implementations)."""

import copy

import numpy as np
import pytest
import torch

from workbench.errors import ConfigError, DataError
from workbench.estimation.dual_ukf import DualUKF, DualUKFConfig
from workbench.estimation.dual_ukf_batch import step_many
from workbench.estimation.dual_ukf_config import OPTICS_FACTOR_BOUNDS
from workbench.model.checkpoint import load_checkpoint
from workbench.resources import DEFAULT_CONTROL_MODEL, shipped_checkpoint

K = 150


@pytest.fixture(scope="module")
def model():
    return load_checkpoint(shipped_checkpoint(DEFAULT_CONTROL_MODEL)).model


def _data(seed: int, n_inputs: int):
    """A wandering outlet around 250 °C and inputs near the model's operating point, with gaps."""
    rng = np.random.default_rng(seed)
    y = 250.0 + np.cumsum(rng.normal(0.0, 0.6, K))
    y[rng.choice(K, 8, replace=False)] = np.nan
    u = np.stack([rng.uniform(0.3, 1.0, K), rng.uniform(600.0, 950.0, K), rng.uniform(150.0, 200.0, K),
                  rng.uniform(20.0, 30.0, K)][:n_inputs], axis=1)
    return y, u


@pytest.mark.parametrize("config, sun", [
    (DualUKFConfig(p_ww0=1e-6), ()),
    (DualUKFConfig(p_ww0=5e-3), ()),                         # the paper's: projections and gating
    (DualUKFConfig(p_ww0=1e-4, adapted="input-output", settle_samples=5, reject_gated=True, gate=2.0), ()),
    (DualUKFConfig(p_ww0=1e-3, p_ww_max=2e-4), ()),           # the forgetting cap binds
    (DualUKFConfig(p_ww0=3e-4, adapted="optics"), (1, 2)),     # the optical factor η
    (DualUKFConfig(p_ww0=0.5, adapted="optics", mu=0.99), (1,)),  # η driven into its bounds
], ids=["default", "paper", "gains-settle-reject", "capped", "optics", "optics-bounded"])
def test_step_many_equals_each_filters_own_step(model, config, sun):
    b = 3
    single = [DualUKF(copy.deepcopy(model), config, sun_inputs=sun) for _ in range(b)]
    batch = [DualUKF(copy.deepcopy(model), config, sun_inputs=sun) for _ in range(b)]
    data = [_data(seed, model.config.n_inputs) for seed in range(b)]
    for f, g, (y, _) in zip(single, batch, data):
        f.initialise(torch.tensor([y[0]]))
        g.initialise(torch.tensor([y[0]]))
    single[1].freeze()
    batch[1].freeze()
    for k in range(1, K):
        if k == 60:  # a filter resumes mid-run
            single[1].unfreeze()
            batch[1].unfreeze()
        if k in (30, 45):  # another is held by its caller for a while
            single[2].held = batch[2].held = k == 30
        want = [f.step(torch.tensor([d[0][k]]), torch.tensor(d[1][k - 1])) for f, d in zip(single, data)]
        got = step_many(batch, torch.tensor([[d[0][k]] for d in data]), torch.tensor(np.stack([d[1][k - 1] for d in data])))
        for w, g in zip(want, got):
            assert (w.skipped, w.adapting, w.gated) == (g.skipped, g.adapting, g.gated)
            np.testing.assert_allclose(g.x.numpy(), w.x.numpy(), rtol=0, atol=1e-9)
            np.testing.assert_allclose(g.y_pred.numpy(), w.y_pred.numpy(), rtol=0, atol=1e-9)
            np.testing.assert_allclose(g.y_filt.numpy(), w.y_filt.numpy(), rtol=0, atol=1e-9)
            np.testing.assert_allclose(g.innovation.numpy(), w.innovation.numpy(), rtol=0, atol=1e-9)
            assert g.nis == pytest.approx(w.nis, abs=1e-9, nan_ok=True)
    for f, g in zip(single, batch):
        np.testing.assert_allclose(g.theta.numpy(), f.theta.numpy(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(g.wf.P.numpy(), f.wf.P.numpy(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(g.model.theta.detach().numpy(), f.model.theta.detach().numpy(), rtol=0, atol=1e-9)
        assert (g.steps, g.projections, g.skipped, g.xf.gated, g.wf.gated) == \
               (f.steps, f.projections, f.skipped, f.xf.gated, f.wf.gated)
        np.testing.assert_allclose(g.wf.x.numpy(), f.wf.x.numpy(), rtol=0, atol=1e-9)
    if config.p_ww0 == 5e-3:
        assert sum(f.projections for f in single) > 0  # the case exercises the projection
    if config.adapted == "optics":
        assert all(torch.equal(f.theta, f._theta_start) for f in single + batch)  # the weights stay
        etas = [f.optics_factor for f in single]
        assert all(e != 1.0 for e in etas)
        if config.p_ww0 == 0.5:  # the case exercises the bounds
            assert any(e in OPTICS_FACTOR_BOUNDS for e in etas)


def test_a_filter_does_not_depend_on_its_batch(model):
    y, u = _data(0, model.config.n_inputs)
    alone, paired = DualUKF(copy.deepcopy(model), DualUKFConfig(p_ww0=1e-4)), DualUKF(copy.deepcopy(model), DualUKFConfig(p_ww0=1e-4))
    other = DualUKF(copy.deepcopy(model), DualUKFConfig(p_ww0=1e-4))
    for f in (alone, paired, other):
        f.initialise(torch.tensor([y[0]]))
    y2, u2 = _data(7, model.config.n_inputs)
    for k in range(1, 80):
        (a,) = step_many([alone], torch.tensor([[y[k]]]), torch.tensor(u[k - 1:k]))
        p, _ = step_many([paired, other], torch.tensor([[y[k]], [y2[k]]]), torch.tensor(np.stack([u[k - 1], u2[k - 1]])))
        np.testing.assert_allclose(p.x.numpy(), a.x.numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(paired.theta.numpy(), alone.theta.numpy(), rtol=0, atol=1e-12)


def test_step_many_refuses_unlike_filters_and_bad_inputs(model):
    fs = [DualUKF(copy.deepcopy(model), DualUKFConfig(p_ww0=1e-6)), DualUKF(copy.deepcopy(model), DualUKFConfig(p_ww0=1e-5))]
    for f in fs:
        f.initialise(torch.tensor([250.0]))
    u = torch.tensor([[0.6, 900.0, 180.0, 25.0]] * 2)[:, : model.config.n_inputs]
    with pytest.raises(ConfigError, match="filter 1"):
        step_many(fs, torch.tensor([[250.0], [250.0]]), u)
    fs[1] = DualUKF(copy.deepcopy(model), DualUKFConfig(p_ww0=1e-6))
    fs[1].initialise(torch.tensor([250.0]))
    bad = u.clone()
    bad[1, 0] = float("inf")
    with pytest.raises(DataError, match="filter 1 of the batch"):
        step_many(fs, torch.tensor([[250.0], [250.0]]), bad)
    with pytest.raises(ValueError, match="at least one"):
        step_many([], torch.zeros(0, 1), torch.zeros(0, 1))
