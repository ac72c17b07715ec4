"""Field instruments: what the controller sees of the plant.

Each measured signal gets additive Gaussian noise, an optional constant bias and optional
quantisation. Sensor *faults* are applied afterwards by the fault schedule
(:mod:`workbench.sim.faults`), so this module models healthy instruments only.

Examples
--------
>>> import numpy as np
>>> suite = SensorSuite(SensorSuiteConfig.noiseless())
>>> true = {"t_out_c": 250.0, "t_in_c": 180.0, "irradiance_w_m2": 900.0, "t_amb_c": 28.0, "flow_l_s": 6.0}
>>> suite.measure(true) == true
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from workbench.errors import ConfigError
from workbench.signals import SIGNALS

__all__ = ["SensorSpec", "SensorSuiteConfig", "SensorSuite"]


@dataclass(frozen=True)
class SensorSpec:
    """One instrument.

    Attributes
    ----------
    noise_std : float
        Standard deviation of white measurement noise, in the signal's unit.
    bias : float
        Constant calibration offset, in the signal's unit.
    quantum : float
        Resolution of the reading (0 = continuous), in the signal's unit.
    """

    noise_std: float = 0.0
    bias: float = 0.0
    quantum: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v) or (f.name != "bias" and v < 0):
                raise ConfigError(f"SensorSpec.{f.name} must be finite{'' if f.name == 'bias' else ' and >= 0'}, got {v!r}")


@dataclass(frozen=True)
class SensorSuiteConfig:
    """Instruments of the field (defaults: typical PT100 and pyrheliometer accuracies).

    Attributes
    ----------
    t_out_c, t_in_c : SensorSpec
        Outlet and inlet oil temperature [°C]: noise 0.1 °C.
    irradiance_w_m2 : SensorSpec
        Effective irradiance [W/m²]: noise 3 W/m².
    t_amb_c : SensorSpec
        Ambient temperature [°C]: noise 0.2 °C.
    flow_l_s : SensorSpec
        Total field flow [l/s]: noise 0.02 l/s.
    """

    t_out_c: SensorSpec = SensorSpec(noise_std=0.1)
    t_in_c: SensorSpec = SensorSpec(noise_std=0.1)
    irradiance_w_m2: SensorSpec = SensorSpec(noise_std=3.0)
    t_amb_c: SensorSpec = SensorSpec(noise_std=0.2)
    flow_l_s: SensorSpec = SensorSpec(noise_std=0.02)

    @classmethod
    def noiseless(cls) -> "SensorSuiteConfig":
        return cls(**{s: SensorSpec() for s in SIGNALS})


class SensorSuite:
    """Healthy instruments: ``measure(true) -> measured`` for the signals of :data:`SIGNALS`."""

    def __init__(self, config: SensorSuiteConfig | None = None, rng: np.random.Generator | None = None) -> None:
        self.config = config or SensorSuiteConfig()
        self.rng = rng or np.random.default_rng(0)

    def measure(self, true: dict[str, float]) -> dict[str, float]:
        """Readings of the true values ``true`` (a dict with every key of :data:`SIGNALS`)."""
        out: dict[str, float] = {}
        for name in SIGNALS:
            if name not in true:
                raise KeyError(f"SensorSuite.measure: missing true signal {name!r}")
            spec: SensorSpec = getattr(self.config, name)
            value = float(true[name]) + spec.bias
            if spec.noise_std > 0:
                value += spec.noise_std * float(self.rng.standard_normal())
            if spec.quantum > 0:
                value = spec.quantum * round(value / spec.quantum)
            out[name] = value
        return out
