"""The hand-written BPTT of the free run against autograd through the reference loop."""

import pytest
import torch

from workbench.model.free_run import free_run
from workbench.model.nssnn import NSSNN, NSSNNConfig

CONFIGS = [
    NSSNNConfig(n_inputs=1),  # the paper's model
    NSSNNConfig(n_inputs=3, n_states=3, n_hidden=5, input_in_tanh=True),
    NSSNNConfig(n_inputs=2, n_states=2, volume_input=0, volume_scale=(0.5, 0.3)),
    NSSNNConfig(n_inputs=3, n_states=3, n_outputs=2, n_hidden=4, input_in_tanh=True, volume_input=1,
                volume_scale=(0.4, 0.5)),
]


def _model(config: NSSNNConfig, seed: int) -> NSSNN:
    model = NSSNN(config, seed=seed)
    with torch.no_grad():  # weights far from the initial ones, so the tanh branch matters
        model.theta.add_(0.3 * torch.randn(model.theta.shape, generator=torch.Generator().manual_seed(seed),
                                           dtype=torch.float64))
    return model


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("seed", [0, 1])
def test_free_run_and_gradient_match_autograd_through_the_step_loop(config, seed):
    model = _model(config, seed)
    gen = torch.Generator().manual_seed(10 + seed)
    x0 = torch.randn(5, config.n_states, generator=gen, dtype=torch.float64, requires_grad=True)
    u = torch.randn(5, 40, config.n_inputs, generator=gen, dtype=torch.float64)
    target = torch.randn(5, 40, config.n_outputs, generator=gen, dtype=torch.float64)
    fast = model(x0, u)
    reference = model.simulate(x0, u)[0]
    torch.testing.assert_close(fast, reference, rtol=1e-12, atol=1e-12)
    g_fast = torch.autograd.grad(((fast - target) ** 2).mean(), [model.theta, x0])
    g_ref = torch.autograd.grad(((reference - target) ** 2).mean(), [model.theta, x0])
    for a, b in zip(g_fast, g_ref):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-13)


def test_gradcheck_of_the_adjoint():
    config = CONFIGS[3]
    model = _model(config, 3)
    w = {k: v.detach().clone().requires_grad_(True) for k, v in model.weights().items()}
    gen = torch.Generator().manual_seed(4)
    x0 = torch.randn(2, config.n_states, generator=gen, dtype=torch.float64, requires_grad=True)
    u = torch.randn(2, 6, config.n_inputs, generator=gen, dtype=torch.float64)
    s = torch.rand(2, 6, 1, generator=gen, dtype=torch.float64)

    def run(x0, A, B, C, D, E, F):
        return free_run(x0, u, {"W_A": A, "W_B": B, "W_C": C, "W_D": D, "W_E": E, "W_F": F}, s)

    assert torch.autograd.gradcheck(run, (x0, w["W_A"], w["W_B"], w["W_C"], w["W_D"], w["W_E"], w["W_F"]))


def test_inputs_that_require_a_gradient_are_refused():
    model = _model(CONFIGS[0], 0)
    u = torch.zeros(1, 3, 1, dtype=torch.float64, requires_grad=True)
    with pytest.raises(ValueError, match="inputs are data"):
        free_run(torch.zeros(1, 2, dtype=torch.float64), u, model.weights())


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_numpy_and_torch_recursions_agree(config, dtype):
    # the CPU path (numpy) against the one other devices take (torch), on the same data
    from workbench.model import free_run as fr

    model = _model(config, 3)
    w = {k: v.detach().to(dtype) for k, v in model.weights().items()}
    gen = torch.Generator().manual_seed(4)
    x0 = torch.randn(6, config.n_states, generator=gen, dtype=torch.float64).to(dtype)
    u = torch.randn(6, 30, config.n_inputs, generator=gen, dtype=torch.float64).to(dtype)
    s = None
    if config.volume_input is not None:
        s = torch.rand(6, 30, 1, generator=gen, dtype=torch.float64).to(dtype)
    grad_y = torch.randn(6, 30, config.n_outputs, generator=gen, dtype=torch.float64).to(dtype)
    args = (w["W_A"], w["W_B"], w["W_D"], w["W_E"], w.get("W_F"))
    states_np, hs_np = fr._forward_numpy(x0, u, s, *args)
    states_t, hs_t = fr._forward_torch(x0, u, s, *args)
    tol = dict(rtol=1e-12, atol=1e-12) if dtype == torch.float64 else dict(rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(states_np, states_t, **tol)
    torch.testing.assert_close(hs_np, hs_t, **tol)
    back_np = fr._backward_numpy(grad_y, hs_t, s, w["W_A"], w["W_C"], w["W_D"], w["W_E"])
    back_t = fr._backward_torch(grad_y, states_t, hs_t, s, w["W_A"], w["W_C"], w["W_D"], w["W_E"])
    for a, b in zip(back_np, back_t):
        assert a.dtype == dtype
        torch.testing.assert_close(a, b, **tol)
