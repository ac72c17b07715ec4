"""What the diagnosing supervisor logs each sample: the ``diag_*``, ``res_*`` and ``cusum_*``
columns of a run's signals (:class:`~workbench.diagnosis.supervisor.Supervisor` adds them to
its controller's action info, which the runner logs with the prefix ``ctrl_``).

Examples
--------
>>> from workbench.diagnosis.detectors import Cusum
>>> from workbench.diagnosis.events import Diagnosis
>>> from workbench.diagnosis.open_loops import OpenLoops
>>> from workbench.diagnosis.residuals import RESIDUALS
>>> from workbench.diagnosis.self_calibration import FlowCalibration
>>> from workbench.diagnosis.supervisor_config import SupervisorConfig
>>> from workbench.loop import ControlAction, Observation
>>> obs = Observation(43200.0, 250.0, 180.0, 900.0, 28.0, 6.0)
>>> cols = supervisor_columns(Diagnosis(), ControlAction(0.6), obs, {k: 0.0 for k in RESIDUALS}, False,
...                           pump_error_l_s=0.0, loops=OpenLoops(10, 8, 4.0), out_of_range=False,
...                           flow_calibration=FlowCalibration(0.1, sample_time_s=15.0),
...                           cusum={"energy": Cusum(SupervisorConfig().energy)})
>>> cols["diag_alarm"], cols["diag_t_out_used_c"], cols["cusum_energy"]
(0.0, 250.0, 0.0)
"""

from __future__ import annotations

from workbench.diagnosis.detectors import Cusum
from workbench.diagnosis.events import CLASSES, Diagnosis
from workbench.diagnosis.open_loops import OpenLoops
from workbench.diagnosis.residuals import RESIDUALS
from workbench.diagnosis.self_calibration import FlowCalibration
from workbench.loop import ControlAction, Observation

__all__ = ["supervisor_columns"]


def supervisor_columns(d: Diagnosis, action: ControlAction, corrected: Observation, res: dict[str, float],
                       own_estimate: bool, *, pump_error_l_s: float, loops: OpenLoops, out_of_range: bool,
                       flow_calibration: FlowCalibration, cusum: dict[str, Cusum],
                       preheat_c: float = 0.0) -> dict[str, float]:
    """The supervisor's log of one sample: its diagnosis ``d`` (alarm, class, sensor biases),
    the readings it used (``corrected``; the controller's own outlet estimate when
    ``own_estimate``), the pump error [l/s], the open loops, the raise of the set point
    around a reconnection [°C], the flow meter's calibration, the residuals ``res`` and the
    CUSUM statistics."""
    return {
        "diag_alarm": float(d.alarm),
        "diag_class": float(CLASSES.index(d.fault_class)),
        "diag_bias_t_out_c": d.bias_t_out_c,
        "diag_bias_t_in_c": d.bias_t_in_c,
        "diag_t_out_used_c": action.info.get("y_filt_c", float("nan")) if own_estimate else corrected.t_out_c,
        "diag_t_in_used_c": corrected.t_in_c,
        "diag_pump_error_l_s": pump_error_l_s,
        "diag_focus": action.focus,
        "diag_loops_open": float(loops.loops_open),
        "diag_flushing": float(loops.flushing),
        "diag_preheat_c": preheat_c,
        "diag_out_of_range": float(out_of_range),
        "diag_flow_meter_gain": flow_calibration.gain,
        "diag_flow_meter_offset_l_s": flow_calibration.offset_l_s,
        "res_flow_calibrated_l_s": res.get("flow_calibrated_l_s", 0.0),
        **{f"res_{k}": res[k] for k in RESIDUALS},
        **{f"cusum_{k}": v.statistic for k, v in cusum.items()},
    }
