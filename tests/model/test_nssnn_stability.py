import numpy as np
import pytest
import torch

from workbench.model.nssnn import NSSNN, NSSNNConfig, output_flat, step_flat, unflatten
from workbench.model.stability import is_stable, model_bound, project, project_flat, stability_bound

CONFIGS = [NSSNNConfig(), NSSNNConfig(n_inputs=3, n_states=4, n_hidden=6, input_in_tanh=True),
           NSSNNConfig(n_inputs=3, n_states=2, volume_input=1, volume_scale=(0.6, 0.3))]


@pytest.mark.parametrize("config", CONFIGS)
def test_module_and_functional_form_agree_exactly(config):
    m = NSSNN(config, seed=1)
    x = torch.randn(9, config.n_states, dtype=torch.float64)
    u = torch.randn(9, config.n_inputs, dtype=torch.float64)
    # the same code on the same θ: bit-for-bit equal, with and without autograd
    assert torch.equal(m.step(x, u), step_flat(x, u, m.theta, config))
    with torch.no_grad():
        assert torch.equal(m.step(x, u), step_flat(x, u, m.theta, config))
        assert torch.equal(m.output(x), output_flat(x, m.theta, config))
        # on a copy of θ the BLAS kernel may pick another path by memory alignment: ≤ 2 ulp
        copy = step_flat(x, u, m.flat_weights(), config)
        ref = m.step(x, u)
        assert torch.all((copy - ref).abs() <= 2 * torch.finfo(torch.float64).eps * ref.abs().clamp(min=1.0))


def test_paper_configuration_has_sixteen_weights_and_named_matrices():
    m = NSSNN()
    assert m.config.n_weights == 16
    w = unflatten(m.flat_weights(), m.config)
    assert [tuple(v.shape) for v in w.values()] == [(2, 2), (2, 1), (1, 2), (2, 2), (2, 2)]
    assert torch.equal(m.W_A, w["W_A"])


def test_functional_form_batches_over_theta_and_x():
    config = CONFIGS[1]
    thetas = torch.stack([NSSNN(config, seed=s).flat_weights() for s in range(5)])
    x = torch.randn(5, config.n_states, dtype=torch.float64)
    u = torch.randn(5, config.n_inputs, dtype=torch.float64)
    batched = step_flat(x, u, thetas, config)
    for i in range(5):
        assert torch.allclose(batched[i], step_flat(x[i], u[i], thetas[i], config), rtol=0, atol=1e-15)
    # one x, many θ (sigma points of a weight filter)
    fan = step_flat(x[0], u[0], thetas, config)
    assert fan.shape == (5, config.n_states)


