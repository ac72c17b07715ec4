"""Shared fixtures: reference values with their sources, and the real data folder (tests that
use it skip when it is absent)."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Callable

import pytest
import torch

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
BENCH_SCRIPTS = Path(__file__).resolve().parents[1] / "scripts" / "bench"


def pytest_configure(config: pytest.Config) -> None:
    """A process of a suite spread over several (pytest-xdist) uses one torch thread: the
    processes already fill the cores, and two processes of two threads each on two cores
    run several times slower than one thread each (as the campaign's workers,
    :func:`workbench.parallel.one_torch_thread`)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        torch.set_num_threads(1)


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.exists():
        pytest.skip(f"real data folder {SHARED_DATA} is absent")
    return SHARED_DATA


@pytest.fixture
def bench_script() -> Callable[[str], ModuleType]:
    """A loader of a benchmark script, ``scripts/bench/NAME.py``, as a module (its folder on
    the import path while it loads, for its ``_common``)."""

    def load(name: str) -> ModuleType:
        sys.path.insert(0, str(BENCH_SCRIPTS))
        try:
            spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH_SCRIPTS / f"{name}.py")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        finally:
            sys.path.remove(str(BENCH_SCRIPTS))
        return module

    return load


@pytest.fixture
def spa_reference() -> dict:
    """The worked example of the NREL solar position algorithm: Reda and Andreas, "Solar
    position algorithm for solar radiation applications", Solar Energy 76 (2004) 577–589,
    table A5.1 — Golden, Colorado, 17 October 2003, 12:30:30 local time (UTC−7)."""
    return {"latitude_deg": 39.742476, "longitude_deg": -105.1786, "altitude_m": 1830.14,
            "timezone": "Etc/GMT+7", "time": "2003-10-17 12:30:30",
            "topocentric_zenith_deg": 50.11162, "topocentric_azimuth_deg": 194.34024}


@pytest.fixture
def lumped_calibration_point() -> dict:
    """The operating point of the lumped ACUREX model of the literature (Camacho, Berenguel
    and Rubio, *Advanced Control of Solar Plants*, Springer 1997): at effective irradiance
    920 W/m², inlet 185 °C and ambient 25 °C the field needs about 7 l/s for an outlet of
    260 °C. The distributed model's optical efficiency is calibrated to it."""
    return {"irradiance_w_m2": 920.0, "t_in_c": 185.0, "t_amb_c": 25.0, "t_out_c": 260.0, "flow_total_l_s": 7.0}


@pytest.fixture
def ineichen_perez() -> dict:
    """The Ineichen–Perez clear-sky beam (Ineichen and Perez, "A new airmass independent
    formulation for the Linke turbidity coefficient", Solar Energy 73 (2002) 151–157):
    DNI = b·I0·exp(−0.09·AM·(TL − 1)), b = 0.664 + 0.163/exp(−h/8000), with the absolute air
    mass of Kasten and Young (Applied Optics 28, 1989) and Spencer's (1971) extraterrestrial
    irradiance for a solar constant of 1366.1 W/m²."""
    return {"b0": 0.664, "b1": 0.163, "scale_height_m": 8000.0, "kasten_young": (0.50572, 96.07995, 1.6364),
            "solar_constant_w_m2": 1366.1,
            "spencer": (1.00011, 0.034221, 0.00128, 0.000719, 0.000077)}
