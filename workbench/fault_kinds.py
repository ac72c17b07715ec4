"""The kinds of fault the workbench knows: the vocabulary shared by the fault injector of
the simulated world and the isolation classes of the diagnosis.

Examples
--------
>>> len(FAULT_KINDS), FAULT_KINDS[0]
(11, 'sensor_offset')
"""

from __future__ import annotations

__all__ = ["FAULT_KINDS", "SENSOR_FAULT_KINDS"]

#: Faults of one instrument (their labels add the signal: ``sensor_offset:t_out_c``).
SENSOR_FAULT_KINDS = ("sensor_offset", "sensor_drift", "sensor_stuck", "sensor_noise_burst", "sensor_dropout")

#: Every fault kind, in a fixed order: sensors, the pump (actuator), the plant's parameters
#: and the process.
FAULT_KINDS = (*SENSOR_FAULT_KINDS, "actuator_bias", "actuator_gain_loss", "actuator_stuck",
               "loop_disconnection", "optical_efficiency_loss", "inlet_perturbation")
