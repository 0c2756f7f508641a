"""The boost fit on a coarser integration grid (the causal mode's, for fast streams) agrees
with the fit at every reading, and leaves a slower log's fit as it was."""

import numpy as np
import pytest

from rocketid_cli.core.boost import fit_boost
from rocketid_cli.stages.simulate import simulate
from rocketid_cli.vehicle import default_vehicle


def _args(sim):
    c, m = sim.columns, sim.metadata
    v = default_vehicle()
    return (np.asarray(c["time"], dtype=float), np.asarray(c["accel_x"], dtype=float), np.asarray(c["altitude"], dtype=float),
            m["liftoff_time"], m["burnout_time"], m["burnout_time"] + 0.5, v.site_altitude, np.radians(v.launch.elevation_deg),
            v.launch.rail_length)


@pytest.fixture(scope="module")
def fast_flight():
    return simulate(default_vehicle(), seed=4, rate_hz=1000.0)


def test_a_200_hz_grid_agrees_with_the_1_khz_readings(fast_flight):
    full = fit_boost(*_args(fast_flight))
    coarse = fit_boost(*_args(fast_flight), max_step=0.005)
    assert coarse.speed == pytest.approx(full.speed, rel=2e-3)
    assert coarse.flight_path == pytest.approx(full.flight_path, abs=2e-3)
    assert abs(coarse.delay - full.delay) <= full.grid_step


def test_a_grid_finer_than_the_readings_changes_nothing(default_flight):
    assert fit_boost(*_args(default_flight), max_step=0.005) == fit_boost(*_args(default_flight))
