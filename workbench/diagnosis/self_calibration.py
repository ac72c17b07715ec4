"""What the supervisor learns of its own plant: the flow meter's calibration and how often a
healthy reading repeats.

**Flow-meter calibration.** A real flow meter reads m = g·q + o with g and o the plant's (a
few per cent and a few hundredths of l/s off the design). Against the pump model's
delivered flow q̂ the raw residual m − q̂ then carries g − 1 and o for ever, and a detector
tuned to the meter's noise alarms all day. :class:`FlowCalibration` is a Kalman filter on
θ = (g, o) (filterpy's names: x, P, Q, R, K; ``predict``/``update``), started at the design
(1, 0) with the prior spread of a field in service, a random walk Q that lets the
calibration move over about half a day, and R the meter's and the pump model's error. Its
output is the innovation m − (ĝ·q̂ + ô) scaled to the residual's nominal noise σ by
σ/√S: while the calibration is still uncertain (S large) a standing error does not alarm;
once learnt, a fault of a few tenths of l/s stands out by tens of σ. It learns only from
samples the supervisor holds fault-free and whose normalised innovation is within
``gate``: a fault is never learnt into the calibration, and one slower than the random walk
(a drift of the meter) still shows as a growing innovation.

**Repeats of a healthy reading.** A quantised or slowly varying reading repeats to the bit
on consecutive samples; a stuck one repeats for ever. :class:`RepeatRate` estimates the
share p of samples whose reading repeats the previous one on healthy operation and returns
the run of repeats that has a chance below ``p_false`` on a healthy sensor, n = ⌈ln p_false /
ln p⌉ (at least the configured minimum).

Examples
--------
>>> cal = FlowCalibration()
>>> [round(cal.step(6.18, 6.0, learn=True), 3) for _ in range(3)][0] < 0.18  # a 3 % high meter
True
>>> rate = RepeatRate(minimum=3)
>>> rate.required_run()  # before any data: a reading that repeats every other sample
14
>>> for _ in range(200):
...     rate.observe_run(0)
>>> rate.required_run()
3
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FlowCalibration", "RepeatRate"]


class FlowCalibration:
    """Kalman filter on the flow meter's gain and offset (see the module docstring).

    Parameters
    ----------
    sigma_l_s : float
        Nominal noise of the flow residual [l/s] (the scale the output is expressed in).
    prior_gain_sd, prior_offset_sd_l_s : float
        Spread of the calibration before any data [-], [l/s].
    drift_time_s : float
        Time over which the random walk lets the calibration move by its prior spread [s].
    sample_time_s : float
    gate : float
        Largest normalised innovation learnt from [-].
    """

    def __init__(self, sigma_l_s: float = 0.05, prior_gain_sd: float = 0.04, prior_offset_sd_l_s: float = 0.1,
                 drift_time_s: float = 43200.0, sample_time_s: float = 15.0, gate: float = 4.0) -> None:
        self.x = np.array([1.0, 0.0])
        self.P = np.diag([prior_gain_sd**2, prior_offset_sd_l_s**2])
        self.Q = self.P * (sample_time_s / drift_time_s)
        self.R = sigma_l_s**2
        self.sigma_l_s = sigma_l_s
        self.gate = gate
        self.K = np.zeros(2)
        self.S = float("nan")

    def predict(self) -> None:
        """The random walk of the calibration over one sample."""
        self.P = self.P + self.Q

    def update(self, measured_l_s: float, delivered_l_s: float, learn: bool) -> float:
        """The innovation m − (ĝ q̂ + ô) [l/s]; the calibration learns from it when ``learn``
        and it is within the gate."""
        h = np.array([delivered_l_s, 1.0])
        innovation = measured_l_s - float(h @ self.x)
        self.S = float(h @ self.P @ h) + self.R
        if learn and abs(innovation) <= self.gate * math.sqrt(self.S):
            self.K = self.P @ h / self.S
            self.x = self.x + self.K * innovation
            self.P = self.P - np.outer(self.K, h @ self.P)
        return innovation

    def step(self, measured_l_s: float, delivered_l_s: float, learn: bool) -> float:
        """One sample: the innovation scaled to the nominal noise, σ·(m − ĝq̂ − ô)/√S [l/s]
        (NaN readings give 0 and learn nothing)."""
        if not (math.isfinite(measured_l_s) and math.isfinite(delivered_l_s)):
            return 0.0
        self.predict()
        innovation = self.update(measured_l_s, delivered_l_s, learn)
        return innovation * self.sigma_l_s / math.sqrt(self.S)

    @property
    def gain(self) -> float:
        return float(self.x[0])

    @property
    def offset_l_s(self) -> float:
        return float(self.x[1])


class RepeatRate:
    """Share of healthy samples whose reading repeats the previous one, and the run of
    repeats that is evidence of a stuck sensor.

    Parameters
    ----------
    minimum : int
        Shortest run taken as stuck (the configured ``stuck_samples``).
    p_false : float
        Chance of such a run on a healthy sensor, per sample [-].
    memory_samples : float
        Memory of the running share [samples].
    prior : float
        Share before any data [-]: a coarse reading that repeats every other sample, so that
        the first minutes of a quantised sensor do not alarm (a continuous one then learns
        its rarer repeats within half an hour).
    """

    def __init__(self, minimum: int, p_false: float = 1e-4, memory_samples: float = 40.0, prior: float = 0.5) -> None:
        self.minimum = minimum
        self.log_p_false = math.log(p_false)
        self.alpha = 1.0 / memory_samples
        self.rate = prior
        self.run = 0  # samples the latest reading has repeated its predecessor [-]
        self._previous = float("nan")

    def observe(self, repeated: bool) -> None:
        """One healthy sample: did its reading repeat the previous one?"""
        self.rate += self.alpha * (float(repeated) - self.rate)

    def observe_run(self, repeats: int) -> None:
        """A run that has ended: ``repeats`` samples that repeated, then one that changed."""
        keep = (1.0 - self.alpha) ** repeats
        self.rate = 1.0 - (1.0 - self.rate) * keep  # ``repeats`` times observe(True), in closed form
        self.observe(False)

    def required_run(self) -> int:
        """Repeats in a row taken as a stuck sensor [samples]."""
        p = min(max(self.rate, 1e-9), 0.99)
        return max(self.minimum, math.ceil(self.log_p_false / math.log(p)))

    def stuck(self, reading: float, learn: bool = True) -> bool:
        """Take the next reading: has it stood unchanged to the bit for at least
        :meth:`required_run` samples? A run of repeats is learnt from once it has ended (a
        stuck one never is), where ``learn`` (not while a fault is alarmed); a missing
        reading repeats nothing and ends no run it could be learnt from.

        Examples
        --------
        >>> repeats = RepeatRate(minimum=4, prior=0.0)
        >>> [repeats.stuck(v) for v in (250.0, 250.1, 250.1, 250.1, 250.1, 250.1)]
        [False, False, False, False, False, True]
        """
        repeated = reading == self._previous
        if not repeated and math.isfinite(reading) and learn:
            self.observe_run(self.run)
        self.run = self.run + 1 if repeated else 0
        self._previous = reading
        return self.run >= self.required_run()
