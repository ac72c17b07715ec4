"""Physics and numerics of the field simulator."""

import dataclasses

import numpy as np
import pytest

from workbench.physics import oil
from workbench.physics.field import CALIBRATED_OPTICAL_EFFICIENCY, N_LOOPS, FieldParameters
from workbench.physics.steady_state import calibrate_optical_efficiency, steady_state_flow_l_s, steady_state_outlet_c
from workbench.sim.field import AcurexField

ANCHOR = dict(irradiance_w_m2=920.0, t_in_c=185.0, t_amb_c=25.0)


def run_to_steady(field: AcurexField, flow: float, samples: int = 80, **kw) -> float:
    out = None
    for _ in range(samples):
        out = field.step(flow, **kw)
    return float(out.t_out_c[0])


def test_geometry_matches_design_values():
    p = FieldParameters()
    assert np.isclose(p.fluid_area_m2, 5.07e-4, rtol=2e-3)
    assert np.isclose(p.metal_area_m2, 2.48e-4, rtol=2e-3)
    assert np.isclose(p.loop_volume_m3 * 1000, 87.0, rtol=0.01)  # 87 l per loop (docs/physics.md)


def test_calibration_point_is_met(lumped_calibration_point):
    ref = lumped_calibration_point
    q = steady_state_flow_l_s(FieldParameters(), ref["irradiance_w_m2"], ref["t_in_c"], ref["t_amb_c"], ref["t_out_c"])
    assert q == pytest.approx(ref["flow_total_l_s"], rel=1e-3)  # n0 is kept to four digits
    assert calibrate_optical_efficiency() == pytest.approx(CALIBRATED_OPTICAL_EFFICIENCY, abs=1e-4)


def test_simulator_steady_state_matches_analytic_energy_balance():
    p = FieldParameters()
    f = AcurexField(p, t_init_c=185.0)
    t_out = run_to_steady(f, 7.0, **ANCHOR)
    t_exact = steady_state_outlet_c(p, 920.0, 185.0, 25.0, 7.0)
    assert abs((t_out - 185.0) / (t_exact - 185.0) - 1) < 0.01
    # and the collected power equals absorbed minus losses integrated over the field (1 %)
    out = f.step(7.0, **ANCHOR)
    tm = f.t_metal_c[0]
    absorbed = p.optical_efficiency * p.aperture_width_m * 920.0 * p.dx_m * tm.size
    lost = (p.aperture_width_m * oil.thermal_loss_coefficient_w_m2_k(tm, 25.0) * (tm - 25.0)).sum() * p.dx_m
    passive = (p.passive_loss_w_m_k * (f.t_fluid_c[0, :, p.n_active_cells:] - 25.0)).sum() * p.dx_m
    assert out.power_w[0] == pytest.approx(absorbed - lost - passive, rel=0.01)


def test_grid_convergence_halving_cells():
    outs = []
    for dx in (2.0, 1.0):
        p = dataclasses.replace(FieldParameters(), cell_length_m=dx)
        f = AcurexField(p)
        f.set_steady_state(920.0, 185.0, 25.0, 7.0)
        outs.append(run_to_steady(f, 7.0, samples=40, **ANCHOR))
    assert abs(outs[0] - outs[1]) < 0.1


def _inlet_step_response(p: FieldParameters, q_total: float) -> tuple[np.ndarray, np.ndarray]:
    f = AcurexField(p, t_init_c=150.0)
    t = np.arange(1, 201) * 5.0
    y = np.array([f.step(q_total, 0.0, 200.0, 150.0, dt_s=5.0).t_out_c[0] for _ in t])
    return t, y


def test_inlet_front_travels_at_wall_corrected_residence_time():
    # No sun: an inlet step travels the active tube at v·Cf/(Cf+Cm) (the wall takes its share
    # of the heat, closed form for fast exchange) and the passive pipe at v.
    p = FieldParameters()
    q_total = 5.0
    t, y = _inlet_step_response(p, q_total)
    t50 = np.interp(175.0, y, t)
    v = q_total / p.n_loops / 1000 / p.fluid_area_m2
    c_metal = p.metal_density_kg_m3 * p.metal_heat_capacity_j_kg_k * p.metal_area_m2
    c_fluid = oil.volumetric_heat_capacity_j_m3_k(175.0) * p.fluid_area_m2
    expected = p.active_length_m / v * (1 + c_metal / c_fluid) + p.n_passive_cells * p.dx_m / v
    assert t50 == pytest.approx(expected, rel=0.03)
    # the front's spread (10–90 %) is physical (finite wall exchange), not numerical: it
    # changes by under 5 % when the cells are halved
    t_fine, y_fine = _inlet_step_response(dataclasses.replace(p, cell_length_m=1.0), q_total)
    rise = np.interp(195.0, y, t) - np.interp(155.0, y, t)
    rise_fine = np.interp(195.0, y_fine, t_fine) - np.interp(155.0, y_fine, t_fine)
    assert abs(rise / rise_fine - 1) < 0.05


