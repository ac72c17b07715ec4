"""The dual UKF (paper eqs. 8–11) on data from a known NSSNN."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from workbench.errors import ConfigError
from workbench.estimation.dual_ukf import PRESETS, DualUKF, DualUKFConfig, preset
from workbench.model.nssnn import NSSNN, NSSNNConfig, unflatten
from workbench.model.stability import model_bound

CFG = NSSNNConfig()
T = 3000
NOISE = 0.01


@pytest.fixture(scope="module")
def teacher_data():
    teacher = NSSNN(CFG, seed=5)
    with torch.no_grad():
        teacher.W_A.copy_(torch.tensor([[0.7, 0.05], [-0.05, 0.6]]))
        teacher.W_E.mul_(2.0)
    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-1.5, 1.5, T // 20 + 1), 20)[:T, None]
    x = torch.zeros(2, dtype=torch.float64)
    ys = []
    with torch.no_grad():
        for k in range(T):
            ys.append(teacher.output(x).numpy() + rng.normal(0, NOISE, 1))
            x = teacher.step(x, torch.tensor(u[k]))
    return teacher, u, np.array(ys)


def free_run(model: NSSNN, u: np.ndarray, n: int = 600) -> np.ndarray:
    x = torch.zeros(2, dtype=torch.float64)
    out = []
    with torch.no_grad():
        for k in range(n):
            out.append(model.output(x).item())
            x = model.step(x, torch.tensor(u[k]))
    return np.array(out)


def perturbed_student(teacher: NSSNN) -> NSSNN:
    student = NSSNN(CFG, seed=5)
    noise = 0.05 * torch.randn(CFG.n_weights, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    student.load_flat_weights(teacher.flat_weights() + noise)
    return student


def config() -> DualUKFConfig:
    return DualUKFConfig(p_ww0=5e-3, mu=0.9986, q_x=1e-4, r_output=1e-2, alpha=1e-3)


def test_recovers_a_known_model_and_keeps_it_stable(teacher_data):
    teacher, u, ys = teacher_data
    student = perturbed_student(teacher)
    ref = free_run(teacher, u)
    error_before = np.sqrt(np.mean((free_run(student, u) - ref) ** 2))
    f = DualUKF(student, config())
    f.initialise(torch.tensor(ys[0]))
    innovations = []
    for k in range(1, T):
        e = f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
        innovations.append(abs(e.innovation.item()))
        assert model_bound(student) < 1.0
        assert torch.all(torch.linalg.eigvalsh(f.wf.P) > 0) and torch.all(torch.linalg.eigvalsh(f.xf.P) > 0)
    error_after = np.sqrt(np.mean((free_run(student, u) - ref) ** 2))
    # weights recovered up to a change of state coordinates: the input–output map converges
    assert error_after < 0.25 * error_before
    # and the one-step prediction error falls to the measurement noise
    late = np.mean(innovations[-500:])
    assert late < 1.5 * NOISE * np.sqrt(2 / np.pi) and late < np.mean(innovations[:100])  # E|n| = σ√(2/π)
    assert torch.equal(student.theta.detach(), f.theta)


def test_frozen_filter_leaves_weights_untouched(teacher_data):
    teacher, u, ys = teacher_data
    student = perturbed_student(teacher)
    f = DualUKF(student, config())
    f.initialise(torch.tensor(ys[0]))
    for k in range(1, 50):
        f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    f.freeze()
    theta, P = f.theta.clone(), f.wf.P.clone()
    xs = []
    for k in range(50, 150):
        e = f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
        assert not e.adapting
        xs.append(e.x)
    assert torch.equal(f.theta, theta) and torch.equal(student.theta.detach(), theta) and torch.equal(f.wf.P, P)
    assert not torch.equal(xs[0], xs[-1])  # the state filter kept running
    f.unfreeze()
    f.step(torch.tensor(ys[150]), torch.tensor(u[149]))
    assert not torch.equal(f.theta, theta)


def test_input_output_adaptation_moves_only_W_B_and_W_C(teacher_data):
    """``adapted="input-output"``: the weight filter holds the weights of W_B and W_C only;
    the dynamics stay the student's. With all weights adapted every matrix moves."""
    teacher, u, ys = teacher_data
    student = perturbed_student(teacher)
    before = unflatten(student.flat_weights().detach().clone(), CFG)
    f = DualUKF(student, replace(config(), adapted="input-output"))
    assert f.wf.x.numel() == CFG.n_states * CFG.n_inputs + CFG.n_outputs * CFG.n_states
    f.initialise(torch.tensor(ys[0]))
    for k in range(1, 200):
        f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    after = unflatten(f.theta, CFG)
    for name in before:
        assert torch.equal(before[name], after[name]) == (name not in ("W_B", "W_C")), name
    assert torch.equal(student.flat_weights().detach(), f.theta)  # the model carries the adapted weights
    f.reset_weights(torch.cat([m.reshape(-1) for m in before.values()]))
    assert torch.equal(f.theta, torch.cat([m.reshape(-1) for m in before.values()]))
    everything = DualUKF(perturbed_student(teacher), config())
    everything.initialise(torch.tensor(ys[0]))
    for k in range(1, 50):
        everything.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    moved = unflatten(everything.theta, CFG)
    assert all(not torch.equal(before[n], moved[n]) for n in before)
    with pytest.raises(ValueError, match="adapted"):
        DualUKFConfig(adapted="dynamics")


