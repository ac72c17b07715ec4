"""A controller under test in a campaign: its registry name, options and sweep, and the
option sets the sweep expands to.

Examples
--------
>>> import numpy as np
>>> v = ControllerVariant(label="pi", name="pi-ff", sweep={"kp": [0.3, 0.5]})
>>> variant_settings(v, np.random.default_rng(0), "grid")
[{'kp': 0.3}, {'kp': 0.5}]
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.control.registry import CONTROLLER_NAMES
from workbench.errors import ConfigError

__all__ = ["ControllerVariant", "variant_settings"]


@dataclass(frozen=True)
class ControllerVariant:
    """A controller under test.

    Attributes
    ----------
    label : str
        Name in reports (unique in the campaign).
    name : str
        Registry name (``pi-ff``, ``nmpc-fixed``, ``nmpc``, ``nmpc-oc``, ``nmpc-fixed-oc``, ...).
    diagnosis : bool
        Wrap it in the fault-diagnosing supervisor.
    options : dict
        Settings: for ``pi-ff`` fields of PIFeedforwardConfig; for the neural MPCs
        ``checkpoint``, ``mpc.<field>`` (MPCConfig) and dual-UKF fields (``p_ww0``, ``mu``, ...);
        with diagnosis, ``supervisor.<field>`` or ``supervisor.<cusum>.<field>``
        (SupervisorConfig, e.g. ``supervisor.energy.threshold``).
    sweep : dict
        Option name → list of values (grid, or choices when sampling at random), or
        ``{uniform = [a, b]}`` / ``{log_uniform = [a, b]}`` (random sampling only).
    """

    label: str
    name: str
    diagnosis: bool = False
    options: dict[str, Any] = field(default_factory=dict)
    sweep: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in CONTROLLER_NAMES:
            raise ConfigError(f"controllers[{self.label!r}].name must be one of {list(CONTROLLER_NAMES)}, got {self.name!r}")
        if not isinstance(self.options, dict) or not isinstance(self.sweep, dict):
            raise ConfigError(f"controllers[{self.label!r}]: options and sweep must be tables, got "
                              f"{self.options!r} and {self.sweep!r}")
        for key, values in self.sweep.items():
            if isinstance(values, dict):
                if set(values) - {"uniform", "log_uniform"} or len(values) != 1:
                    raise ConfigError(f"controllers[{self.label!r}].sweep.{key} must be a list, {{uniform=[a,b]}} "
                                     f"or {{log_uniform=[a,b]}}, got {values!r}")
                (lo, hi), = values.values()
                if not (lo < hi) or ("log_uniform" in values and lo <= 0):
                    raise ConfigError(f"controllers[{self.label!r}].sweep.{key} needs 0 < a < b (log) or a < b, got {values!r}")
            elif not (isinstance(values, list) and values):
                raise ConfigError(f"controllers[{self.label!r}].sweep.{key} must be a non-empty list, got {values!r}")



def variant_settings(variant: ControllerVariant, rng: np.random.Generator, sampling: str) -> list[dict[str, Any]]:
    """The option sets of a variant: its grid, or (random sampling) one draw."""
    if not variant.sweep:
        return [dict(variant.options)]
    keys = sorted(variant.sweep)
    if sampling == "grid":
        return [{**variant.options, **dict(zip(keys, combo))}
                for combo in itertools.product(*(variant.sweep[k] for k in keys))]
    draw = {}
    for k in keys:
        v = variant.sweep[k]
        if isinstance(v, list):
            draw[k] = v[int(rng.integers(len(v)))]
        elif "uniform" in v:
            draw[k] = float(rng.uniform(*v["uniform"]))
        else:
            lo, hi = v["log_uniform"]
            draw[k] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return [{**variant.options, **draw}]
