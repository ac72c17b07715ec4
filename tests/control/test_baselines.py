import math

import pytest

from workbench.errors import DivergenceError
from workbench.loop import ControlAction, Observation
from workbench.control.baselines import FeedforwardConfig, PIFeedforward, PIFeedforwardConfig
from workbench.sim.field import AcurexField


def obs(t_out: float, irr: float = 900.0, t_in: float = 180.0, t=0.0) -> Observation:
    return Observation(time_s=t, t_out_c=t_out, t_in_c=t_in, irradiance_w_m2=irr, t_amb_c=25.0, flow_l_s=6.0)


def test_feedforward_inverts_the_lumped_balance_by_hand():
    # η0S·I − Hl·(T̄ − Ta) = q·∫ρc dT at the anchor, computed by hand:
    # 1322·920 − 1050·(222.5 − 25) = 1 008 865 W; ∫_{185}^{260} ρc dT = 146.499 MJ/m³
    q = FeedforwardConfig().flow_total_l_s(260.0, 920.0, 185.0, 25.0)
    assert q == pytest.approx(1008865.0 / 146.499172155e6 * 1000, rel=1e-9)
    assert FeedforwardConfig().flow_total_l_s(260.0, 0.0, 185.0, 25.0) == 0.0


def test_pi_ff_removes_steady_error_on_the_pde_plant():
    field = AcurexField()
    field.set_steady_state(850.0, 180.0, 25.0, 6.0)
    ctrl = PIFeedforward()
    y = float(field.t_fluid_c[0, 0, -1])
    for k in range(240):  # one hour
        u = ctrl.step(obs(y, 850.0, 180.0, 15.0 * k), 255.0).flow_per_loop_l_s
        assert 0.2 <= u <= 1.2
        y = float(field.step(10 * u, 850.0, 180.0, 25.0).t_out_c[0])
    assert abs(y - 255.0) < 0.2  # integral action cancels the feedforward's model mismatch


def test_anti_windup_holds_integral_when_flow_saturates():
    ctrl = PIFeedforward(PIFeedforwardConfig())
    for k in range(200):  # far too little sun for 290 °C: flow pinned at its minimum
        a = ctrl.step(obs(200.0, 150.0), 290.0)
    assert a.flow_per_loop_l_s == 0.2 and a.info["saturated"] == 1.0
    assert abs(ctrl.integral_c) < 1e-9  # it never integrated into the limit


def test_missing_reading_falls_back_and_bad_reference_rejected():
    ctrl = PIFeedforward()
    ctrl.step(obs(250.0), 255.0)
    a = ctrl.step(obs(float("nan")), 255.0)
    assert math.isfinite(a.flow_per_loop_l_s)
    with pytest.raises(ValueError, match="reference_c"):
        ctrl.step(obs(250.0), float("inf"))
    with pytest.raises(DivergenceError, match="flow_per_loop_l_s"):
        ControlAction(float("nan"))
    with pytest.raises(ValueError, match="no finite t_out_c"):
        PIFeedforward().step(obs(float("nan")), 250.0)


@pytest.mark.parametrize("count", [-1, 2.5, float("nan"), True, "8"])
def test_a_bad_count_of_open_loops_names_the_field(count):
    with pytest.raises(ValueError, match="Observation.loops_open"):
        Observation(0.0, t_out_c=250.0, t_in_c=180.0, irradiance_w_m2=900.0, t_amb_c=28.0, flow_l_s=6.0, loops_open=count)