def test_missing_measurement_is_skipped_and_flagged(teacher_data):
    teacher, u, ys = teacher_data
    f = DualUKF(perturbed_student(teacher), config())
    theta = f.theta.clone()
    e = f.step(torch.tensor([float("nan")]), torch.tensor(u[0]))
    assert e.skipped and not e.adapting and np.isnan(e.innovation.item()) and f.skipped == 1
    assert torch.equal(f.theta, theta)
    with pytest.raises(ValueError, match="input u"):
        f.step(torch.tensor(ys[1]), torch.tensor([float("inf")]))


def test_paper_presets():
    assert (PRESETS["paper-5.1"].p_xx0, PRESETS["paper-5.1"].p_ww0, PRESETS["paper-5.1"].mu) == (1.0, 5e-3, 0.9986)
    assert (PRESETS["paper-5.2"].p_ww0, PRESETS["paper-5.2"].mu) == (2e-3, 0.9987)
    assert preset("paper-5.2", mu=0.99).mu == 0.99
    with pytest.raises(ValueError, match="preset"):
        preset("paper-6")
    with pytest.raises(ValueError, match="mu"):
        DualUKFConfig(mu=1.5)


def test_settle_holds_the_weights_while_the_state_filter_settles(teacher_data):
    teacher, u, ys = teacher_data
    f = DualUKF(perturbed_student(teacher), DualUKFConfig(**{**config().__dict__, "settle_samples": 5}))
    for start in (0, 200):  # initialise() restarts the hold
        f.initialise(torch.tensor(ys[start]))
        theta = f.theta.clone()
        xs = []
        for k in range(start + 1, start + 5):  # samples 2..5 after the initialising one
            e = f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
            assert not e.adapting
            xs.append(e.x)
        assert torch.equal(f.theta, theta) and not torch.equal(xs[0], xs[-1])
        e = f.step(torch.tensor(ys[start + 5]), torch.tensor(u[start + 4]))
        assert e.adapting and not torch.equal(f.theta, theta)
        for k in range(start + 6, start + 200):
            f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    with pytest.raises(ValueError, match="settle_samples must be an integer >= 0, got -1"):
        DualUKFConfig(settle_samples=-1)


def test_settling_keeps_a_right_model_from_learning_its_initial_state_error(teacher_data):
    """The teacher's own weights, the filter started 1.0 off the first output (100 × the
    noise): adapting from the first sample, the weights absorb part of that error and the
    model's input–output map moves away from the truth; held while the state settles, they
    move about half as far (measured: 0.0067 against 0.0033)."""
    teacher, u, ys = teacher_data
    ref = free_run(teacher, u)
    errors = {}
    for settle in (0, 20):
        student = NSSNN(CFG, seed=5)
        student.load_flat_weights(teacher.flat_weights())
        f = DualUKF(student, DualUKFConfig(**{**config().__dict__, "settle_samples": settle}))
        f.initialise(torch.tensor(ys[0]) + 1.0)
        for k in range(1, 300):
            f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
        errors[settle] = np.sqrt(np.mean((free_run(student, u) - ref) ** 2))
    assert errors[20] < 0.7 * errors[0]


def _data_with_optics(teacher: NSSNN, u: np.ndarray, eta: float) -> np.ndarray:
    """The teacher's noisy outputs when its (sun-proportional) input reaches it times ``eta``."""
    rng = np.random.default_rng(3)
    x = torch.zeros(2, dtype=torch.float64)
    ys = []
    with torch.no_grad():
        for k in range(T):
            ys.append(teacher.output(x).numpy() + rng.normal(0, NOISE, 1))
            x = teacher.step(x, torch.tensor(eta * u[k]))
    return np.array(ys)


