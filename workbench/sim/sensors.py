"""Field instruments: what the controller sees of the plant.

Each measured signal is read as gain × true + bias, plus Gaussian noise — white, or coloured
(first order, with a correlation time: the slow error of a thermowell or a logger's
filter) — and optional quantisation. Sensor *faults* are applied afterwards by the fault schedule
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
from dataclasses import dataclass, fields, replace

import numpy as np

from workbench.errors import ConfigError
from workbench.signals import SIGNALS
from workbench.sim.plant_spec import PlantDraw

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
    gain : float
        Reading per true value [-] (a calibration error of the span).
    correlation_time_s : float
        Correlation time of the noise [s]; 0 is white noise.
    """

    noise_std: float = 0.0
    bias: float = 0.0
    quantum: float = 0.0
    gain: float = 1.0
    correlation_time_s: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v) or (f.name != "bias" and v < 0):
                raise ConfigError(f"SensorSpec.{f.name} must be finite{'' if f.name == 'bias' else ' and >= 0'}, got {v!r}")
        if self.gain <= 0:
            raise ConfigError(f"SensorSpec.gain must be > 0, got {self.gain!r}")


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

    @classmethod
    def for_plant(cls, draw: PlantDraw) -> "SensorSuiteConfig":
        """The instruments of a drawn plant: its calibration errors, temperature noise and
        resolution on top of the defaults (a nominal draw gives the defaults)."""
        base = cls()
        temperature = {"noise_std": draw.temperature_noise_c, "quantum": draw.temperature_quantisation_c,
                       "correlation_time_s": draw.temperature_noise_correlation_s}
        return cls(
            t_out_c=replace(base.t_out_c, bias=draw.outlet_sensor_bias_c, **temperature),
            t_in_c=replace(base.t_in_c, bias=draw.inlet_sensor_bias_c, **temperature),
            irradiance_w_m2=replace(base.irradiance_w_m2, gain=draw.irradiance_sensor_gain),
            t_amb_c=base.t_amb_c,
            flow_l_s=replace(base.flow_l_s, gain=draw.flow_meter_gain, bias=draw.flow_meter_offset_l_s),
        )


class SensorSuite:
    """Healthy instruments: ``measure(true) -> measured`` for the signals of :data:`SIGNALS`,
    one call per sample of ``sample_time_s`` [s] (the step of the coloured noise)."""

    def __init__(self, config: SensorSuiteConfig | None = None, rng: np.random.Generator | None = None,
                 sample_time_s: float = 15.0) -> None:
        self.config = config or SensorSuiteConfig()
        self.rng = rng or np.random.default_rng(0)
        self._noise: dict[str, float] = {}
        self._decay: dict[str, float] = {}
        for name in SIGNALS:
            tau = getattr(self.config, name).correlation_time_s
            self._decay[name] = math.exp(-sample_time_s / tau) if tau > 0 else 0.0

    def measure(self, true: dict[str, float]) -> dict[str, float]:
        """Readings of the true values ``true`` (a dict with every key of :data:`SIGNALS`)."""
        out: dict[str, float] = {}
        for name in SIGNALS:
            if name not in true:
                raise KeyError(f"SensorSuite.measure: missing true signal {name!r}")
            spec: SensorSpec = getattr(self.config, name)
            value = spec.gain * float(true[name]) + spec.bias
            if spec.noise_std > 0:
                e = float(self.rng.standard_normal())
                a = self._decay[name]
                if a > 0:  # first order: the noise keeps its variance and decays with τ
                    first = name not in self._noise
                    e = e if first else a * self._noise[name] + math.sqrt(1.0 - a * a) * e
                    self._noise[name] = e
                value += spec.noise_std * e
            if spec.quantum > 0:
                value = spec.quantum * round(value / spec.quantum)
            out[name] = value
        return out
