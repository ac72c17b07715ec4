import numpy as np
import pytest

from workbench.physics.pump import PumpConfig
from workbench.sim.pump import Pump
from workbench.signals import SIGNALS
from workbench.sim.sensors import SensorSpec, SensorSuite, SensorSuiteConfig

TRUE = {"t_out_c": 250.0, "t_in_c": 180.0, "irradiance_w_m2": 900.0, "t_amb_c": 25.0, "flow_l_s": 6.0}


def test_noise_statistics_bias_and_quantisation():
    cfg = SensorSuiteConfig(t_out_c=SensorSpec(noise_std=0.5, bias=1.0))
    s = SensorSuite(cfg, np.random.default_rng(0))
    x = np.array([s.measure(TRUE)["t_out_c"] for _ in range(4000)])
    assert abs(x.mean() - 251.0) < 0.05 and abs(x.std() - 0.5) < 0.03
    q = SensorSuite(SensorSuiteConfig(t_in_c=SensorSpec(quantum=0.5)), np.random.default_rng(0))
    assert q.measure({**TRUE, "t_in_c": 180.3})["t_in_c"] == 180.5
    noiseless = SensorSuite(SensorSuiteConfig.noiseless()).measure(TRUE)
    assert noiseless == TRUE and set(noiseless) == set(SIGNALS)


def test_pump_saturates_and_rate_limits():
    pump = Pump(PumpConfig(max_rate_l_s2=0.2), initial_l_s=5.0)
    out = pump.step(20.0, 15.0)
    assert out.flow_total_l_s == pytest.approx(8.0) and out.saturated and out.rate_limited
    out = pump.step(20.0, 15.0)
    assert out.flow_total_l_s == 11.0
    out = pump.step(20.0, 15.0)
    assert out.flow_total_l_s == 12.0 and out.saturated and not out.rate_limited
    with pytest.raises(ValueError, match="command_total_l_s"):
        pump.step(float("nan"), 15.0)
    with pytest.raises(ValueError, match="max_total_l_s"):
        PumpConfig(min_total_l_s=5.0, max_total_l_s=4.0)


@pytest.mark.parametrize("command_l_s, saturated", [(2.0, True), (1.0, True), (12.0, True), (15.0, True),
                                                    (2.01, False), (6.0, False), (11.99, False)])
def test_a_flow_at_either_pump_limit_counts_as_saturated(command_l_s, saturated):
    """Asked for exactly its 2 l/s minimum or 12 l/s maximum (what a controller that clips its
    own command asks for), the pump sits at a limit as much as when asked for more."""
    pump = Pump(PumpConfig(min_total_l_s=2.0, max_total_l_s=12.0, max_rate_l_s2=10.0), initial_l_s=6.0)
    assert pump.step(command_l_s, 15.0).saturated is saturated


def test_pump_saturated_fraction_counts_both_limits():
    import pandas as pd

    from workbench.sim.metrics import compute_metrics

    n = 8
    flow = np.array([2.0, 2.0, 6.0, 6.0, 12.0, 12.0, 12.0, 6.0])
    pump = Pump(PumpConfig(min_total_l_s=2.0, max_total_l_s=12.0, max_rate_l_s2=10.0), initial_l_s=6.0)
    saturated = [pump.step(q, 15.0).saturated for q in flow]
    signals = pd.DataFrame({"time_s": 15.0 * np.arange(n), "reference_c": 250.0, "t_out_true_c": 250.0,
                            "power_w": 1e5, "flow_total_l_s": flow, "pump_saturated": saturated})
    assert compute_metrics(signals, 15.0, [])["pump_saturated_fraction"] == pytest.approx(5 / 8)
