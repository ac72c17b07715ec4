"""The distributed field-model residual (workbench.diagnosis.field_model)."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.diagnosis.field_model import READINGS, FieldModelConfig, FieldModelResidual
from workbench.diagnosis.field_model import field_model_residuals as _residuals
from workbench.physics.field import NOMINAL_FIELD


def field_model_residuals(readings, config=None):
    """The residual of the nominal field's model."""
    return _residuals(NOMINAL_FIELD, readings, config)
from workbench.sim.field import AcurexField


def _plant_run(n: int = 80, optical_factor: float = 1.0, onset: int = 1000) -> dict[str, np.ndarray]:
    """Noise-free readings of the 10-loop plant under flow steps and a cloud, shaped (1, n)."""
    k = np.arange(n)
    flow = np.where(k < 30, 6.0, 4.5)  # total flow delivered over [k, k+1] [l/s]
    irr = 850.0 - 500.0 * ((k > 40) & (k < 55))  # a cloud passage [W/m²]
    t_in, t_amb = 180.0 + 0.05 * k, np.full(n, 30.0)
    plant = AcurexField(batch_size=1)
    plant.set_steady_state(irr[0], t_in[0], t_amb[0], flow[0])
    t_out = [float(plant.t_fluid_c[0, 0, -1])]
    for i in range(n - 1):
        factor = np.full(10, optical_factor if i >= onset else 1.0)
        t_out.append(float(plant.step(flow[i], irr[i], t_in[i], t_amb[i], optical_factor=factor).t_out_c[0]))
    # the flow meter at k reads what the pump delivered since k-1
    flow_read = np.concatenate([flow[:1], flow[:-1]])
    rows = {"t_out_c": np.array(t_out), "flow_l_s": flow_read, "flow_total_cmd_l_s": flow, "irradiance_w_m2": irr,
            "t_in_c": t_in, "t_amb_c": t_amb}
    return {name: v[None, :] for name, v in rows.items()}


def test_the_residual_of_the_fault_free_plant_is_zero_to_rounding():
    # the ten loops are identical and share the sun: one loop with a tenth of the flow is
    # the same PDE on the same grid, so the residual is the rounding error only
    res = field_model_residuals(_plant_run(), FieldModelConfig(bias_gain=0.0))
    assert np.max(np.abs(res)) < 1e-9


def test_an_optical_loss_shows_as_a_negative_residual_within_the_residence_time():
    res = field_model_residuals(_plant_run(optical_factor=0.8, onset=20))[0]
    assert np.max(np.abs(res[:21])) < 1e-9
    # about 20 % less heat on a rise of about 80 °C, reached within the ~2 min residence time
    assert res[35] < -8.0
    # the bias tracker (gain 0.01) absorbs it only slowly
    assert res[-1] < -0.5 * abs(res[35])


def test_the_clipped_bias_step_keeps_a_fault_out_of_the_bias_in_closed_form():
    # an outlet reading 20 °C high over samples 20..59 on the noise-free plant: the residual
    # exceeds c = 1 °C throughout, so the bias climbs by g·c = 0.01 °C per sample, and after
    # the fault the residual is the 40 steps taken, decaying by (1 − g) per sample
    run = _plant_run()
    k = np.arange(run["t_out_c"].shape[1])
    faulty = (k >= 20) & (k < 60)
    run["t_out_c"] = run["t_out_c"] + 20.0 * faulty
    res = field_model_residuals(run)[0]
    np.testing.assert_allclose(res[faulty], 20.0 - 0.01 * (k[faulty] - 20), atol=1e-8)
    np.testing.assert_allclose(res[60:], -0.40 * 0.99 ** (k[60:] - 60), atol=1e-8)
    assert np.max(np.abs(res[:20])) < 1e-9
    # unclipped, the tracker takes up a third of the fault and shows it after it has cleared
    unclipped = field_model_residuals(run, FieldModelConfig(bias_step_limit_c=float("inf")))[0]
    np.testing.assert_allclose(unclipped[faulty], 20.0 * 0.99 ** (k[faulty] - 20), atol=1e-8)
    assert unclipped[60] < -6.0


def test_batched_runs_equal_runs_alone_and_stepping_equals_the_whole_run_function():
    a, b = _plant_run(), _plant_run(optical_factor=0.7, onset=10)
    both = field_model_residuals({n: np.concatenate([a[n], b[n]]) for n in READINGS})
    assert np.array_equal(both[0], field_model_residuals(a)[0])
    assert np.array_equal(both[1], field_model_residuals(b)[0])
    observer = FieldModelResidual(NOMINAL_FIELD, 1)
    stepped = [observer.step(*(b[n][0, k] for n in READINGS))[0] for k in range(b["t_out_c"].shape[1])]
    assert np.array_equal(np.array(stepped), both[1])


def test_a_missing_outlet_gives_zero_and_a_missing_flow_reading_takes_the_command():
    run = _plant_run()
    lost = {n: v.copy() for n, v in run.items()}
    lost["t_out_c"][0, 50] = np.nan
    res = field_model_residuals(lost, FieldModelConfig(bias_gain=0.0))
    assert res[0, 50] == 0.0 and np.max(np.abs(res)) < 1e-9
    # the command at k-1 is what the pump delivered over [k-1, k] here (no rate limit)
    lost = {n: v.copy() for n, v in run.items()}
    lost["flow_l_s"][0, 31] = np.nan
    res = field_model_residuals(lost, FieldModelConfig(bias_gain=0.0))
    assert np.max(np.abs(res)) < 1e-9
    # missing sun, inlet and ambient readings hold the last valid value: no NaN comes out
    lost = {n: v.copy() for n, v in run.items()}
    for name in ("irradiance_w_m2", "t_in_c", "t_amb_c"):
        lost[name][0, 60:63] = np.nan
    assert np.all(np.isfinite(field_model_residuals(lost)))


def test_bad_input_names_the_field_or_reading():
    run = _plant_run(n=5)
    with pytest.raises(ValueError, match="missing readings.*t_amb_c"):
        field_model_residuals({n: v for n, v in run.items() if n != "t_amb_c"})
    with pytest.raises(ValueError, match="one \\(B, K\\) shape"):
        field_model_residuals({**run, "t_in_c": run["t_in_c"][:, :3]})
    bad = {**run, "t_out_c": np.full((1, 5), np.nan)}
    with pytest.raises(ValueError, match="first readings must be finite"):
        field_model_residuals(bad)
    with pytest.raises(ValueError, match="bias_gain"):
        FieldModelConfig(bias_gain=1.0)
    with pytest.raises(ValueError, match="bias_step_limit_c"):
        FieldModelConfig(bias_step_limit_c=float("nan"))
    with pytest.raises(ValueError, match="bias_step_limit_c"):
        FieldModelConfig(bias_step_limit_c=0.0)
    with pytest.raises(ValueError, match="cell_length_m"):
        FieldModelConfig(cell_length_m=float("nan"))
