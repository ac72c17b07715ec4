"""The returning loops' nominal models against the field, and what the supervisor makes of them."""

import dataclasses

import numpy as np
import pytest

from workbench.diagnosis.returning_loops import ReturningLoops
from workbench.errors import ConfigError
from workbench.loop import Observation
from workbench.physics import distributed
from workbench.physics.field import NOMINAL_FIELD

OUT = (3, 5)  # loops 4 and 6, zero-based


def _field_day(samples_out=200, samples_back=40, t_in=(175.0,)):
    """The nominal field (the distributed model, ten loops) from steady state, loops 4 and 6
    out from sample 1 for ``samples_out`` samples and back for ``samples_back``, its readings
    noise-free, the inlet cycling through ``t_in`` from then on; per sample k: (observation,
    the open loops' outlets, the returning loops' outlets). The valve states read at k hold
    over the sample that follows, and the flow read at k is what flowed since k − 1."""
    p, flow_loop = NOMINAL_FIELD, 0.5
    tf, tm = distributed.steady_state(p, 900.0, 175.0, 30.0, 10 * flow_loop)
    open_ = np.ones(p.n_loops, dtype=bool)
    obs = Observation(45000.0, float(tf[0, 0, -1]), 175.0, 900.0, 30.0, 10 * flow_loop, loops_open=10)
    rows = [(obs, None, None)]
    for k in range(1, samples_out + samples_back + 1):
        flow = flow_loop * open_.sum()
        step = distributed.advance(p, tf, tm, flow, 900.0, obs.t_in_c, 30.0, loop_open=open_)
        tf, tm, out = step.t_fluid_c, step.t_metal_c, step.output
        open_ = np.ones(p.n_loops, dtype=bool)
        open_[list(OUT)] = k > samples_out
        obs = Observation(45000.0 + 15.0 * k, float(out.t_out_c[0]), t_in[k % len(t_in)], 900.0, 30.0, flow,
                          loops_open=int(open_.sum()))
        rows.append((obs, np.delete(out.loop_t_out_c[0], OUT), out.loop_t_out_c[0, list(OUT)]))
    return rows


def test_the_models_follow_the_field_and_the_open_loops_are_solved_from_the_mix():
    """Two implementations: the nominal field's ten loops and the one-loop models, fed with
    the field's readings. Both are the same PDE on the same grid, started from the same
    steady profile, so they agree to rounding; the open loops' outlet then follows from
    the mix read to the fixed-point iteration's accuracy."""
    loops = ReturningLoops(NOMINAL_FIELD, 15.0)
    checked = 0
    for obs, open_c, ret_c in _field_day(t_in=(175.0, 171.0, 178.0)):
        loops.observe(obs)
        if loops.returning and not loops._opening:
            assert loops.returning_outlet_c() == pytest.approx(float(ret_c.mean()), abs=1e-9)
            assert loops.open_loops_outlet_c(obs.t_out_c) == pytest.approx(float(open_c.mean()), abs=1e-3)
            checked += 1
    assert checked == 39 and loops.returning == 2  # every sample back but the opening one
    assert loops.forecast_c(3)[0] == pytest.approx(loops.returning_outlet_c())
    loops.end_return()
    assert loops.modelled == 0 and np.isnan(loops.returning_outlet_c()) and np.isnan(loops.forecast_c(2)).all()


def test_in_the_sample_the_valves_open_the_mix_is_the_open_loops_outlet():
    loops = ReturningLoops(NOMINAL_FIELD, 15.0)
    for obs, _, _ in _field_day(samples_out=20, samples_back=1):
        loops.observe(obs)
    assert loops.returning == 2 and loops.open_loops_outlet_c(251.0) == 251.0


def test_the_forecast_holds_the_readings_and_warms_the_returning_loops():
    loops = ReturningLoops(NOMINAL_FIELD, 15.0)
    for obs, _, _ in _field_day(samples_out=200, samples_back=2):
        loops.observe(obs)
    f = loops.forecast_c(30)
    assert f.shape == (30,) and np.all(np.isfinite(f)) and f[-1] > f[0] + 50.0  # stagnant oil out, hot oil in


def test_nothing_is_modelled_without_loops_out_and_bad_settings_are_refused():
    loops = ReturningLoops(NOMINAL_FIELD, 15.0)
    for k in range(3):
        loops.observe(Observation(45000.0 + 15 * k, 255.0, 175.0, 900.0, 30.0, 5.0, loops_open=None))
    loops.observe(Observation(45045.0, 255.0, 175.0, 900.0, 30.0, 5.0, loops_open=10))  # more open: none was out
    assert loops.modelled == 0 and loops.returning == 0 and loops.open_loops_outlet_c(250.0) == 250.0
    with pytest.raises(ConfigError, match="sample_time_s"):
        ReturningLoops(NOMINAL_FIELD, 0.0)


@pytest.mark.parametrize("seed", [1, 3])
def test_on_realistic_plants_the_controller_gets_the_open_loops_outlet_and_the_dip_is_halved(seed):
    """paper-5.3 around its reconnection on two `realistic` draws (the two whose dip was
    deepest with the controller on its own model during the flush, 19 and 22 °C here): the
    outlet handed to the controller during the flush is within a few degrees of the open
    loops' true outlet, and the dip stays under half of the unprepared 32 °C."""
    from workbench.experiments.closed_loop import run_experiment
    from workbench.sim.plant_spec import PLANT_PRESETS
    from workbench.sim.scenarios import SCENARIOS

    around = dataclasses.replace(SCENARIOS["paper-5.3"], start="12:50", end="14:20")
    r = run_experiment(around, "nmpc-oc", seed=seed, diagnosis=True, plant=PLANT_PRESETS["realistic"])
    s = r.signals
    flushing = (s["ctrl_diag_flushing"] > 0).to_numpy().copy()
    opened = int(np.flatnonzero(np.diff(s["loops_open"].to_numpy()) > 0)[0]) + 1
    flushing[opened] = False  # the returning oil reaches the outlet from the next sample
    open_c = s[[f"loop{i}_t_out_c" for i in (1, 2, 3, 5, 7, 8, 9, 10)]].mean(axis=1).to_numpy()
    error = s["ctrl_diag_t_out_used_c"].to_numpy()[flushing] - open_c[flushing]
    assert flushing.sum() >= 20 and np.abs(error).max() < 5.0 and np.sqrt(np.mean(error ** 2)) < 2.0
    assert r.metrics["reconnection_dip_c"] <= 16.0