def test_flow_step_settles_in_about_one_residence_time():
    p = FieldParameters()
    f = AcurexField(p)
    f.set_steady_state(900.0, 180.0, 25.0, 5.0)
    before = steady_state_outlet_c(p, 900.0, 180.0, 25.0, 5.0)
    after = steady_state_outlet_c(p, 900.0, 180.0, 25.0, 7.0)
    t = np.arange(1, 201) * 5.0
    y = np.array([f.step(7.0, 900.0, 180.0, 25.0, dt_s=5.0).t_out_c[0] for _ in t])
    frac = (before - y) / (before - after)
    residence = p.loop_volume_m3 / (0.7e-3)
    t50 = np.interp(0.5, frac, t)
    assert 0.7 * residence < t50 < 1.4 * residence
    assert abs(frac[-1] - 1) < 0.01


def test_disconnecting_two_loops_at_constant_pump_flow_lowers_outlet():
    p = FieldParameters()
    f = AcurexField(p)
    f.set_steady_state(850.0, 180.0, 25.0, 6.0)
    t_all = run_to_steady(f, 6.0, samples=5, irradiance_w_m2=850.0, t_in_c=180.0, t_amb_c=25.0)
    open_ = np.ones(10, dtype=bool)
    open_[[3, 5]] = False
    t_fault = run_to_steady(f, 6.0, samples=60, irradiance_w_m2=850.0, t_in_c=180.0, t_amb_c=25.0, loop_open=open_)
    assert t_fault < t_all - 5.0
    # the stagnant loops cool, and flushing them on reconnection dips the outlet further
    assert np.all(f.t_fluid_c[0, [3, 5], -1] < t_fault)


def test_batch_equals_one_by_one():
    """A field's trajectory does not depend on the batch: identical to the same field alone.

    The flows span the range where the CFL condition asks for more sub-steps than the
    minimum, so the batch mixes fields with different sub-step counts.
    """
    rng = np.random.default_rng(3)
    b = 4
    irr = rng.uniform(500, 950, (30, b))
    flow = rng.uniform(3, 14, (30, b))
    batch = AcurexField(batch_size=b, t_init_c=170.0)
    singles = [AcurexField(t_init_c=170.0) for _ in range(b)]
    counts = set()
    for k in range(30):
        ob = batch.step(flow[k], irr[k], 180.0, 25.0)
        for i, s in enumerate(singles):
            os_ = s.step(flow[k, i], irr[k, i], 180.0, 25.0)
            counts.add(s.substeps_last)
            assert os_.t_out_c[0] == ob.t_out_c[i]
    assert len(counts) > 1
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(s.t_fluid_c[0], batch.t_fluid_c[i])
        np.testing.assert_array_equal(s.t_metal_c[0], batch.t_metal_c[i])


def test_bad_inputs_are_rejected_with_the_field_named():
    f = AcurexField()
    with pytest.raises(ValueError, match="irradiance_w_m2"):
        f.step(5.0, float("nan"), 180.0, 25.0)
    with pytest.raises(ValueError, match="flow_total_l_s"):
        f.step(-1.0, 800.0, 180.0, 25.0)
    with pytest.raises(ValueError, match="t_in_c"):
        f.step(5.0, 800.0, np.inf, 25.0)
    with pytest.raises(ValueError, match="cell_length_m"):
        FieldParameters(cell_length_m=0.0)
    with pytest.raises(ValueError, match="not reachable"):
        steady_state_flow_l_s(FieldParameters(), 50.0, 185.0, 25.0, 300.0)


