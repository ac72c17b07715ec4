"""The compiled field kernel against the numpy array program of the same scheme, and how the
plant chooses between them."""

import tempfile

import numpy as np
import pytest

from workbench.errors import ConfigError
from workbench.physics import field_kernel, field_substeps, field_torch
from workbench.physics.field import NOMINAL_FIELD, N_LOOPS, FieldParameters
from workbench.sim.field import AcurexField

needs_kernel = pytest.mark.skipif(not field_kernel.available(), reason="no C compiler to build the field kernel")


def _random_sample(rng, b, p=NOMINAL_FIELD, loss=True):
    nc, na = p.n_active_cells + p.n_passive_cells, p.n_active_cells
    tf = rng.uniform(150.0, 300.0, (b, p.n_loops, nc))
    tm = tf[..., :na] + rng.uniform(0.0, 20.0, (b, p.n_loops, na))
    shape = (b, p.n_loops)
    args = dict(velocity_m_s=rng.uniform(0.0, 1.6, shape), n_sub=rng.integers(15, 19, b),
                absorbed_w_m=rng.uniform(0.0, 900.0, shape), q_ht_m3_s=rng.uniform(1e-4, 1e-3, shape),
                t_in_c=rng.uniform(150.0, 200.0, b), t_amb_c=rng.uniform(5.0, 35.0, b), dt_s=15.0,
                heat_loss_factor=rng.uniform(0.6, 1.5, shape) if loss else None)
    return tf, tm, args


@needs_kernel
@pytest.mark.parametrize("loss", [True, False])
def test_kernel_equals_the_array_program_field_by_field(loss):
    """Each field of a batch (sub-step counts 15–18 mixed, losses per loop or nominal) against
    the array program run on that field alone: the same operations in the same order, so the
    same numbers (1e-12 °C; bit for bit where the C library's expm1 is numpy's)."""
    rng = np.random.default_rng(5)
    tf, tm, args = _random_sample(rng, 24, loss=loss)
    before = tf.copy(), tm.copy()
    fused_tf, fused_tm = field_kernel.integrate(NOMINAL_FIELD, tf, tm, **args)
    np.testing.assert_array_equal(tf, before[0])  # the given state is not changed
    np.testing.assert_array_equal(tm, before[1])
    for i in range(24):
        one = {k: (v[i:i + 1] if isinstance(v, np.ndarray) else v) for k, v in args.items()}
        ref_tf, ref_tm = field_substeps.integrate(NOMINAL_FIELD, tf[i:i + 1], tm[i:i + 1], **one)
        np.testing.assert_allclose(fused_tf[i:i + 1], ref_tf, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fused_tm[i:i + 1], ref_tm, rtol=0, atol=1e-12)


def test_the_decay_series_is_expm1_to_rounding():
    """exp(x) − 1 from the Taylor series against numpy's expm1 over |x| < 1e-2, the range the
    integrators take it on (a few ulp at most), and exact at zero."""
    x = np.concatenate([np.linspace(-1e-2, 1e-2, 20001), -np.geomspace(1e-12, 1e-2, 2000)])
    series = field_substeps.expm1_series(x.copy())
    np.testing.assert_allclose(series, np.expm1(x), rtol=4.5e-16, atol=0)
    assert field_substeps.expm1_series(np.array([0.0]))[0] == 0.0


def test_the_series_limit_bounds_every_cells_decay_exponent():
    """Below the limit, |decay| / ρf·Cf·Af < 1e-2 at every temperature of the fits' range."""
    from workbench.physics.oil import CORRELATION_RANGE_C, volumetric_heat_capacity_j_m3_k
    p = NOMINAL_FIELD
    t = np.linspace(*CORRELATION_RANGE_C, 2001)
    rho_c_a = volumetric_heat_capacity_j_m3_k(t) * p.fluid_area_m2
    limit = field_substeps.series_decay_limit(p)
    assert np.all(limit / rho_c_a < 1e-2 + 1e-15)
    assert limit / rho_c_a.min() == pytest.approx(1e-2, rel=1e-9)  # the bound is reached, not loose


