"""Every configuration dataclass validates every field (as python-control's kwargs_test walks
its functions): NaN, infinity and meaningless negatives are rejected, and so are unknown
keys, each with the class and the field named."""

from __future__ import annotations

import dataclasses
import importlib
import math
import pkgutil

import pytest

import workbench
from workbench.errors import ConfigError, WorkbenchError
from workbench.validation import config_from_settings

#: Fields where infinity is a meaningful setting (it switches a gate or a clip off).
INF_ALLOWED = {("FieldModelConfig", "bias_step_limit_c"), ("SupervisorConfig", "transient_step_c"),
               ("SupervisorConfig", "outlet_trend_c"), ("MPCConfig", "y_max_c")}
#: Fields where a negative value is meaningful (offsets, levels, signed rates, lower bounds).
NEGATIVE_ALLOWED = {
    ("SensorSpec", "bias"), ("WeatherSpec", "t_in_rate_c_per_h"), ("WeatherSpec", "t_amb_mean_c"),
    ("WeatherSpec", "t_in_start_c"), ("MPCConfig", "y_min_c"), ("MPCConfig", "u_min_l_s"), ("DualUKFConfig", "kappa"),
    ("MerweScaledSigmaPoints", "kappa"), ("JulierSigmaPoints", "kappa"),
}
#: Fields whose meaningful range includes 0 only as an upper end, or that an instance
#: cannot take apart from others (checked by their class's own tests).
SKIPPED = {("DualUKFConfig", "beta")}


def _config_classes() -> list[type]:
    found = {}
    for info in pkgutil.walk_packages(workbench.__path__, "workbench."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if (isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == module.__name__
                    and obj.__dataclass_params__.frozen and not obj.__name__.startswith("_")
                    and obj.__name__.endswith(("Config", "Parameters", "Spec", "Distribution"))
                    and all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
                            for f in dataclasses.fields(obj) if f.init)):
                found[obj.__name__] = obj
    return [found[k] for k in sorted(found)]


CONFIGS = _config_classes()


def _numeric_fields():
    for cls in CONFIGS:
        for f in dataclasses.fields(cls):
            default = getattr(cls(), f.name)
            if isinstance(default, (int, float)) and not isinstance(default, bool) and (cls.__name__, f.name) not in SKIPPED:
                yield cls, f.name


def test_the_walk_finds_the_configurations():
    names = {c.__name__ for c in CONFIGS}
    assert {"FieldParameters", "PumpConfig", "MPCConfig", "DualUKFConfig", "SupervisorConfig", "ResidualConfig",
            "TrainConfig", "ClassifierConfig", "ExactModelBoundConfig", "FieldModelConfig"} <= names


@pytest.mark.parametrize("cls, name", list(_numeric_fields()), ids=lambda v: getattr(v, "__name__", v))
def test_non_finite_and_negative_values_are_named(cls, name):
    bad = [math.nan] + ([] if (cls.__name__, name) in INF_ALLOWED else [math.inf])
    if (cls.__name__, name) not in NEGATIVE_ALLOWED:
        bad.append(-1.0)
    for value in bad:
        with pytest.raises(WorkbenchError) as exc:
            dataclasses.replace(cls(), **{name: value})
        message = str(exc.value)
        assert cls.__name__ in message and name in message, message


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
def test_unknown_keys_are_named(cls):
    with pytest.raises(ConfigError, match=rf"{cls.__name__}.*'no_such_field'"):
        config_from_settings(cls, {"no_such_field": 1.0})
