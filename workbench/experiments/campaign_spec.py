"""Campaign specs: what a campaign runs, as data, and its expansion into jobs.

A spec (TOML, see :class:`CampaignSpec`) names *cases* — scenarios (built-in, from files,
or random days drawn from a template) × faults (none, explicit, or random) × seeds — and
*controller variants* (a controller, its options, diagnosis on or off, and a grid or
random sample over its settings). :func:`expand` turns a spec into jobs: every job is a
plain, JSON-serialisable configuration whose result is a pure function of it (the seed is
part of it). Every controller variant sees the same cases (the same days, faults and
seeds): results are paired. :mod:`workbench.experiments.campaign` runs the jobs.

Examples
--------
>>> spec = spec_from_dict({"name": "demo", "seed": 1, "scenarios": {"names": ["paper-5.1", "paper-5.2"]},
...                        "controllers": [{"name": "pi-ff", "sweep": {"kp": [0.3, 0.5]}}]})
>>> len(expand(spec))  # 2 scenarios x 2 gains
4
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from workbench.datasets.random_day import DayDistribution, draw_day
from workbench.datasets.random_fault import random_fault
from workbench.experiments.controller_variant import ControllerVariant, variant_settings
from workbench.errors import ConfigError, DataError
from workbench.fault_kinds import FAULT_KINDS
from workbench.resources import builtin_campaign, builtin_campaigns
from workbench.sim.faults import fault_from_dict
from workbench.sim.plant_spec import load_plant
from workbench.sim.scenarios import Scenario, get_scenario
from workbench.validation import check_keys

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["MAX_JOBS", "RandomDays", "ControllerVariant", "CampaignSpec", "count_jobs", "spec_from_dict", "load_spec",
           "expand"]

#: The most jobs a campaign may expand to.
MAX_JOBS = 100_000


# Spec ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RandomDays:
    """Random days drawn from a template scenario.

    Attributes
    ----------
    n : int
        Number of days.
    template : str
        Scenario (name or .json) whose clock times, reference step times and weather are kept.
    date_from, date_to : str
        ISO dates bounding the drawn date (inclusive).
    cloudiness : str or None
        Replaces the template's cloudiness ('clear', 'scattered', 'cloudy').
    reference_jitter_c : float
        Each reference level is the template's plus U(−j, j) [°C], rounded to 0.5 °C.
    t_in_start_range_c : (float, float)
        Range of the inlet temperature at the start [°C].
    """

    n: int
    template: str = "cloudy-day"
    date_from: str = "2002-06-01"
    date_to: str = "2002-09-15"
    cloudiness: str | None = None
    reference_jitter_c: float = 10.0
    t_in_start_range_c: tuple[float, float] = (150.0, 185.0)

    def __post_init__(self) -> None:
        if not (isinstance(self.n, int) and self.n >= 1):
            raise ConfigError(f"scenarios.random_days must be an integer >= 1, got {self.n!r}")
        if np.datetime64(self.date_to) < np.datetime64(self.date_from):
            raise ConfigError(f"scenarios.date_to ({self.date_to}) is before date_from ({self.date_from})")
        if not (math.isfinite(self.reference_jitter_c) and self.reference_jitter_c >= 0):
            raise ConfigError(f"scenarios.reference_jitter_c must be >= 0, got {self.reference_jitter_c!r}")
        lo, hi = self.t_in_start_range_c
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ConfigError(f"scenarios.t_in_start_range_c must be an increasing pair, got {self.t_in_start_range_c!r}")

    def draw(self, rng: np.random.Generator) -> list[Scenario]:
        """The ``n`` days, drawn in order from ``rng``."""
        base = get_scenario(self.template)
        if self.cloudiness:
            base = replace(base, weather=replace(base.weather, cloudiness=self.cloudiness))
        days = DayDistribution(date_from=self.date_from, date_to=self.date_to, t_in_start_c=self.t_in_start_range_c,
                               reference_jitter_c=self.reference_jitter_c)
        return [draw_day(rng, days, base, name="{template}-day{index:03d}",
                         description="random day {index} from {template}", index=i) for i in range(self.n)]


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign runs (read from TOML by :func:`load_spec`).

    Attributes
    ----------
    name, description : str
    seed : int
        Draws the random days, random faults, run seeds and random samples.
    scenarios : tuple of str
        Built-in scenario names or .json files.
    random_days : RandomDays or None
        Random days added to ``scenarios``.
    faults : tuple
        Per case: ``"none"``, ``"random"`` (one random fault of ``random_fault_kinds``) or a
        fault dict (``kind`` and its fields). Every scenario runs with every entry.
    random_fault_kinds : tuple of str
        Kinds drawn by ``"random"`` (default all).
    seeds : tuple of int or None
        Run seeds (clouds and noise); if None, ``replicates`` seeds are drawn per case.
    replicates : int
    controllers : tuple of ControllerVariant
    sampling : str
        ``"grid"`` (every case × every variant) or ``"random"`` (``n_jobs`` of them).
    n_jobs : int or None
    batch_size : int
        Fields simulated at once (jobs of equal sample time and length share a batched plant).
    keep_signals : bool
        Store each job's signal table.
    plants : tuple of str
        Simulated plants, an axis of the cases: presets (``nominal``, ``realistic``) or plant
        .json files (:mod:`workbench.sim.plant_spec`); each job draws its plant from its seed.
    """

    name: str
    controllers: tuple[ControllerVariant, ...]
    description: str = ""
    seed: int = 0
    scenarios: tuple[str, ...] = ()
    random_days: RandomDays | None = None
    faults: tuple[Any, ...] = ("none",)
    random_fault_kinds: tuple[str, ...] = FAULT_KINDS
    seeds: tuple[int, ...] | None = None
    replicates: int = 1
    sampling: str = "grid"
    n_jobs: int | None = None
    batch_size: int = 32
    keep_signals: bool = True
    plants: tuple[str, ...] = ("nominal",)

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and re.fullmatch(r"[A-Za-z0-9._-]{1,100}", self.name)
                and self.name not in (".", "..")):
            raise ConfigError(f"campaign name must be 1 to 100 of the characters A-Z a-z 0-9 . _ - "
                              f"(it names the output folder), got {self.name!r}")
        if not self.controllers:
            raise ConfigError("campaign needs at least one [[controllers]] entry")
        labels = [c.label for c in self.controllers]
        if len(set(labels)) != len(labels):
            raise ConfigError(f"controllers[].label must be unique, got {labels}")
        if not self.scenarios and self.random_days is None:
            raise ConfigError("campaign needs scenarios.names or scenarios.random_days")
        for s in self.scenarios:
            get_scenario(s)
        if not self.plants:
            raise ConfigError("plants must name at least one plant (e.g. ['nominal'])")
        for plant in self.plants:
            load_plant(plant)
        for f in self.faults:
            if isinstance(f, dict):
                fault_from_dict(f)
            elif f not in ("none", "random"):
                raise ConfigError(f"faults.cases entries must be 'none', 'random' or a fault table, got {f!r}")
        bad = set(self.random_fault_kinds) - set(FAULT_KINDS)
        if bad or not self.random_fault_kinds:
            raise ConfigError(f"faults.random_kinds must be non-empty kinds of {sorted(FAULT_KINDS)}, got {sorted(bad)}")
        if not (isinstance(self.replicates, int) and self.replicates >= 1):
            raise ConfigError(f"replicates must be an integer >= 1, got {self.replicates!r}")
        if self.sampling not in ("grid", "random"):
            raise ConfigError(f"sampling must be 'grid' or 'random', got {self.sampling!r}")
        if self.sampling == "random" and not (isinstance(self.n_jobs, int) and self.n_jobs >= 1):
            raise ConfigError(f"sampling = 'random' needs n_jobs >= 1, got {self.n_jobs!r}")
        if self.sampling == "grid":
            for c in self.controllers:
                for key, values in c.sweep.items():
                    if isinstance(values, dict):
                        raise ConfigError(f"controllers[{c.label!r}].sweep.{key}: distributions need sampling = 'random'")
        if not (isinstance(self.batch_size, int) and self.batch_size >= 1):
            raise ConfigError(f"batch_size must be an integer >= 1, got {self.batch_size!r}")
        jobs = count_jobs(self)
        if jobs > MAX_JOBS:
            raise ConfigError(f"the campaign expands to {jobs:,} jobs, more than the limit of {MAX_JOBS:,}; "
                              "draw fewer days, faults, seeds or settings")