@pytest.mark.parametrize("integrator", ["c", "torch"])
def test_losses_beyond_the_series_limit_take_expm1_in_every_integrator(integrator):
    """Passive losses large enough (factor 20) for expm1 on some loops and not others: the
    kernel and the torch path take the same branch per loop as the array program."""
    if integrator == "c" and not field_kernel.available():
        pytest.skip("no C compiler to build the field kernel")
    rng = np.random.default_rng(11)
    tf, tm, args = _random_sample(rng, 4)
    args["heat_loss_factor"][:, ::2] = 20.0
    half_step = 0.5 * args["dt_s"] / args["n_sub"]
    decay = 2.0 * NOMINAL_FIELD.passive_loss_w_m_k * half_step[:, None] * args["heat_loss_factor"]
    series = decay < field_substeps.series_decay_limit(NOMINAL_FIELD)
    assert series.any() and not series.all()
    ref = field_substeps.integrate(NOMINAL_FIELD, tf, tm, **args)
    run = field_kernel.integrate if integrator == "c" else lambda *a, **k: field_torch.integrate(*a, **k, device="cpu")
    got = run(NOMINAL_FIELD, tf, tm, **args)
    np.testing.assert_allclose(got[0], ref[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[1], ref[1], rtol=0, atol=1e-12)


@needs_kernel
def test_the_baseline_build_equals_the_multiversioned_one(tmp_path, monkeypatch):
    """The kernel built without its AVX-512 / AVX2 variants gives the same bits as the one
    the loader picked (element-wise IEEE operations at any vector width)."""
    import ctypes
    monkeypatch.setenv("WORKBENCH_CACHE_DIR", str(tmp_path))
    baseline = field_kernel._load((field_kernel.NO_CLONES_FLAG,))
    rng = np.random.default_rng(12)
    tf, tm, args = _random_sample(rng, 5)
    picked = field_kernel.integrate(NOMINAL_FIELD, tf, tm, **args)
    monkeypatch.setattr(field_kernel, "_library", lambda: baseline)
    plain = field_kernel.integrate(NOMINAL_FIELD, tf, tm, **args)
    assert isinstance(baseline, ctypes.CDLL)
    np.testing.assert_array_equal(picked[0], plain[0])
    np.testing.assert_array_equal(picked[1], plain[1])


@needs_kernel
def test_kernel_on_other_grids_and_without_passive_losses():
    """A one-loop field with 4-m cells and no passive-pipe loss, and a field whose one
    sub-step takes the whole sample."""
    rng = np.random.default_rng(9)
    for p, n_sub in ((FieldParameters(n_loops=1, cell_length_m=4.0, passive_loss_w_m_k=0.0), None),
                     (FieldParameters(max_substep_s=20.0), np.array([1, 1, 1]))):
        tf, tm, args = _random_sample(rng, 3, p)
        if n_sub is not None:
            args["n_sub"] = n_sub
            args["velocity_m_s"] = np.full((3, p.n_loops), 0.05)
        fused = field_kernel.integrate(p, tf, tm, **args)
        ref = field_substeps.integrate(p, tf, tm, **args)
        np.testing.assert_allclose(fused[0], ref[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(fused[1], ref[1], rtol=0, atol=1e-12)


@needs_kernel
def test_a_closed_loop_day_of_the_plant_is_the_same_with_either_integrator(monkeypatch):
    """100 samples of a batch of six fields with closed loops, soiled optics, worn insulation
    and uneven flow shares, the plant stepped by the kernel and by the array program."""
    rng = np.random.default_rng(2)
    b, n = 6, 100
    flow, irr = rng.uniform(2.0, 12.0, (n, b)), rng.uniform(0.0, 950.0, (n, b))
    loop_open = np.ones((b, N_LOOPS), dtype=bool)
    loop_open[1, [0, 5]] = False
    extras = dict(loop_open=loop_open, optical_factor=rng.uniform(0.8, 1.0, (b, N_LOOPS)),
                  heat_loss_factor=rng.uniform(0.7, 1.4, (b, N_LOOPS)), flow_share=rng.uniform(0.9, 1.1, (b, N_LOOPS)))
    outlets = {}
    for kernel in ("c", "numpy"):
        monkeypatch.setenv(field_kernel.KERNEL_ENV, kernel)
        field = AcurexField(batch_size=b, t_init_c=160.0)
        outlets[kernel] = np.array([field.step(flow[k], irr[k], 180.0, 25.0, **extras).t_out_c for k in range(n)])
    np.testing.assert_allclose(outlets["c"], outlets["numpy"], rtol=0, atol=1e-9)


def test_kernel_choice_is_validated(monkeypatch):
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "fortran")
    with pytest.raises(ConfigError, match="WORKBENCH_FIELD_KERNEL.*'fortran'"):
        field_kernel.selected()
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "numpy")
    assert field_kernel.selected() == "numpy"


@pytest.fixture
def fresh_kernel(monkeypatch, tmp_path):
    """The kernel as in a new process with an empty cache in tmp_path."""
    monkeypatch.setenv("WORKBENCH_CACHE_DIR", str(tmp_path))
    field_kernel._library.cache_clear()
    field_kernel._warn_fallback.cache_clear()
    yield tmp_path
    monkeypatch.undo()
    field_kernel._library.cache_clear()
    field_kernel._warn_fallback.cache_clear()


def test_without_a_compiler_auto_falls_back_with_a_warning_and_c_is_an_error(fresh_kernel, monkeypatch):
    monkeypatch.setenv("CC", str(fresh_kernel / "no-such-compiler"))
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "auto")
    with pytest.warns(RuntimeWarning, match="numpy array program"):
        assert field_kernel.selected() == "numpy"
    fallback = AcurexField(batch_size=2).step([6.0, 8.0], 900.0, 180.0, 25.0).t_out_c  # the plant still runs
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "numpy")
    np.testing.assert_array_equal(fallback, AcurexField(batch_size=2).step([6.0, 8.0], 900.0, 180.0, 25.0).t_out_c)
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "c")
    with pytest.raises(ConfigError, match="could not be built"):
        field_kernel.selected()