def test_bptt_gradient_matches_finite_differences():
    config = NSSNNConfig(n_inputs=2, n_states=2, n_hidden=3, input_in_tanh=True)
    m = NSSNN(config, seed=4)
    x0 = torch.randn(3, 2, dtype=torch.float64)
    u = torch.randn(3, 25, 2, dtype=torch.float64)
    y = torch.randn(3, 25, 1, dtype=torch.float64)

    def loss(theta):
        xs, out = x0, []
        for k in range(u.shape[1]):
            out.append(output_flat(xs, theta, config))
            xs = step_flat(xs, u[:, k], theta, config)
        return ((torch.stack(out, 1) - y) ** 2).mean()

    theta = m.flat_weights().requires_grad_(True)
    assert torch.autograd.gradcheck(loss, (theta,), eps=1e-6, atol=1e-7)
    # and the module's simulate (used in training) gives the same loss and gradient
    m.theta.grad = None
    ((m(x0, u) - y) ** 2).mean().backward()
    theta.grad = None
    loss(theta).backward()
    assert torch.allclose(m.theta.grad, theta.grad, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("kind", ["paper", "strict"])
def test_projection_enforces_bound_and_leaves_stable_models_alone(kind):
    rng = torch.Generator().manual_seed(0)
    for config in CONFIGS:
        for trial in range(20):
            m = NSSNN(config, seed=trial)
            with torch.no_grad():
                m.theta.copy_(torch.randn(config.n_weights, generator=rng, dtype=torch.float64) * 2.0)
            project(m, kind, margin=0.01)
            assert model_bound(m, kind) <= 0.99 + 1e-12
            before = m.flat_weights()
            assert project(m, kind, margin=0.01) == 1.0
            assert torch.equal(m.flat_weights(), before)


def test_flat_projection_equals_module_projection():
    config = CONFIGS[1]
    thetas = torch.randn(6, config.n_weights, dtype=torch.float64) * 2
    projected = project_flat(thetas, config, "paper")
    for i in range(6):
        m = NSSNN(config)
        m.load_flat_weights(thetas[i])
        project(m, "paper")
        assert torch.allclose(projected[i], m.flat_weights(), rtol=1e-14, atol=1e-14)


def strict_projected(config: NSSNNConfig, seed: int) -> tuple[NSSNN, float]:
    """A model with large random weights projected into the strict bound, and its bound."""
    m = NSSNN(config, seed=seed)
    with torch.no_grad():
        m.theta.mul_(4.0)
    project(m, "strict", margin=0.05)
    return m, model_bound(m, "strict")


def test_strict_bound_is_a_contraction_and_free_response_stays_bounded():
    config = CONFIGS[1]
    for seed in range(10):
        m, c = strict_projected(config, seed)
        # contraction: ‖f(x1) − f(x2)‖ ≤ c‖x1 − x2‖ for any states and the same input
        x1, x2 = torch.randn(2, 100, config.n_states, dtype=torch.float64) * 10
        u = torch.randn(100, config.n_inputs, dtype=torch.float64)
        with torch.no_grad():
            d_out = (m.step(x1, u) - m.step(x2, u)).norm(dim=-1)
        assert torch.all(d_out <= c * (x1 - x2).norm(dim=-1) + 1e-12)
    # free response from a huge initial state under the paper bound: ‖x(k)‖ ≤ ρ^k‖x0‖ + ‖W_D‖√Nh/(1 − ρ)
    m = NSSNN(config, seed=0)
    with torch.no_grad():
        m.theta.mul_(4.0)
    project(m, "paper")
    rho = float(torch.linalg.matrix_norm(m.W_A.detach(), 2))
    assert rho < 1
    x = torch.full((1, config.n_states), 1e3, dtype=torch.float64)
    zero = torch.zeros(1, config.n_inputs, dtype=torch.float64)
    limit = float(torch.linalg.matrix_norm(m.W_D.detach(), 2)) * np.sqrt(config.hidden) / (1 - rho)
    with torch.no_grad():
        for k in range(1, 400):
            x = m.step(x, zero)
            assert float(x.norm()) <= rho**k * 1e3 * np.sqrt(config.n_states) + limit + 1e-9
    assert is_stable(m)


def test_volume_step_is_eq7_at_the_reference_flow_and_holds_the_state_at_zero_flow():
    volume = NSSNNConfig(n_inputs=2, n_states=3, volume_input=0)
    plain = NSSNNConfig(n_inputs=2, n_states=3)
    theta = NSSNN(plain, seed=4).flat_weights()
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(6, 3, dtype=torch.float64, generator=gen)
    u = torch.randn(6, 2, dtype=torch.float64, generator=gen)
    for fraction in (1.0, 0.0, 0.25, 1.7, -0.3):  # the last two beyond the clamp to [0, 1]
        u_v = u.clone()
        u_v[:, 0] = fraction
        f = step_flat(x, u_v, theta, plain)
        s = min(max(fraction, 0.0), 1.0)
        expected = f if s == 1.0 else x if s == 0.0 else x + s * (f - x)
        assert torch.allclose(step_flat(x, u_v, theta, volume), expected, rtol=0, atol=1e-15)
    # its fixed point is eq. (7)'s, at any positive flow
    m_plain, m_volume = NSSNN(plain, seed=4), NSSNN(volume, seed=4)
    project(m_plain, "strict", margin=0.2)
    m_volume.load_flat_weights(m_plain.flat_weights())
    u_eq = torch.tensor([0.4, -0.7], dtype=torch.float64)
    with torch.no_grad():
        assert torch.allclose(m_volume.equilibrium(u_eq, iterations=2000), m_plain.equilibrium(u_eq), atol=1e-10)


def test_volume_step_of_a_contraction_is_a_contraction():
    config = NSSNNConfig(n_inputs=2, n_states=3, n_hidden=4, volume_input=1)
    gen = torch.Generator().manual_seed(3)
    for seed in range(5):
        m, c = strict_projected(config, seed)
        x1, x2 = torch.randn(2, 200, config.n_states, dtype=torch.float64, generator=gen) * 10
        u = torch.randn(200, config.n_inputs, dtype=torch.float64, generator=gen)
        u[:, 1] = torch.rand(200, dtype=torch.float64, generator=gen) * 1.4 - 0.2  # flows past both clamps
        s = u[:, 1].clamp(0, 1)
        with torch.no_grad():
            d_out = (m.step(x1, u) - m.step(x2, u)).norm(dim=-1)
        # ‖x1 + s(f1 − x1) − x2 − s(f2 − x2)‖ ≤ (1 − s + s·c)‖x1 − x2‖
        assert torch.all(d_out <= (1 - s + s * c) * (x1 - x2).norm(dim=-1) + 1e-12)


def test_bad_configs_rejected():
    with pytest.raises(ValueError, match="n_states"):
        NSSNNConfig(n_states=0)
    with pytest.raises(ValueError, match="volume_input"):
        NSSNNConfig(n_inputs=2, volume_input=2)
    with pytest.raises(ValueError, match="volume_input"):
        NSSNNConfig(volume_input=True)
    with pytest.raises(ValueError, match="volume_scale"):
        NSSNNConfig(volume_input=0, volume_scale=(0.5, 0.0))
    with pytest.raises(ValueError, match="weights"):
        unflatten(torch.zeros(5, dtype=torch.float64), NSSNNConfig())
    with pytest.raises(ValueError, match="kind"):
        stability_bound(torch.eye(2), torch.eye(2), torch.eye(2), "loose")
    with pytest.raises(ValueError, match="u_std"):
        NSSNN().set_scaling(torch.zeros(1), torch.zeros(1), torch.zeros(1), torch.ones(1))


@pytest.mark.parametrize("shape", [(1, 1), (2, 2), (2, 7), (7, 2), (1, 5), (5, 1), (4, 2, 3), (3, 3), (3, 6)])
def test_spectral_norm_in_closed_form_agrees_with_the_svd(shape):
    from workbench.model.stability import _spectral

    g = torch.Generator().manual_seed(sum(shape))
    for scale in (1e-3, 1.0, 50.0):
        m = scale * torch.randn(*shape, generator=g, dtype=torch.float64)
        ref = torch.linalg.matrix_norm(m, ord=2)
        assert torch.allclose(_spectral(m), ref, rtol=1e-14, atol=0.0)
    rank_one = torch.outer(torch.tensor([1.0, 2.0], dtype=torch.float64), torch.tensor([3.0, -4.0], dtype=torch.float64))
    assert float(_spectral(rank_one)) == pytest.approx(5.0 * 5.0 ** 0.5, rel=1e-15)  # ‖a‖‖b‖ for a bᵀ


@pytest.mark.parametrize("config", CONFIGS)
def test_one_weight_matrix_is_the_view_unflatten_gives(config):
    from workbench.model.nssnn import weight_matrix

    thetas = torch.stack([NSSNN(config, seed=s).flat_weights() for s in range(3)])
    for theta in (thetas[0], thetas):
        for name, matrix in unflatten(theta, config).items():
            assert torch.equal(weight_matrix(theta, config, name), matrix)
