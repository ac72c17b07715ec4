"""The preparation of an announced reconnection and the stagnant oil it estimates."""

import dataclasses
import math

import numpy as np
import pytest

from workbench.diagnosis.reconnection_preheat import ReconnectionPreheat
from workbench.errors import ConfigError
from workbench.loop import Observation
from workbench.physics import distributed
from workbench.physics.field import NOMINAL_FIELD
from workbench.physics.stagnant_pipe import stagnant_pipe_c
from workbench.sim.scenarios import SCENARIOS, Scenario
from workbench.signals import clock_s

T_REC = clock_s("13:53")


def test_stagnant_pipe_agrees_with_the_distributed_model():
    """Two implementations: the field's PDE with a loop closed (no flow, no sun) and the
    scalar cooling law, after 47 min, at the loop's last passive cell."""
    p = NOMINAL_FIELD
    tf, tm = distributed.steady_state(p, 900.0, 170.0, 30.0, 7.0)
    start = float(tf[0, 0, -1])
    closed = np.ones(p.n_loops, dtype=bool)
    closed[0] = False
    for _ in range(188):
        step = distributed.advance(p, tf, tm, 7.0, 900.0, 170.0, 30.0, loop_open=closed)
        tf, tm = step.t_fluid_c, step.t_metal_c
    assert stagnant_pipe_c(start, 30.0, 188 * 15.0) == pytest.approx(float(tf[0, 0, -1]), abs=0.1)


def test_stagnant_pipe_closed_form_at_constant_heat_capacity():
    """Over a few kelvin the heat capacity is constant: T − Ta decays as exp(−Up t/(ρ Cf Af))."""
    from workbench.physics.oil import volumetric_heat_capacity_j_m3_k

    p, t = NOMINAL_FIELD, 600.0
    rate = p.passive_loss_w_m_k / (p.fluid_area_m2 * float(volumetric_heat_capacity_j_m3_k(30.5)))
    assert stagnant_pipe_c(31.0, 30.0, t) == pytest.approx(30.0 + math.exp(-rate * t), abs=1e-4)
    with pytest.raises(ConfigError, match="duration_s"):
        stagnant_pipe_c(200.0, 30.0, -1.0)


def _obs(t_s, loops_open, nxt=None, t_out_c=255.0, flow=4.0):
    return Observation(t_s, t_out_c, 170.0, 900.0, 30.0, flow, loops_open=loops_open, loops_open_next=nxt)


def _preheat(**kw):
    args = dict(n_loops=10, sample_time_s=15.0, dip_c=10.0, max_c=288.0, lead_s=240.0, hold_s=300.0)
    return ReconnectionPreheat(**{**args, **kw})


def test_the_raise_follows_the_mix_formula_from_the_lead_on_and_the_preview_sees_its_fall():
    pre = _preheat()
    assert pre.reference(_obs(T_REC - 3000, 8), 255.0) == 255.0  # two loops go out at 255 °C
    ahead = np.full(16, 255.0)
    np.testing.assert_array_equal(pre.reference(_obs(T_REC - 300, 8, (T_REC, 10)), ahead), ahead)  # before the lead
    stagnant = stagnant_pipe_c(255.0, 30.0, 3000.0)
    target = (255.0 - 10.0 - 0.2 * stagnant) / 0.8
    np.testing.assert_allclose(pre.reference(_obs(T_REC - 200, 8, (T_REC, 10)), ahead), target, rtol=1e-12)
    assert pre.raise_c == pytest.approx(target - 255.0, rel=1e-12)
    flush_s = NOMINAL_FIELD.loop_volume_m3 / (4.0 / 10 / 1000.0)  # one loop volume at 0.4 l/s per loop
    out = pre.reference(_obs(T_REC + flush_s, 10), np.full(21, 255.0))
    np.testing.assert_allclose(out, 255.0 + (target - 255.0) * (1.0 - np.arange(21) * 15.0 / 300.0), rtol=1e-12)


def test_the_raise_is_capped_never_lowers_and_falls_back_after_the_flush():
    pre = _preheat(max_c=270.0)
    pre.reference(_obs(T_REC - 3000, 8), 255.0)
    assert pre.reference(_obs(T_REC - 60, 8, (T_REC, 10)), 255.0) == 270.0
    assert pre.reference(_obs(T_REC - 45, 8, (T_REC, 10)), 290.0) == 290.0  # above the target: left alone
    flush_s = NOMINAL_FIELD.loop_volume_m3 / (4.0 / 10 / 1000.0)
    assert pre.reference(_obs(T_REC + 15, 10), 255.0) == 270.0  # the stagnant oil is flushing
    half = pre.reference(_obs(T_REC + flush_s + 150, 10), 255.0)
    assert half == pytest.approx(262.5)  # half way down the 300-s fall
    assert pre.reference(_obs(T_REC + flush_s + 301, 10), 255.0) == 255.0


