"""Plant variability as data: how a simulated field differs from the nominal one.

A :class:`PlantSpec` names the plant-specific quantities a real field gets wrong against
its design — optics, heat loss, loop-to-loop flow shares, instrument calibration, noise,
the inlet's behaviour, the state the day starts in — each a fixed number or a distribution.
:meth:`PlantSpec.draw` draws one plant from a generator (per loop where the parameter is
per loop) and returns a :class:`PlantDraw`: concrete values, recorded with the run.

The file format (``docs/plants.md``)::

    {"name": "my-field",
     "parameters": {"optical_efficiency_factor": {"normal": [1.0, 0.05]},
                    "flow_meter_gain": 1.03,
                    "heat_loss_factor": {"uniform": [0.9, 1.3]}}}

Parameters not named keep their nominal value. Factors multiply the nominal value; a
parameter with a unit in its name is in that unit. Draws are clipped into the parameter's
physical range (a normal has tails); the spec's own numbers must lie inside it.

Examples
--------
>>> import numpy as np
>>> spec = PlantSpec.from_dict({"name": "dirty", "parameters": {"optical_efficiency_factor": 0.9,
...                                                            "flow_meter_gain": {"uniform": [1.0, 1.05]}}})
>>> draw = spec.draw(np.random.default_rng(0), n_loops=3)
>>> draw.optical_efficiency_factor.tolist(), bool(1.0 <= draw.flow_meter_gain <= 1.05)
([0.9, 0.9, 0.9], True)
>>> PLANT_PRESETS["nominal"].is_nominal
True
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from workbench.errors import ConfigError, DataError

__all__ = ["ParameterInfo", "PLANT_PARAMETERS", "INLET_MODELS", "Distribution", "PlantSpec", "PlantDraw",
           "PLANT_PRESETS", "load_plant"]


@dataclass(frozen=True)
class ParameterInfo:
    """One plant parameter: its nominal value, physical range [low, high] and whether it is
    drawn per loop."""

    nominal: float
    low: float
    high: float
    per_loop: bool = False
    low_open: bool = False
    meaning: str = ""


#: The parameters a plant description may set (factors multiply the nominal value).
PLANT_PARAMETERS: dict[str, ParameterInfo] = {
    "optical_efficiency_factor": ParameterInfo(1.0, 0.0, 1.5, True, True, "optical efficiency n0, per loop [-]"),
    "soiling_loss_per_day": ParameterInfo(0.0, 0.0, 0.05, meaning="loss of optical efficiency per day since cleaning [1/day]"),
    "days_since_cleaning": ParameterInfo(0.0, 0.0, 365.0, meaning="days since the mirrors were cleaned at the run's start [day]"),
    "heat_loss_factor": ParameterInfo(1.0, 0.0, 5.0, True, meaning="thermal losses of tube and passive pipe, per loop [-]"),
    "loop_flow_share_factor": ParameterInfo(1.0, 0.0, 3.0, True, True, "loop's share of the pump flow, per loop, renormalised [-]"),
    "flow_meter_gain": ParameterInfo(1.0, 0.5, 1.5, meaning="flow reading per true flow [-]"),
    "flow_meter_offset_l_s": ParameterInfo(0.0, -2.0, 2.0, meaning="flow reading at zero flow [l/s]"),
    "outlet_sensor_bias_c": ParameterInfo(0.0, -20.0, 20.0, meaning="outlet temperature reading error [°C]"),
    "inlet_sensor_bias_c": ParameterInfo(0.0, -20.0, 20.0, meaning="inlet temperature reading error [°C]"),
    "irradiance_sensor_gain": ParameterInfo(1.0, 0.5, 1.5, meaning="irradiance reading per true irradiance [-]"),
    "temperature_noise_c": ParameterInfo(0.1, 0.0, 5.0, meaning="standard deviation of the temperature noise [°C]"),
    "temperature_noise_correlation_s": ParameterInfo(0.0, 0.0, 3600.0, meaning="its correlation time (0: white) [s]"),
    "temperature_quantisation_c": ParameterInfo(0.0, 0.0, 5.0, meaning="resolution of the temperature readings [°C]"),
    "start_flow_factor": ParameterInfo(1.0, 0.5, 2.0, meaning="the start's steady flow per the first set point's [-]"),
}

#: Inlet models: ``smooth`` (the scenario's ramp) or ``real`` (wobble and tank switches,
#: :mod:`workbench.sim.inlet`).
INLET_MODELS = ("smooth", "real")


@dataclass(frozen=True)
class Distribution:
    """A fixed value (``kind`` 'fixed', ``a`` the value) or a distribution: 'normal' (mean
    ``a``, standard deviation ``b``) or 'uniform' (``a`` to ``b``)."""

    kind: str
    a: float
    b: float = 0.0

    @classmethod
    def from_value(cls, name: str, value: Any) -> "Distribution":
        """Parse a file's entry: a number, ``{"normal": [mean, sd]}`` or ``{"uniform": [low, high]}``."""
        where = f"plant parameter {name!r}"
        if _is_number(value):
            dist = cls("fixed", float(value))
        elif isinstance(value, Mapping) and len(value) == 1 and next(iter(value)) in ("normal", "uniform"):
            kind, pair = next(iter(value.items()))
            if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and all(_is_number(v) for v in pair)):
                raise ConfigError(f"{where}: {kind} needs two numbers [{'mean, sd' if kind == 'normal' else 'low, high'}], "
                                  f"got {pair!r}")
            dist = cls(kind, float(pair[0]), float(pair[1]))
        else:
            raise ConfigError(f"{where} must be a number, {{\"normal\": [mean, sd]}} or {{\"uniform\": [low, high]}}, "
                              f"got {value!r}")
        dist.check(name)
        return dist

    def check(self, name: str) -> None:
        """Raise ConfigError unless the numbers are finite and inside the parameter's range."""
        info = PLANT_PARAMETERS[name]
        where = f"plant parameter {name!r}"
        if not (math.isfinite(self.a) and math.isfinite(self.b)):
            raise ConfigError(f"{where}: values must be finite, got {self.to_value()!r}")
        if self.kind == "normal" and self.b < 0:
            raise ConfigError(f"{where}: the standard deviation must be >= 0, got {self.b!r}")
        if self.kind == "uniform" and self.b < self.a:
            raise ConfigError(f"{where}: uniform needs low <= high, got {self.to_value()!r}")
        values = (self.a, self.b) if self.kind == "uniform" else (self.a,)
        for v in values:
            below = v <= info.low if info.low_open else v < info.low
            if below or v > info.high:
                raise ConfigError(f"{where}: {v!r} is outside its physical range "
                                  f"{'(' if info.low_open else '['}{info.low:g}, {info.high:g}]")

    def sample(self, rng: np.random.Generator, size: int, info: ParameterInfo) -> np.ndarray:
        """``size`` draws, clipped into the physical range (a fixed value draws nothing)."""
        if self.kind == "fixed":
            return np.full(size, self.a)
        values = rng.normal(self.a, self.b, size) if self.kind == "normal" else rng.uniform(self.a, self.b, size)
        low = np.nextafter(info.low, np.inf) if info.low_open else info.low
        return np.clip(values, low, info.high)

    def to_value(self) -> Any:
        """The file's form of this entry."""
        return self.a if self.kind == "fixed" else {self.kind: [self.a, self.b]}


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class PlantDraw:
    """One drawn plant: concrete values of every parameter of :data:`PLANT_PARAMETERS`
    (per-loop ones as (L,) arrays) and the inlet model."""

    name: str
    values: dict[str, Any]
    inlet: str = "smooth"

    def __getattr__(self, name: str) -> Any:
        values = self.__dict__.get("values", {})
        if name in values:
            return values[name]
        raise AttributeError(name)

    def loop_array(self, name: str) -> np.ndarray | None:
        """A per-loop parameter as an (L,) array, or None where it is 1 for every loop (the
        plant's physics then takes the nominal path, bit for bit)."""
        arr = np.asarray(self.values[name], dtype=float)
        return None if np.all(arr == 1.0) else arr

    def to_dict(self) -> dict[str, Any]:
        """The draw as plain data (for ``config.json`` and manifests)."""
        return {"name": self.name, "inlet": self.inlet,
                "values": {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                           for k, v in self.values.items()}}