def count_jobs(spec: CampaignSpec) -> int:
    """The number of jobs :func:`expand` would make, computed without making them."""
    n_scenarios = len(spec.scenarios) + (spec.random_days.n if spec.random_days is not None else 0)
    n_seeds = len(spec.seeds) if spec.seeds is not None else spec.replicates
    # a variant's option sets: its grid's size, or one draw per case when sampling at random
    per_case = sum(1 if spec.sampling == "random" or not v.sweep else math.prod(len(x) for x in v.sweep.values())
                   for v in spec.controllers)
    total = n_scenarios * len(spec.plants) * len(spec.faults) * n_seeds * per_case
    return min(total, spec.n_jobs) if spec.sampling == "random" and spec.n_jobs is not None else total


def _resolve(name: str, base_dir: Path | None) -> str:
    """A scenario file named relative to the spec's folder, as users write them."""
    if base_dir is not None and name.endswith(".json") and not Path(name).is_absolute() and (base_dir / name).exists():
        return str(base_dir / name)
    return name


def spec_from_dict(data: dict[str, Any], base_dir: str | Path | None = None) -> CampaignSpec:
    """Build a spec from the TOML structure; unknown keys are errors naming the section.

    Scenario files (``.json``) are looked up relative to ``base_dir`` (the spec's folder)
    first, then to the working directory.
    """
    base = Path(base_dir) if base_dir is not None else None
    d = json.loads(json.dumps(data))  # a deep copy we may consume
    for section in ("scenarios", "faults"):
        if not isinstance(d.get(section, {}), dict):
            raise ConfigError(f"[{section}] must be a table, got {d[section]!r}")
    scen = d.pop("scenarios", {})
    if "template" in scen:
        scen["template"] = _resolve(str(scen["template"]), base)
    if "names" in scen:
        scen["names"] = [_resolve(str(n), base) for n in scen["names"]]
    if "plant" in d and "plants" in d:
        raise ConfigError("give either plant or plants, not both")
    if "plant" in d:
        d["plants"] = [d.pop("plant")]
    if "plants" in d:
        plants = d["plants"]
        if not (isinstance(plants, list) and all(isinstance(p, str) for p in plants)):
            raise ConfigError(f"plants must be a list of plant presets or .json files, got {plants!r}")
        d["plants"] = tuple(_resolve(p, base) for p in plants)
    faults = d.pop("faults", {})
    ctrls = d.pop("controllers", [])
    if not (isinstance(ctrls, list) and all(isinstance(c, dict) for c in ctrls)):
        raise ConfigError("controllers must be an array of tables ([[controllers]])")
    random_days = None
    if "random_days" in scen:
        rd = {"n": scen.pop("random_days")}
        for f in fields(RandomDays):
            if f.name != "n" and f.name in scen:
                rd[f.name] = scen.pop(f.name)
        if "t_in_start_range_c" in rd:
            rd["t_in_start_range_c"] = tuple(rd["t_in_start_range_c"])
        random_days = RandomDays(**rd)
    names = tuple(scen.pop("names", ()))
    if scen:
        raise ConfigError(f"unknown key(s) in [scenarios]: {sorted(scen)}")
    fault_cases = tuple(faults.pop("cases", ("none",)))
    kinds = tuple(faults.pop("random_kinds", FAULT_KINDS))
    if faults:
        raise ConfigError(f"unknown key(s) in [faults]: {sorted(faults)}")
    variants = []
    for i, c in enumerate(ctrls):
        check_keys(ControllerVariant, c, f"controllers[{i}]")
        c.setdefault("label", c.get("name", f"controller-{i}"))
        variants.append(ControllerVariant(**c))
    check_keys(CampaignSpec, d, "top level", exclude=("controllers", "scenarios", "random_days", "faults",
                                                      "random_fault_kinds"))
    if "name" not in d:
        raise ConfigError("campaign spec needs a top-level name")
    if d.get("seeds") is not None:
        seeds = d["seeds"]
        if not (isinstance(seeds, list) and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63
                                                for s in seeds)):
            raise ConfigError(f"seeds must be a list of whole numbers from 0 to 2**63 - 1, got {seeds!r}")
        d["seeds"] = tuple(seeds)
    return CampaignSpec(controllers=tuple(variants), scenarios=names, random_days=random_days, faults=fault_cases,
                        random_fault_kinds=kinds, **d)


