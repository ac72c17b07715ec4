"""Labelled fault sets from a simulation campaign (issue 6 item 4).

Each case is a short closed-loop run (pi-ff) of a random July day with random clouds, with
one random fault (kind, onset, magnitude, duration) or none. The residual generator runs on
the raw readings, and the field-model residual (:mod:`workbench.diagnosis.field_model`) on
the run's readings, for a batch of cases at once; every sample becomes one row of the
table, holding the residuals (``res_*``) and readings with the ground-truth class of the
fault active at that sample.
The classifiers' features (:func:`features`: summaries of the residuals and readings over
the last ``WINDOW`` and ``LONG_WINDOW`` samples) are computed from these rows per case when
a set is loaded (:func:`load_faultset`), so a change of features needs no new simulation.
Cases run in parallel over a process pool; the set is a parquet table plus a manifest
(seed, cases, content hash); it is reproducible from its seed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd
from tqdm import tqdm

import workbench
from workbench.control.baselines import PIFeedforward
from workbench.control.base import ControlAction, Observation
from workbench.diagnosis.field_model import READINGS as FIELD_MODEL_READINGS
from workbench.diagnosis.field_model import field_model_residuals
from workbench.diagnosis.residuals import RESIDUALS, ResidualGenerator
from workbench.experiments.pool import one_torch_thread
from workbench.experiments.runner import run_batch
from workbench.experiments.scenarios import Scenario
from workbench.faults import library as F
from workbench.io.atomic import atomic_directory
from workbench.plant.weather import WeatherSpec

#: Classes of the isolation problem: no fault and each fault kind.
CLASSES = ("none",) + tuple(F.FAULT_TYPES)
#: Short window [samples]: the last value and the largest excursion of each residual.
WINDOW = 8
#: Long window [samples] (8 min at 15 s): level, spread and trend of each residual — a
#: drift or a parameter fault shows as a slow change that a short window does not see.
LONG_WINDOW = 32
READINGS = ("t_out_c", "t_in_c", "irradiance_w_m2", "flow_l_s")
#: Residuals the classifiers read: the detector's (:data:`RESIDUALS`), the energy balance
#: driven by the commanded flow, which tells a pump fault from a flow-meter fault, and the
#: distributed field model's (:mod:`workbench.diagnosis.field_model`), which sees through
#: the transport delay that blurs the lumped balance when clouds pass.
CLASSIFIER_RESIDUALS = (*RESIDUALS, "energy_balance_cmd_c", "field_model_c")
FEATURES = (
    [f"{r}_last" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_absmax" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_mean{LONG_WINDOW}" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_std{LONG_WINDOW}" for r in CLASSIFIER_RESIDUALS]
    + [f"{r}_trend" for r in CLASSIFIER_RESIDUALS]
    + [f"d_{s}_absmax" for s in READINGS]
    + [f"d_{s}_std{LONG_WINDOW}" for s in READINGS]
    + [f"d_{s}_abs" for s in READINGS]
    + [f"{s}_unchanged" for s in READINGS]
    + [f"{s}_missing" for s in READINGS]
    + [f"{s}_frozen" for s in READINGS]
    + [f"field_model_rel_mean{WINDOW}", f"field_model_rel_mean{LONG_WINDOW}"]
    + [f"flow_rel_mean{WINDOW}", f"flow_rel_std{LONG_WINDOW}"]
    + [f"{s}_level" for s in READINGS] + ["rise_c"]
)
#: Per-sample columns of a fault set besides case_id, time_s, label and fault_kind.
RAW_COLUMNS = tuple(f"res_{r}" for r in CLASSIFIER_RESIDUALS) + READINGS
CASE_MINUTES = 90


def features(frame: pd.DataFrame) -> pd.DataFrame:
    """Per-sample features from one case's residuals (``res_*``) and raw readings.

    All are causal (sample k uses samples ≤ k). Per residual r: ``r_last`` (clipped to
    ±50), ``r_absmax`` over :data:`WINDOW`, ``r_mean32`` and ``r_std32`` over
    :data:`LONG_WINDOW`, and ``r_trend``, the mean of the last :data:`WINDOW` samples minus
    that of the :data:`WINDOW` before. Per reading s: the largest one-sample change
    ``d_s_absmax``, its spread ``d_s_std32`` (noise), and whether it was ``missing`` or
    ``frozen`` (unchanged for 4 samples); and, of the present sample alone, the size of the
    change ``d_s_abs`` and whether the reading is ``unchanged`` (a noise burst's end and a
    stuck reading's start show at once, not when a window has passed). And the field-model
    residual relative to the measured temperature rise (at least 10 °C), ``field_model_rel``
    [-], the share of the heat missing, averaged over both windows: an optical loss by a
    factor f shows as about −(1 − f) and n loops of ten disconnected as about −n/10,
    whatever the operating point (less in both: the rise measured is the faulty one, and a
    disconnected loop's heat losses go too; on the benchmark's held-out cases, after 32
    samples, −0.05 to −0.08 for one loop, −0.14 to −0.17 for two, −0.13 to −0.69 for
    factors 0.85 to 0.61).
    And the flow residual relative to the pump model's flow (at least 1 l/s), ``flow_rel``
    [-], its mean over :data:`WINDOW` and spread over :data:`LONG_WINDOW`: a pump gain loss
    is a constant share however the flow moves, a pump bias is not.
    Last, the operating point: each reading's last valid value ``s_level`` (0 before the
    first; clipped to ±2000) and the temperature rise ``rise_c`` = outlet − inlet level [°C].
    A residual means different faults at different points: a disconnected loop also saves
    its heat losses, which weigh more at a high outlet temperature, and an irradiance offset
    is a larger share of the heat at low sun.
    """
    out = {}
    w, lw = WINDOW, LONG_WINDOW
    for r in CLASSIFIER_RESIDUALS:
        x = frame[f"res_{r}"].fillna(0.0).clip(-50, 50)
        short_mean = x.rolling(w, min_periods=1).mean()
        out[f"{r}_last"] = x
        out[f"{r}_absmax"] = x.abs().rolling(w, min_periods=1).max()
        out[f"{r}_mean{lw}"] = x.rolling(lw, min_periods=1).mean()
        out[f"{r}_std{lw}"] = x.rolling(lw, min_periods=2).std().fillna(0.0)
        out[f"{r}_trend"] = short_mean - short_mean.shift(w).fillna(0.0)
    for s in READINGS:
        v = frame[s]
        d = v.diff().fillna(0.0)
        dc = d.abs().clip(upper=100)
        out[f"d_{s}_absmax"] = dc.rolling(w, min_periods=1).max()
        out[f"d_{s}_std{lw}"] = d.clip(-100, 100).rolling(lw, min_periods=2).std().fillna(0.0)
        out[f"{s}_missing"] = v.isna().astype(float).rolling(w, min_periods=1).max()
        out[f"{s}_frozen"] = (d == 0).astype(float).rolling(4, min_periods=4).min().fillna(0.0)
        out[f"d_{s}_abs"] = dc
        out[f"{s}_unchanged"] = (v.diff() == 0).astype(float)  # both readings there, and equal
    rise_c = (frame["t_out_c"] - frame["t_in_c"]).ffill().fillna(10.0).clip(lower=10.0)
    rel = (frame["res_field_model_c"].fillna(0.0) / rise_c).clip(-1.0, 1.0)
    out[f"field_model_rel_mean{w}"] = rel.rolling(w, min_periods=1).mean()
    out[f"field_model_rel_mean{lw}"] = rel.rolling(lw, min_periods=1).mean()
    modelled_l_s = (frame["flow_l_s"] - frame["res_flow_l_s"]).ffill().fillna(1.0).clip(lower=1.0)
    flow_rel = (frame["res_flow_l_s"].fillna(0.0) / modelled_l_s).clip(-1.0, 1.0)
    out[f"flow_rel_mean{w}"] = flow_rel.rolling(w, min_periods=1).mean()
    out[f"flow_rel_std{lw}"] = flow_rel.rolling(lw, min_periods=2).std().fillna(0.0)
    for s in READINGS:
        out[f"{s}_level"] = frame[s].ffill().fillna(0.0).clip(-2000.0, 2000.0)
    out["rise_c"] = out["t_out_c_level"] - out["t_in_c_level"]
    return pd.DataFrame(out)[list(FEATURES)]


def table_features(table: pd.DataFrame) -> pd.DataFrame:
    """:func:`features` of every case of a fault-set table (rows in the table's order)."""
    parts = [features(g.reset_index(drop=True)).set_axis(g.index) for _, g in table.groupby("case_id", sort=False)]
    return pd.concat(parts).loc[table.index] if parts else pd.DataFrame(columns=list(FEATURES))


@dataclass
class FaultSet:
    """A loaded fault set: the table, its feature rows ``x`` (N, D), class indices ``y`` (N,)
    and the manifest's content hash (None without a manifest)."""

    table: pd.DataFrame
    x: np.ndarray
    y: np.ndarray
    features: list[str]
    classes: list[str]
    content_hash: str | None = None


def load_faultset(directory: str | Path) -> FaultSet:
    """Read ``directory/faultset.parquet``, check it and compute the features.

    Raises
    ------
    FileNotFoundError
        No fault set there.
    ValueError
        Missing columns, unknown labels or non-finite features, naming them.
    """
    path = Path(directory) / "faultset.parquet"
    if not path.exists():
        raise FileNotFoundError(f"no fault set at {path} (make one with `workbench make-faultset`)")
    table = pd.read_parquet(path)
    missing = [c for c in ("case_id", "label", *RAW_COLUMNS) if c not in table.columns]
    if missing:
        raise ValueError(f"{path}: missing columns {missing} (a fault set from an older version? make it again)")
    unknown = sorted(set(table["label"]) - set(CLASSES))
    if unknown:
        raise ValueError(f"{path}: unknown labels {unknown}")
    x = table_features(table).to_numpy()
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{path}: features hold non-finite values")
    y = table["label"].map({c: i for i, c in enumerate(CLASSES)}).to_numpy()
    manifest = Path(directory) / "manifest.json"
    digest = json.loads(manifest.read_text()).get("content_hash") if manifest.exists() else None
    return FaultSet(table, x, y, list(FEATURES), list(CLASSES), digest)


class _Recorder:
    """pi-ff that also runs the residual generator on the raw readings."""

    name = "pi-ff"

    def __init__(self) -> None:
        self.ctrl = PIFeedforward()
        self.gen = ResidualGenerator()
        self.cmd_prev = float("nan")

    def step(self, observation: Observation, reference_c: float) -> ControlAction:
        obs = observation
        prev = self.cmd_prev if math.isfinite(self.cmd_prev) else (obs.flow_l_s if math.isfinite(obs.flow_l_s) else 5.0)
        res = self.gen.step(obs, prev, outlet_valid=math.isfinite(obs.t_out_c))
        action = self.ctrl.step(obs, reference_c)
        self.cmd_prev = 10 * action.flow_per_loop_l_s
        action.info.update({f"res_{k}": v for k, v in res.items()})
        return action


def random_fault(rng: np.random.Generator, start_s: float, end_s: float,
                 kinds: Sequence[str] = CLASSES) -> F.Fault | None:
    """One random fault in the window of a kind drawn from ``kinds``, or None if "none" is drawn.

    By default every kind and "none" are equally likely (a fault-free case one in twelve).
    """
    kind = rng.choice(list(kinds))
    if kind == "none":
        return None
    # onset 20 min after the start at the earliest and 30 min before the end at the latest,
    # lasting 10-25 min; windows shorter than 50 min scale these down
    f = min(1.0, (end_s - start_s) / 3000.0)
    if f <= 0:
        raise ValueError(f"random_fault needs end_s > start_s, got {start_s!r}, {end_s!r}")
    onset = float(rng.uniform(start_s + 1200 * f, end_s - 1800 * f))
    duration = float(rng.uniform(600 * f, 1500 * f))
    sig = str(rng.choice(READINGS))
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
        return F.SensorNoiseBurst(signal=sig, std=scale * float(rng.uniform(2, 5)), seed=int(rng.integers(1 << 30)), **common)
    if kind == "sensor_dropout":
        return F.SensorDropout(signal=sig, **common)
    if kind == "actuator_bias":
        return F.ActuatorBias(offset_l_s=sign * float(rng.uniform(0.8, 2.0)), **common)
    if kind == "actuator_gain_loss":
        return F.ActuatorGainLoss(gain=float(rng.uniform(0.6, 0.85)), **common)
    if kind == "actuator_stuck":
        return F.ActuatorStuck(**common)
    if kind == "loop_disconnection":
        loops = tuple(int(i) for i in rng.choice(np.arange(1, 11), size=int(rng.integers(1, 3)), replace=False))
        return F.LoopDisconnection(loops=loops, **common)
    if kind == "optical_efficiency_loss":
        return F.OpticalEfficiencyLoss(factor=float(rng.uniform(0.6, 0.85)), **common)
    return F.InletPerturbation(magnitude_c=sign * float(rng.uniform(20, 50)), **common)


@dataclass(frozen=True)
class Case:
    case_id: int
    seed: int
    scenario: dict[str, Any]


def make_case(case_id: int, rng: np.random.Generator) -> Case:
    day = int(rng.integers(0, 62))
    date = str(np.datetime64("2002-06-15") + np.timedelta64(day, "D"))
    start_min = int(rng.integers(11 * 60, 15 * 60))
    start, end = f"{start_min // 60:02d}:{start_min % 60:02d}", f"{(start_min + CASE_MINUTES) // 60:02d}:{(start_min + CASE_MINUTES) % 60:02d}"
    weather = WeatherSpec(cloudiness=str(rng.choice(["clear", "scattered", "cloudy"], p=[0.4, 0.4, 0.2])),
                          t_in_start_c=float(rng.uniform(150, 185)))
    ref = float(rng.uniform(235, 275))
    s0, s1 = start_min * 60.0, (start_min + CASE_MINUTES) * 60.0
    fault = random_fault(rng, s0, s1)
    sc = Scenario(name=f"case-{case_id:05d}", description="fault-set case", date=date, start=start, end=end,
                  reference=((start, ref),), weather=weather, faults=(fault,) if fault else ())
    return Case(case_id, int(rng.integers(0, 2**31 - 1)), sc.to_dict())


def run_cases(cases: Sequence[Case]) -> list[pd.DataFrame]:
    """Simulate cases of equal length together on one batched plant; rows of residuals and
    readings (:data:`RAW_COLUMNS`) with labels.

    Each case's rows equal those of simulating it alone (see
    :func:`~workbench.experiments.runner.run_batch`).
    """
    scenarios = [Scenario.from_dict(c.scenario) for c in cases]
    results = run_batch(scenarios, [_Recorder() for _ in cases], [c.seed for c in cases])
    # the field model's residual, for all cases at once (they have the same length)
    field_res = field_model_residuals({name: np.stack([r.signals[name].to_numpy() for r in results])
                                       for name in FIELD_MODEL_READINGS})
    frames = []
    for case, result, field_res_c in zip(cases, results, field_res):
        s = result.signals
        frame = s.rename(columns={f"ctrl_res_{r}": f"res_{r}" for r in CLASSIFIER_RESIDUALS})
        frame["res_field_model_c"] = field_res_c
        rows = frame[list(RAW_COLUMNS)].reset_index(drop=True)
        labels = s["faults"].astype(str).map(lambda v: v.split("|")[0].split(":")[0] if v else "none")
        rows.insert(0, "label", labels.to_numpy())
        rows.insert(0, "time_s", s["time_s"].to_numpy())
        rows.insert(0, "case_id", case.case_id)
        rows["fault_kind"] = case.scenario["faults"][0]["kind"] if case.scenario["faults"] else "none"
        frames.append(rows)
    return frames


def run_case(case: Case) -> pd.DataFrame:
    """Simulate one case; rows of residuals and readings with labels."""
    return run_cases([case])[0]


def make_faultset(n: int, seed: int, out_dir: str | Path, workers: int = 1, progress: bool = False,
                  batch_size: int = 16) -> dict[str, Any]:
    """Generate ``n`` cases into ``out_dir`` (faultset.parquet + manifest.json).

    Cases run ``batch_size`` at a time on one batched plant, the batches spread over
    ``workers`` processes; the set does not depend on either.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    rng = np.random.default_rng(seed)
    cases = [make_case(i, rng) for i in range(n)]
    # enough batches to keep every worker busy, none larger than batch_size
    size = max(1, min(batch_size, math.ceil(n / workers)))
    batches = [cases[i:i + size] for i in range(0, n, size)]
    frames: list[pd.DataFrame] = []
    bar = tqdm(total=n, desc="fault cases", unit="case", disable=not progress)
    if workers == 1:
        for b in batches:
            frames += run_cases(b)
            bar.update(len(b))
    else:
        with ProcessPoolExecutor(max_workers=min(workers, os.cpu_count() or 1), initializer=one_torch_thread) as pool:
            for out in pool.map(run_cases, batches):
                frames += out
                bar.update(len(out))
    bar.close()
    table = pd.concat(frames, ignore_index=True)
    with atomic_directory(out_dir) as tmp:
        table.to_parquet(tmp / "faultset.parquet", index=False)
        digest = hashlib.sha256((tmp / "faultset.parquet").read_bytes()).hexdigest()
        manifest = {
            "kind": "workbench-faultset", "workbench_version": workbench.__version__, "seed": seed, "n": n,
            "classes": list(CLASSES), "columns": list(RAW_COLUMNS), "features": list(FEATURES),
            "window": WINDOW, "long_window": LONG_WINDOW,
            "cases": [{"case_id": c.case_id, "seed": c.seed, "scenario": c.scenario} for c in cases],
            "content_hash": digest,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest
