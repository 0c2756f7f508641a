"""Shared fixtures: simulated flights are made once per session (each takes a few seconds)."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest

from rocketid_cli.stages.simulate import simulate
from rocketid_cli.vehicle import default_vehicle, parse_vehicle
from rocketid_cli.aero_table import parse_aero_table

SHARED = Path(__file__).resolve().parents[2] / "shared"


def default_vehicle_text() -> str:
    return (resources.files("rocketid_cli.data") / "default_vehicle.toml").read_text(encoding="utf-8")


def default_table_text() -> str:
    return (resources.files("rocketid_cli.data") / "default_aero.csv").read_text(encoding="utf-8")


def vehicle_from_text(text: str, source: str = "test_vehicle.toml"):
    """Parse vehicle TOML text whose aero_table is the bundled default table."""
    return parse_vehicle(text, source, lambda name: parse_aero_table(default_table_text(), name))


def noiseless_text(extra: str = "") -> str:
    """The default vehicle with every sensor's noise set to zero (bias and delay are zero already)."""
    text = default_vehicle_text()
    channels = ["altitude", "velocity", "accel_x", "accel_y", "pitch_rate", "pitch", "alpha", "elevator"]
    text = re.sub(r'channels = \[.*\]', 'channels = [' + ", ".join(f'"{c}"' for c in channels) + ']', text)
    text += "".join(f"\n[sensors.{c}]\nnoise = 0.0\n" for c in channels)
    return text + extra


@pytest.fixture(scope="session")
def default_flight():
    """The default vehicle at its default 10 Hz, seed 3."""
    return simulate(default_vehicle(), seed=3)


@pytest.fixture(scope="session")
def noiseless_flight():
    """The default vehicle with noise off, sampled at 100 Hz, every channel logged."""
    return simulate(vehicle_from_text(noiseless_text()), seed=0, rate_hz=100.0)


SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


@pytest.fixture(scope="session")
def vendor():
    """The sample-log writer (scripts/make_sample_logs.py) as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_sample_logs", SCRIPTS / "make_sample_logs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def excited_flight():
    """The default vehicle with doublets at 50 Hz, seed 2 (the excited sample log's flight)."""
    return simulate(default_vehicle(), seed=2, rate_hz=50.0, excitation=True)


# --- markers: `python -m pytest -m "not slow"` runs the quick tests ---------------------------

TESTS = Path(__file__).resolve().parent
DIRECTORY_MARKS = {"real": ("real", "slow"), "acceptance": ("acceptance", "slow")}


def pytest_collection_modifyitems(config, items):
    """Mark every test under tests/real/ ``real`` and ``slow``, and under tests/acceptance/
    ``acceptance`` and ``slow`` (pyproject.toml registers them); a slow module elsewhere
    carries ``pytestmark = pytest.mark.slow`` of its own."""
    for item in items:
        try:
            part = Path(str(item.path)).resolve().relative_to(TESTS).parts[0]
        except ValueError:
            continue
        for name in DIRECTORY_MARKS.get(part, ()):
            item.add_marker(getattr(pytest.mark, name))
