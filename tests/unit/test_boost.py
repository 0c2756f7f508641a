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


def _costs_by_numpy(grid, alt, tq, hq, lags, h0):
    """The misfit as it was computed with numpy before the compiled loop (the reference)."""
    costs = np.empty((lags.size, alt.shape[1]))
    for k, tau in enumerate(lags):
        q = tq - tau
        j = np.clip(np.searchsorted(grid, q, side="right") - 1, 0, grid.size - 2)
        w = np.clip((q - grid[j]) / (grid[j + 1] - grid[j]), 0.0, 1.0)[:, None]
        model = alt[j] * (1 - w) + alt[j + 1] * w
        model[q < grid[0]] = h0
        costs[k] = np.mean((model - hq[:, None]) ** 2, axis=0)
    return costs


def test_the_compiled_misfit_is_numpys_to_the_bit():
    from rocketid_cli.core.boost import _boost_costs
    from rocketid_cli.core.rules import BOOST_LAGS

    rng = np.random.default_rng(7)
    for _ in range(60):
        grid = np.unique(rng.uniform(0.0, 5.0, int(rng.integers(2, 300))))
        if grid.size < 2:
            continue
        alt = rng.normal(0.0, 300.0, (grid.size, int(rng.integers(1, 120)))).cumsum(axis=0)
        tq = np.sort(rng.uniform(-0.5, 5.5, int(rng.integers(1, 400))))  # some before the grid, some after
        hq = rng.normal(0.0, 500.0, tq.size)
        h0 = float(rng.normal())
        np.testing.assert_array_equal(_boost_costs(grid, alt, tq, hq, BOOST_LAGS, h0),
                                      _costs_by_numpy(grid, alt, tq, hq, BOOST_LAGS, h0))