@pytest.mark.parametrize("eta_true", [0.8, 1.0, 1.2])
def test_optics_mode_recovers_the_optical_factor_and_keeps_the_weights(teacher_data, eta_true):
    """``adapted="optics"``: on the teacher's own field with its input scaled by η, the filter
    finds η (the weights, right already, stay exactly as they are)."""
    teacher, u, _ = teacher_data
    ys = _data_with_optics(teacher, u, eta_true)
    model = NSSNN(CFG, seed=5)
    model.load_flat_weights(teacher.flat_weights())
    theta = model.flat_weights().detach().clone()
    f = DualUKF(model, replace(config(), adapted="optics", p_ww0=1e-2), sun_inputs=(0,))
    assert f.wf.x.numel() == 1 and f.optics_factor == 1.0
    f.initialise(torch.tensor(ys[0]))
    for k in range(1, T // 3):
        f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    assert f.optics_factor == pytest.approx(eta_true, abs=0.005)
    assert torch.equal(f.theta, theta) and torch.equal(model.flat_weights().detach(), theta)
    assert f.input_gains.tolist() == [f.optics_factor]


def test_optics_reset_keeps_a_share_of_the_learnt_factor(teacher_data):
    teacher, u, _ = teacher_data
    ys = _data_with_optics(teacher, u, 0.8)
    f = DualUKF(copy_of(teacher), replace(config(), adapted="optics", p_ww0=1e-2), sun_inputs=(0,))
    f.initialise(torch.tensor(ys[0]))
    for k in range(1, 600):
        f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    eta = f.optics_factor
    f.reset_parameters(keep=0.25)
    assert f.optics_factor == pytest.approx(1.0 + 0.25 * (eta - 1.0), rel=1e-15)
    assert f.wf.P.tolist() == [[1e-2]]
    with pytest.raises(ValueError, match="reset_parameters"):  # a misuse of the API, not a setting
        f.reset_weights(f.theta)


def test_weight_reset_keeps_a_share_of_the_learnt_weights(teacher_data):
    """``reset_parameters(keep)`` in the weight modes: θ0 + keep·(θ − θ0), the weights the
    filter started from plus a share of what it learnt, and Pww(0)."""
    teacher, u, ys = teacher_data
    student = perturbed_student(teacher)
    start = student.flat_weights().detach().clone()
    f = DualUKF(student, config())
    f.initialise(torch.tensor(ys[0]))
    for k in range(1, 100):
        f.step(torch.tensor(ys[k]), torch.tensor(u[k - 1]))
    learnt = f.theta - start
    f.reset_parameters(keep=0.5)
    np.testing.assert_allclose(f.theta.numpy(), (start + 0.5 * learnt).numpy(), rtol=0, atol=1e-15)
    assert torch.equal(student.flat_weights().detach(), f.theta)
    assert torch.equal(f.wf.P, config().p_ww0 * torch.eye(CFG.n_weights, dtype=torch.float64))


def test_optics_mode_needs_the_sun_inputs(teacher_data):
    teacher, _, _ = teacher_data
    with pytest.raises(ConfigError, match="sun_inputs"):
        DualUKF(copy_of(teacher), replace(config(), adapted="optics"))
    with pytest.raises(ConfigError, match=r"sun_inputs must be distinct input positions in 0..0, got \[1\]"):
        DualUKF(copy_of(teacher), replace(config(), adapted="optics"), sun_inputs=(1,))
    # the weight modes do not use them; the model's output is unchanged by a gain of one
    assert DualUKF(copy_of(teacher), config()).input_gains.tolist() == [1.0]


def copy_of(model: NSSNN) -> NSSNN:
    twin = NSSNN(CFG, seed=5)
    twin.load_flat_weights(model.flat_weights())
    return twin


def test_optics_free_run_sees_the_inputs_times_the_factor(teacher_data):
    """``predict_outputs`` of an optics filter is the weights' free run over g(η̂) ⊙ u."""
    teacher, u, _ = teacher_data
    f = DualUKF(copy_of(teacher), replace(config(), adapted="optics"), sun_inputs=(0,))
    f.initialise(torch.tensor([0.3]))
    f.wf.x = torch.tensor([0.7], dtype=torch.float64)
    g = DualUKF(copy_of(teacher), config())
    g.initialise(torch.tensor([0.3]))
    future = torch.tensor(u[:12])
    assert torch.equal(f.predict_outputs(future), g.predict_outputs(0.7 * future))