@dataclass(frozen=True)
class PlantSpec:
    """A plant description: a name, distributions of some of :data:`PLANT_PARAMETERS` and
    the inlet model. ``nominal`` (no parameters, smooth inlet) is the field as designed."""

    name: str
    parameters: Mapping[str, Distribution] = field(default_factory=dict)
    inlet: str = "smooth"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"plant name must be non-empty text, got {self.name!r}")
        if self.inlet not in INLET_MODELS:
            raise ConfigError(f"plant inlet must be one of {list(INLET_MODELS)}, got {self.inlet!r}")
        unknown = sorted(set(self.parameters) - set(PLANT_PARAMETERS))
        if unknown:
            raise ConfigError(f"unknown plant parameter {unknown[0]!r}; known: {sorted(PLANT_PARAMETERS)}")
        for name, dist in self.parameters.items():
            dist.check(name)

    @property
    def is_nominal(self) -> bool:
        """True when every parameter takes its nominal value and the inlet is smooth."""
        return self.inlet == "smooth" and all(
            d.kind == "fixed" and d.a == PLANT_PARAMETERS[n].nominal for n, d in self.parameters.items())

    def draw(self, rng: np.random.Generator, n_loops: int) -> PlantDraw:
        """One plant, drawn parameter by parameter in the order of :data:`PLANT_PARAMETERS`."""
        values: dict[str, Any] = {}
        for name, info in PLANT_PARAMETERS.items():
            dist = self.parameters.get(name, Distribution("fixed", info.nominal))
            drawn = dist.sample(rng, n_loops if info.per_loop else 1, info)
            values[name] = drawn if info.per_loop else float(drawn[0])
        return PlantDraw(self.name, values, self.inlet)

    @classmethod
    def from_dict(cls, data: Any, where: str = "plant") -> "PlantSpec":
        """Build from the file format (see the module docstring); unknown keys are errors."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where} must be a table with 'name' and 'parameters', got {type(data).__name__}")
        unknown = sorted(set(data) - {"name", "parameters", "inlet"})
        if unknown:
            raise ConfigError(f"{where}: unknown key {unknown[0]!r}; known: ['inlet', 'name', 'parameters']")
        params = data.get("parameters", {})
        if not isinstance(params, Mapping):
            raise ConfigError(f"{where}: 'parameters' must be a table, got {params!r}")
        for name in params:
            if name not in PLANT_PARAMETERS:
                raise ConfigError(f"{where}: unknown plant parameter {name!r}; known: {sorted(PLANT_PARAMETERS)}")
        return cls(str(data.get("name", "custom")),
                   {n: Distribution.from_value(n, v) for n, v in params.items()}, data.get("inlet", "smooth"))

    def to_dict(self) -> dict[str, Any]:
        """The file format of this spec."""
        return {"name": self.name, "inlet": self.inlet,
                "parameters": {n: d.to_value() for n, d in self.parameters.items()}}


def _normal(mean: float, sd: float) -> Distribution:
    return Distribution("normal", mean, sd)


#: ``nominal``: the field as designed. ``realistic``: spreads of trough fields in service
#: (their sources are in docs/plants.md). ``drifted``: one fixed field that has aged away from
#: its model — mirrors 13 % less efficient, heat losses 35 % higher, a flow meter reading 3 %
#: high — the plant on which an adaptive controller has something to adapt to.
PLANT_PRESETS: dict[str, PlantSpec] = {
    "nominal": PlantSpec("nominal"),
    "drifted": PlantSpec("drifted", {
        "optical_efficiency_factor": Distribution("fixed", 0.87),
        "heat_loss_factor": Distribution("fixed", 1.35),
        "flow_meter_gain": Distribution("fixed", 1.03),
    }),
    "realistic": PlantSpec("realistic", {
        "optical_efficiency_factor": _normal(1.0, 0.05),
        "soiling_loss_per_day": Distribution("uniform", 0.001, 0.005),
        "days_since_cleaning": Distribution("uniform", 0.0, 14.0),
        "heat_loss_factor": _normal(1.0, 0.2),
        "loop_flow_share_factor": _normal(1.0, 0.02),
        "flow_meter_gain": _normal(1.0, 0.02),
        "flow_meter_offset_l_s": _normal(0.0, 0.05),
        "outlet_sensor_bias_c": _normal(0.0, 0.5),
        "inlet_sensor_bias_c": _normal(0.0, 0.5),
        "irradiance_sensor_gain": _normal(1.0, 0.02),
        "temperature_noise_c": Distribution("fixed", 0.1),
        "temperature_noise_correlation_s": Distribution("fixed", 60.0),
        "temperature_quantisation_c": Distribution("fixed", 0.1),
        "start_flow_factor": Distribution("uniform", 1.0, 1.3),
    }, inlet="real"),
}


def load_plant(name_or_path: str | Path) -> PlantSpec:
    """A preset by name (:data:`PLANT_PRESETS`) or a plant description read from a JSON file.

    Raises
    ------
    ConfigError
        An unknown preset, or a file whose contents are not a valid description (naming the key
        and the value).
    DataError
        A file that is not JSON.
    """
    key = str(name_or_path)
    if key in PLANT_PRESETS:
        return PLANT_PRESETS[key]
    path = Path(key)
    if path.suffix != ".json" or not path.is_file():
        raise ConfigError(f"unknown plant {key!r}; presets: {sorted(PLANT_PRESETS)} (or a plant .json file)")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from exc
    return PlantSpec.from_dict(data, where=str(path))
