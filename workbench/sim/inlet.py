"""The ``real`` inlet model: the tank's wobble and its occasional switch drops.

The field's inlet is the bottom of the thermocline storage tank. On the logged ACUREX days
(three days, 14.6 hours at about 40 s sampling) the inlet does not follow a smooth ramp:

- it **wobbles**: about the 20-minute running median it moves with a standard deviation of
  1.2–1.4 °C (days 1 and 2; 3.8 °C on day 3, which holds the drop below) and a sample-to-sample
  correlation of 0.94–0.96 at 40 s, a correlation time of about 650 s — modelled as a
  first-order (Ornstein–Uhlenbeck) process of those figures;
- it **drops** when the operators switch the tank: once in the 14.6 hours, the inlet fell
  80 °C (172.7 to 92.8 °C) in 4 minutes and came back with a time constant of about 8 minutes.
  Drops come as a Poisson process of that rate (one per :data:`DROP_EVERY_H` hours), each of
  a depth between half and all of the observed one and fall and recovery times within ±50 %
  of the observed ones.

``docs/plants.md`` gives the measurement. With one observed drop, the depth and duration
distributions are an assumption centred on it.

Examples
--------
>>> import numpy as np
>>> t = np.arange(0.0, 3600.0, 15.0)
>>> t_in = real_inlet_c(np.full(t.size, 180.0), t, np.random.default_rng(0))
>>> bool(np.all(np.abs(t_in - 180.0) < 100.0)), t_in.shape
(True, (240,))
"""

from __future__ import annotations

import numpy as np

__all__ = ["WOBBLE_STD_C", "WOBBLE_CORRELATION_S", "DROP_EVERY_H", "DROP_DEPTH_C", "DROP_FALL_S",
           "DROP_RECOVERY_S", "real_inlet_c"]

#: Standard deviation of the wobble [°C] (logged days 1 and 2).
WOBBLE_STD_C = 1.3
#: Its correlation time [s] (lag-one correlation 0.94 at 40 s).
WOBBLE_CORRELATION_S = 650.0
#: Mean time between tank-switch drops [h] (one in the 14.6 logged hours).
DROP_EVERY_H = 14.6
#: Depth [°C], fall time [s] and recovery time constant [s] of the observed drop.
DROP_DEPTH_C = 80.0
DROP_FALL_S = 240.0
DROP_RECOVERY_S = 480.0


def real_inlet_c(base_c: np.ndarray, time_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The inlet temperature [°C] at ``time_s`` [s]: the smooth ``base_c`` plus wobble and drops."""
    time_s = np.asarray(time_s, dtype=float)
    n = time_s.size
    wobble = np.zeros(n)
    if n:
        dt = np.diff(time_s, prepend=time_s[0])
        a = np.exp(-dt / WOBBLE_CORRELATION_S)
        e = rng.standard_normal(n)
        wobble[0] = WOBBLE_STD_C * e[0]
        for k in range(1, n):
            wobble[k] = a[k] * wobble[k - 1] + WOBBLE_STD_C * np.sqrt(1.0 - a[k] ** 2) * e[k]
    span_s = float(time_s[-1] - time_s[0]) if n else 0.0
    n_drops = int(rng.poisson(span_s / (DROP_EVERY_H * 3600.0)))
    drop = np.zeros(n)
    for _ in range(n_drops):
        t0 = float(rng.uniform(time_s[0], time_s[-1]))
        depth = DROP_DEPTH_C * float(rng.uniform(0.5, 1.0))
        fall = DROP_FALL_S * float(rng.uniform(0.5, 1.5))
        recovery = DROP_RECOVERY_S * float(rng.uniform(0.5, 1.5))
        since = time_s - t0
        falling = np.clip(since / fall, 0.0, 1.0)
        shape = np.where(since <= fall, 0.5 - 0.5 * np.cos(np.pi * falling), np.exp(-np.maximum(since - fall, 0.0) / recovery))
        drop = np.minimum(drop, -depth * np.where(since < 0, 0.0, shape))
    return np.asarray(base_c, dtype=float) + wobble + drop
