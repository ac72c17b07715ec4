"""Run metrics on hand-made signal tables with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from workbench.sim.metrics import compute_metrics


def _frame(alarm, faults):
    n = len(alarm)
    return pd.DataFrame({
        "time_s": 15.0 * np.arange(n), "reference_c": 250.0, "t_out_true_c": 248.0, "power_w": 1e5,
        "flow_total_l_s": 6.0, "ctrl_diag_alarm": np.asarray(alarm, dtype=float), "faults": faults,
    })


def test_tracking_metrics_closed_form():
    m = compute_metrics(_frame([0] * 8, [""] * 8), 15.0, [])
    assert m["iae_c_h"] == pytest.approx(2.0 * 8 * 15 / 3600)
    assert m["rmse_c"] == pytest.approx(2.0)
    assert m["energy_mwh"] == pytest.approx(1e5 * 8 * 15 / 3.6e9)


def test_iae_at_the_flow_limits_closed_form():
    frame = _frame([0] * 6, [""] * 6)
    frame["flow_total_l_s"] = [2.0, 2.0, 6.0, 12.0, 7.0, 2.0 + 1e-3]
    frame["t_out_true_c"] = [240.0, 244.0, 248.0, 253.0, 250.0, 249.0]
    m = compute_metrics(frame, 15.0, [], flow_limits_l_s=(2.0, 12.0))
    assert m["iae_at_flow_limit_c_h"] == pytest.approx((10 + 6 + 3) * 15 / 3600)
    assert m["iae_c_h"] == pytest.approx((10 + 6 + 2 + 3 + 0 + 1) * 15 / 3600)
    assert "iae_at_flow_limit_c_h" not in compute_metrics(frame, 15.0, [])


def test_false_alarms_count_only_before_the_first_fault():
    # 4 fault-free samples (1 alarmed), then a fault (alarmed), then alarms that outlast it
    alarm = [0, 1, 0, 0, 1, 1, 1, 1]
    faults = ["", "", "", "", "sensor_offset:t_out_c", "sensor_offset:t_out_c", "", ""]
    m = compute_metrics(_frame(alarm, faults), 15.0, [])
    assert m["false_alarm_fraction"] == pytest.approx(1 / 4)
    assert m["fault_detected"] == 1.0


def test_a_fault_free_run_has_no_detection_figure():
    m = compute_metrics(_frame([0, 0, 1, 0], [""] * 4), 15.0, [])
    assert m["false_alarm_fraction"] == pytest.approx(0.25)
    assert math.isnan(m["fault_detected"])
    m = compute_metrics(_frame([0, 0, 0, 0], ["", "actuator_bias", "actuator_bias", ""]), 15.0, [])
    assert m["fault_detected"] == 0.0


def test_reconnection_metrics_by_hand():
    """Two of four loops come back at sample 2 with 80 °C oil into 250 °C: the mix as the
    valves open is (2·250 + 2·80)/4 = 165 °C, 85 °C below the set point; the outlet then dips
    to 230 °C and overshoots to 252 °C within the window."""
    t = np.arange(6) * 15.0
    t_out = np.array([250.0, 250.0, 250.0, 230.0, 252.0, 250.0])
    signals = pd.DataFrame({"time_s": t, "reference_c": 250.0, "t_out_true_c": t_out, "power_w": 1e6,
                            "flow_total_l_s": 6.0, "loops_open": [2, 2, 4, 4, 4, 4],
                            **{f"loop{i}_t_out_c": [250.0] * 6 for i in (1, 2)},
                            **{f"loop{i}_t_out_c": [80.0] * 6 for i in (3, 4)}})
    m = compute_metrics(signals, 15.0, [])
    assert m["reconnection_mix_dip_c"] == 85.0
    assert m["reconnection_dip_c"] == 20.0 and m["reconnection_overshoot_c"] == 2.0
    assert m["reconnection_iae_c_h"] == (20.0 + 2.0) * 15.0 / 3600.0
    assert "reconnection_dip_c" not in compute_metrics(signals.assign(loops_open=4), 15.0, [])
    # a programme raising the set point to 270 °C around the reconnection: the dips are taken
    # below the level the field is held to, 250 °C
    raised = compute_metrics(signals.assign(reference_c=[250.0, 270.0, 270.0, 270.0, 250.0, 250.0]), 15.0, [])
    assert raised["reconnection_dip_c"] == 20.0 and raised["reconnection_mix_dip_c"] == 85.0
