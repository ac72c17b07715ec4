"""Random faults: one of every kind of the library, with random onset, size and duration.

Examples
--------
>>> import numpy as np
>>> fault = random_fault(np.random.default_rng(1), 43200.0, 48600.0, kinds=("actuator_bias",))
>>> type(fault).__name__, 0.8 <= abs(fault.offset_l_s) <= 2.0
('ActuatorBias', True)
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from workbench.errors import ConfigError
from workbench.fault_kinds import FAULT_KINDS
from workbench.physics.field import N_LOOPS
from workbench.sim import faults as F

__all__ = ["FAULTED_READINGS", "random_fault"]

#: The readings a random sensor fault may hit.
FAULTED_READINGS = ("t_out_c", "t_in_c", "irradiance_w_m2", "flow_l_s")


def random_fault(rng: np.random.Generator, start_s: float, end_s: float,
                 kinds: Sequence[str] = ("none", *FAULT_KINDS), earliest_onset_s: float = 1200.0) -> F.Fault | None:
    """One random fault in the window [``start_s``, ``end_s``] [s of day] of a kind drawn from
    ``kinds``, or None if "none" is drawn.

    By default every kind and "none" are equally likely (a fault-free case one in twelve).
    The onset is ``earliest_onset_s`` (default 20 min) after the start at the earliest and
    30 min before the end at the latest, and the fault lasts 10–25 min; windows shorter than
    50 min scale these down.
    """
    if not (math.isfinite(earliest_onset_s) and 0.0 <= earliest_onset_s <= 1800.0):
        raise ConfigError(f"earliest_onset_s must be in 0 to 1800 s, got {earliest_onset_s!r}")
    kind = rng.choice(list(kinds))
    if kind == "none":
        return None
    f = min(1.0, (end_s - start_s) / 3000.0)
    if f <= 0:
        raise ConfigError(f"random_fault needs end_s > start_s, got {start_s!r}, {end_s!r}")
    onset = float(rng.uniform(start_s + earliest_onset_s * f, end_s - 1800 * f))
    duration = float(rng.uniform(600 * f, 1500 * f))
    sig = str(rng.choice(FAULTED_READINGS))
    scale = {"t_out_c": 1.0, "t_in_c": 1.0, "irradiance_w_m2": 10.0, "flow_l_s": 0.1}[sig]
    sign = float(rng.choice([-1.0, 1.0]))
    common = {"start_s": onset, "duration_s": duration}
    if kind == "sensor_offset":
        return F.SensorOffset(signal=sig, offset=sign * scale * float(rng.uniform(5, 15)), **common)
    if kind == "sensor_drift":
        return F.SensorDrift(signal=sig, rate_per_h=sign * scale * float(rng.uniform(20, 60)), **common)
    if kind == "sensor_stuck":
        return F.SensorStuck(signal=sig, **common)
    if kind == "sensor_noise_burst":
        return F.SensorNoiseBurst(signal=sig, std=scale * float(rng.uniform(2, 5)), seed=int(rng.integers(1 << 30)),
                                  **common)
    if kind == "sensor_dropout":
        return F.SensorDropout(signal=sig, **common)
    if kind == "actuator_bias":
        return F.ActuatorBias(offset_l_s=sign * float(rng.uniform(0.8, 2.0)), **common)
    if kind == "actuator_gain_loss":
        return F.ActuatorGainLoss(gain=float(rng.uniform(0.6, 0.85)), **common)
    if kind == "actuator_stuck":
        return F.ActuatorStuck(**common)
    if kind == "loop_disconnection":
        loops = tuple(int(i) for i in rng.choice(np.arange(1, N_LOOPS + 1), size=int(rng.integers(1, 3)),
                                                 replace=False))
        return F.LoopDisconnection(loops=loops, **common)
    if kind == "optical_efficiency_loss":
        return F.OpticalEfficiencyLoss(factor=float(rng.uniform(0.6, 0.85)), **common)
    if kind == "inlet_perturbation":
        return F.InletPerturbation(magnitude_c=sign * float(rng.uniform(20, 50)), **common)
    raise ConfigError(f"unknown fault kind {kind!r}; known: {['none', *FAULT_KINDS]}")