def load_spec(name_or_path: str | Path) -> tuple[CampaignSpec, dict[str, Any]]:
    """A spec from a TOML file, or a built-in one by name; returns (spec, raw TOML data)."""
    path = Path(name_or_path)
    if not path.exists() and builtin_campaign(str(name_or_path)) is not None:
        path = builtin_campaign(str(name_or_path))  # type: ignore[assignment]
    if not path.exists():
        raise ConfigError(f"campaign spec {str(name_or_path)!r} is neither a file nor a built-in spec "
                          f"{sorted(builtin_campaigns())}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{path}: not valid TOML ({exc})") from exc
    return spec_from_dict(data, base_dir=path.parent), data


# Expansion ----------------------------------------------------------------------------------
def _random_fault(rng: np.random.Generator, scenario: Scenario, kinds: Sequence[str]) -> dict[str, Any]:
    fault = random_fault(rng, scenario.start_s, scenario.end_s, kinds=kinds)
    assert fault is not None
    return fault.to_dict()


def _job_id(config: dict[str, Any]) -> str:
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()
    return digest[:16]


def expand(spec: CampaignSpec) -> list[dict[str, Any]]:
    """The jobs of a campaign, in a fixed order; each a JSON-serialisable dict.

    A job holds ``job_id`` (a hash of the rest), ``case`` (index of the scenario × plant ×
    fault × seed case), ``scenario`` (dict, faults included), ``fault_kind``, ``seed``,
    ``controller`` (label, name, diagnosis, options) and, on a plant other than the nominal,
    ``plant`` (its description).
    """
    plants = [load_plant(p) for p in spec.plants]
    rng = np.random.default_rng(spec.seed)
    scenarios = [get_scenario(s) for s in spec.scenarios]
    if spec.random_days is not None:
        scenarios += spec.random_days.draw(rng)
    cases = []
    for sc, plant in itertools.product(scenarios, plants):
        for f in spec.faults:
            seeds = spec.seeds if spec.seeds is not None else [int(rng.integers(0, 2**31 - 1)) for _ in range(spec.replicates)]
            for seed in seeds:
                if f == "none":
                    fault = None
                elif f == "random":
                    fault = _random_fault(rng, sc, spec.random_fault_kinds)
                else:
                    fault = dict(f)
                scenario = replace(sc, faults=(fault_from_dict(fault),) if fault else ())
                cases.append((scenario.to_dict(), fault["kind"] if fault else "none", int(seed), plant))
    jobs = []
    for c_index, (scenario, kind, seed, plant) in enumerate(cases):
        for variant in spec.controllers:
            for options in variant_settings(variant, rng, spec.sampling):
                config = {
                    "case": c_index, "scenario": scenario, "fault_kind": kind, "seed": seed,
                    "controller": {"label": variant.label, "name": variant.name, "diagnosis": variant.diagnosis,
                                   "options": options},
                }
                if not plant.is_nominal:  # a spec without plants keeps its jobs
                    config["plant"] = plant.to_dict()
                jobs.append({"job_id": _job_id(config), **config})
    if spec.sampling == "random" and spec.n_jobs < len(jobs):
        keep = np.sort(rng.choice(len(jobs), size=spec.n_jobs, replace=False))
        jobs = [jobs[i] for i in keep]
    ids = [j["job_id"] for j in jobs]
    if len(set(ids)) != len(ids):
        raise ConfigError("campaign has duplicate jobs (identical configuration); check scenarios, faults and seeds")
    return jobs
