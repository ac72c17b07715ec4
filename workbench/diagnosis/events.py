"""What the supervisor reports: the isolated classes, the events of a sample, its diagnosis.

Examples
--------
>>> Event("inlet step") is Event.INLET_STEP
True
>>> Diagnosis().fault_class in CLASSES
True
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

__all__ = ["CLASSES", "Event", "Diagnosis"]

#: Isolated classes (codes logged as floats in ``diag_class``).
CLASSES = ("none", "sensor_offset:t_out_c", "sensor_offset:t_in_c", "actuator", "parameter", "sensor:flow_l_s",
           "sensor_stuck:t_out_c", "sensor_missing:t_out_c")


class Event(enum.Enum):
    """What the supervisor noticed in a sample."""

    INLET_STEP = "inlet step"
    INLET_CLEARED = "inlet cleared"
    INLET_STEP_WITHDRAWN = "inlet step withdrawn"
    OUTLET_STEP = "outlet step"
    OUTLET_STEP_WITHDRAWN = "outlet step withdrawn"
    OUTLET_CLEARED = "outlet cleared"
    OUTLET_BIAS_WITHDRAWN = "outlet bias withdrawn"
    PUMP_NOT_RESPONDING = "pump not responding"
    LOOPS_DISCONNECTED = "loops disconnected"
    LOOPS_RECONNECTED = "loops reconnected"


@dataclass
class Diagnosis:
    """The supervisor's view after a sample.

    Attributes
    ----------
    fault_class : str
        One of :data:`CLASSES`.
    alarm : bool
        A fault is isolated (the class is not "none").
    bias_t_out_c, bias_t_in_c : float
        Sensor biases subtracted from the outlet and inlet readings [°C].
    residuals : dict
        The residuals of the sample.
    events : list of Event
        What happened in the sample.
    """

    fault_class: str = "none"
    alarm: bool = False
    bias_t_out_c: float = 0.0
    bias_t_in_c: float = 0.0
    residuals: dict[str, float] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