@pytest.mark.parametrize("case", ["no loops out", "not a reconnection", "too early", "switched off"])
def test_nothing_is_raised_without_an_announced_reconnection_of_loops_that_are_out(case):
    pre = _preheat(lead_s=0.0) if case == "switched off" else _preheat()
    if case != "no loops out":
        pre.reference(_obs(T_REC - 3000, 8), 255.0)
    nxt = {"not a reconnection": (T_REC, 8), "too early": (T_REC + 600, 10)}.get(case, (T_REC, 10))
    assert pre.reference(_obs(T_REC - 60, 8 if case != "no loops out" else 10, nxt), np.full(4, 255.0)) is not None
    assert pre.raise_c == 0.0


def test_a_scenario_announces_its_valve_plan_and_checks_it():
    s = SCENARIOS["paper-5.3"]
    assert s.next_valve_operation(clock_s("13:00")) == (T_REC, 10) and s.next_valve_operation(T_REC) is None
    assert Scenario.from_dict(s.to_dict()) == s
    data = s.to_dict()
    for plan, match in (([["13:53", -1]], "count"), ([["13:53", 10], ["13:00", 10]], "increase"),
                        ([[13, 10]], "valve_plan")):
        with pytest.raises(ConfigError, match=match):
            Scenario.from_dict({**data, "valve_plan": plan})
    with pytest.raises(ConfigError, match="loops_open_next"):
        Observation(0.0, 250.0, 180.0, 900.0, 28.0, 6.0, loops_open_next=(0.0, -2))


def test_the_runner_tells_the_agents_of_the_plan_and_refuses_more_loops_than_the_field_has():
    from workbench.experiments.closed_loop import run_experiment

    seen = []

    class _Record:
        name = "record"

        def step(self, observation, reference_c):
            from workbench.loop import ControlAction

            seen.append(observation.loops_open_next)
            return ControlAction(0.6)

    short = dataclasses.replace(SCENARIOS["paper-5.3"], start="13:52", end="13:55")
    run_experiment(short, _Record())
    assert seen[0] == (T_REC, 10) and seen[-1] is None
    with pytest.raises(ConfigError, match="more loops"):
        run_experiment(dataclasses.replace(short, valve_plan=(("13:53", 11),)), _Record())


def test_only_a_controller_with_its_own_outlet_model_is_prepared_for():
    """pi-ff's integral lags a falling raise (it overshoots after the flush): the supervisor
    does not raise its set point; the neural MPC's it does."""
    from workbench.experiments.closed_loop import run_experiment

    around = dataclasses.replace(SCENARIOS["paper-5.3"], start="13:40", end="13:56")
    for name, raised in (("pi-ff", False), ("nmpc-oc", True)):
        s = run_experiment(around, name, seed=0, diagnosis=True).signals
        assert bool((s["ctrl_diag_preheat_c"] > 0).any()) == raised, name


class _Forecast:
    """A returning loops' forecast given as numbers."""

    def __init__(self, values):
        self.values = np.asarray(values, dtype=float)

    def forecast_c(self, n_samples):
        return np.resize(self.values, n_samples)  # repeated where shorter


def test_once_the_loops_are_back_the_raise_holds_the_mix_at_the_set_point_a_minute_late():
    """With the returning loops' outlet T_r known, the open loops' set point is the one that
    puts the mix at r, (r − 0.2 T_r)/0.8, each entry with T_r of one minute (4 samples)
    earlier; when T_r is no longer known (the flush over) the raise ends for good."""
    pre = _preheat(follow_delay_s=60.0)
    pre.reference(_obs(T_REC - 3000, 8), 255.0)
    pre.reference(_obs(T_REC - 200, 8, (T_REC, 10)), np.full(8, 255.0))
    ret = np.linspace(150.0, 240.0, 8)
    r = np.full(8, 255.0)
    r[-1] = 300.0  # above the target: left alone
    out = pre.reference(_obs(T_REC + 15, 10), r, returning=_Forecast(ret))
    used = np.concatenate([np.full(4, ret[0]), ret])[:8]
    expected = np.maximum(r, np.minimum(288.0, (255.0 - 0.2 * used) / 0.8))
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    assert out[-1] == 300.0 and pre.raise_c == pytest.approx((255.0 - 0.2 * 150.0) / 0.8 - 255.0)
    assert pre.reference(_obs(T_REC + 30, 10), 255.0, returning=_Forecast([np.nan])) == 255.0 and pre.raise_c == 0.0
    assert pre.reference(_obs(T_REC + 45, 10), 255.0, returning=_Forecast([150.0])) == 255.0