def test_array_program_matches_the_plain_reference_scheme(monkeypatch):
    """The cell-major, in-place, blocked and threaded sub-steps compute what the plain
    formulation of the same scheme computes (tests/physics/reference_substeps.py), to 1e-9 °C
    over 200 samples of varying flow, sun, inlet, closed loops and soiled optics."""
    import reference_substeps
    from workbench.physics import field_kernel, field_substeps

    rng = np.random.default_rng(7)
    b, n = 24, 200
    flow = rng.uniform(2.0, 12.0, (n, b))
    irr = rng.uniform(0.0, 950.0, (n, b))
    t_in = rng.uniform(150.0, 200.0, (n, b))
    loop_open = np.ones((b, N_LOOPS), dtype=bool)
    loop_open[3, [2, 7]] = False
    optics = rng.uniform(0.8, 1.0, (b, N_LOOPS))
    loss = rng.uniform(0.6, 1.6, (b, N_LOOPS))
    monkeypatch.setattr(field_substeps, "BLOCK_CELLS", 3000)  # several blocks, shared by threads
    monkeypatch.setenv(field_kernel.KERNEL_ENV, "numpy")
    fast = AcurexField(batch_size=b, t_init_c=160.0)
    plain = AcurexField(batch_size=b, t_init_c=160.0)
    for k in range(n):
        out_fast = fast.step(flow[k], irr[k], t_in[k], 25.0, loop_open=loop_open, optical_factor=optics,
                             heat_loss_factor=loss)
        with monkeypatch.context() as m:
            m.setattr(field_substeps, "integrate", reference_substeps.integrate)
            out_plain = plain.step(flow[k], irr[k], t_in[k], 25.0, loop_open=loop_open, optical_factor=optics,
                                   heat_loss_factor=loss)
    np.testing.assert_allclose(out_fast.t_out_c, out_plain.t_out_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.t_fluid_c, plain.t_fluid_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.t_metal_c, plain.t_metal_c, rtol=0, atol=1e-9)


def test_batch_of_256_equals_one_by_one_to_1e_9():
    """Fields of every sub-step count in one batch of 256 (threads and blocks at the
    default sizes) against the same fields one by one."""
    rng = np.random.default_rng(11)
    b, n = 256, 12
    flow = rng.uniform(2.0, 12.0, (n, b))
    irr = rng.uniform(300.0, 950.0, (n, b))
    batch = AcurexField(batch_size=b, t_init_c=170.0)
    for k in range(n):
        batch.step(flow[k], irr[k], 180.0, 25.0)
    for i in rng.choice(b, size=6, replace=False):
        single = AcurexField(t_init_c=170.0)
        for k in range(n):
            single.step(flow[k, i], irr[k, i], 180.0, 25.0)
        np.testing.assert_allclose(single.t_fluid_c[0], batch.t_fluid_c[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(single.t_metal_c[0], batch.t_metal_c[i], rtol=0, atol=1e-9)


def test_advance_leaves_the_given_state_unchanged_even_for_one_loop():
    """A one-loop field of a batch of one (whose cell-major view is already contiguous)."""
    from workbench.physics import distributed

    params = dataclasses.replace(FieldParameters(), n_loops=1)
    tf, tm = distributed.uniform_state(params, 1, 200.0)
    before = tf.copy(), tm.copy()
    distributed.advance(params, tf, tm, flow_total_l_s=0.6, irradiance_w_m2=900.0, t_in_c=180.0, t_amb_c=25.0)
    np.testing.assert_array_equal(tf, before[0])
    np.testing.assert_array_equal(tm, before[1])


def test_the_steady_flow_by_secant_steps_equals_the_bracketed_root():
    """The steady flow is found by secant steps from the energy balance's guess; against
    scipy's bracketed root of the same outlet function it agrees to 1e-6 l/s, and an
    unreachable outlet is still refused."""
    from scipy.optimize import brentq

    from workbench.errors import ConfigError
    from workbench.physics.field import NOMINAL_FIELD

    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(12):
        irr, t_in, t_out = rng.uniform(400.0, 1000.0), rng.uniform(140.0, 190.0), rng.uniform(220.0, 290.0)
        try:
            q = steady_state_flow_l_s(NOMINAL_FIELD, irr, t_in, 25.0, t_out)
        except ConfigError:
            continue
        ref = brentq(lambda x: steady_state_outlet_c(NOMINAL_FIELD, irr, t_in, 25.0, x) - t_out, 0.5, 60.0,
                     xtol=1e-9, rtol=1e-12)
        assert q == pytest.approx(ref, abs=1e-6)
        checked += 1
    assert checked >= 8
    with pytest.raises(ConfigError, match="not reachable"):
        steady_state_flow_l_s(NOMINAL_FIELD, 50.0, 180.0, 25.0, 290.0)