@needs_kernel
def test_the_kernel_is_built_once_into_the_cache(fresh_kernel):
    assert field_kernel.available()
    built = sorted(p.name for p in fresh_kernel.iterdir())
    assert len(built) == 1 and built[0].startswith("field_kernel-") and built[0].endswith(".so")
    field_kernel._library.cache_clear()
    stamp = (fresh_kernel / built[0]).stat().st_mtime_ns
    assert field_kernel.available()
    assert (fresh_kernel / built[0]).stat().st_mtime_ns == stamp  # loaded, not rebuilt


@pytest.mark.parametrize("loss", [True, False])
def test_torch_integrator_equals_the_array_program(loss):
    """The torch path (on the CPU here: float64, the same operations) against the array
    program on a batch of mixed sub-step counts, to 1e-12 °C."""
    rng = np.random.default_rng(8)
    tf, tm, args = _random_sample(rng, 7, loss=loss)
    on_torch = field_torch.integrate(NOMINAL_FIELD, tf, tm, **args, device="cpu")
    ref = field_substeps.integrate(NOMINAL_FIELD, tf, tm, **args)
    for got, want in zip(on_torch, ref):
        assert got.shape == want.shape and got.dtype == np.float64
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_the_plant_on_the_torch_integrator(monkeypatch):
    """``WORKBENCH_FIELD_KERNEL=torch`` steps the plant on ``WORKBENCH_FIELD_DEVICE``; a device
    the machine lacks is refused with the variable named."""
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "torch")
    monkeypatch.setenv(field_torch.DEVICE_ENV, "cpu")
    out_torch = AcurexField(batch_size=2, t_init_c=170.0).step([6.0, 9.0], 900.0, 180.0, 25.0).t_out_c
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "numpy")
    out_numpy = AcurexField(batch_size=2, t_init_c=170.0).step([6.0, 9.0], 900.0, 180.0, 25.0).t_out_c
    np.testing.assert_allclose(out_torch, out_numpy, rtol=0, atol=1e-12)
    monkeypatch.setenv(field_torch.DEVICE_ENV, "no-such-device")
    with pytest.raises(ConfigError, match="WORKBENCH_FIELD_DEVICE.*no-such-device"):
        field_torch.plant_device()


@needs_kernel
def test_an_unwritable_cache_falls_back_to_the_users_temporary_directory(fresh_kernel, monkeypatch):
    """A cache path that cannot be a directory (here a file) leaves the build to a directory
    of this user's own in the temporary directory."""
    blocked = fresh_kernel / "not-a-directory"
    blocked.write_text("")
    monkeypatch.setenv("WORKBENCH_CACHE_DIR", str(blocked))
    monkeypatch.setattr(tempfile, "tempdir", str(fresh_kernel / "tmp"))
    (fresh_kernel / "tmp").mkdir()
    assert field_kernel.available()
    built = list((fresh_kernel / "tmp").glob("workbench-cache-*/field_kernel-*.so"))
    assert len(built) == 1
    assert oct(built[0].parent.stat().st_mode & 0o777) == "0o700"
