import numpy as np

from rocketid_cli.core import inputs


def _surface(t):
    """A servo-like elevator: a slow program plus a smoothed step, in rad."""
    return 0.02 * np.sin(0.8 * t) + 0.01 * np.tanh((t - 5.0) / 0.05)


def test_the_estimate_removes_most_of_the_noise_at_100_hz():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 10.0, 0.01)
    y = _surface(t) + rng.normal(0.0, 0.001, t.size)
    est, q, kept = inputs.smooth_input(t, y, 0.001)
    err = np.sqrt(np.mean((est - _surface(t)) ** 2))
    assert err < 0.6 * 0.001, f"expected the error well under the 1 mrad noise, got {err:.2e}"
    assert kept < inputs.WORTH_IT and q > 0
    # the 0.1 s fixed lag gives the two-sided (zero-phase) smoother's estimate
    two_sided, _, _ = inputs.smooth_input(t, y, 0.001, lag=5.0)
    assert np.sqrt(np.mean((est - two_sided) ** 2)) < 0.2 * 0.001


def test_a_surface_jumping_at_every_sample_is_not_worth_estimating():
    # a surface that jumps at every sample: no estimate can beat the readings, and the model says so
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 30.0, 0.1)
    y = rng.normal(0.0, 0.01, t.size) + rng.normal(0.0, 0.001, t.size)  # a new surface position every sample
    _, _, kept = inputs.smooth_input(t, y, 0.001)
    assert kept > inputs.WORTH_IT


def test_missing_readings_are_estimated_from_their_neighbours():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 10.0, 0.01)
    y = _surface(t) + rng.normal(0.0, 0.001, t.size)
    y[200:230] = np.nan
    est, _, _ = inputs.smooth_input(t, y, 0.001)
    assert np.all(np.isfinite(est))
    assert np.max(np.abs(est[200:230] - _surface(t)[200:230])) < 0.003


def test_a_noiseless_input_is_left_as_it_is():
    t = np.arange(0.0, 10.0, 0.01)
    y = _surface(t)
    est, _, _ = inputs.smooth_input(t, y, 1e-6)
    assert np.max(np.abs(est - y)) < 1e-5


def test_the_one_dimensional_search_finds_an_interior_and_an_edge_minimum():
    assert abs(inputs._argmin(lambda x: (x - 3.3) ** 2, -7.0, 21.0) - 3.3) < 0.02
    assert abs(inputs._argmin(lambda x: x, -7.0, 21.0) - -7.0) < 0.02


def test_spikes_are_found_beside_dropouts_and_steps_and_slopes_are_kept():
    rng = np.random.default_rng(2)
    y = 0.3 * np.arange(200.0) + rng.normal(0.0, 0.01, 200)  # a steady slope
    y[100:] += 5.0  # a step
    y[[40, 60, 150]] += 2.0  # spikes: alone, beside one dropout, beside two
    y[[61, 148, 149]] = np.nan
    found = inputs.isolated_spikes(y, 0.01, 10.0)
    assert set(np.flatnonzero(found)) == {40, 60, 150}
    y[[40, 60, 150]] -= 2.0
    assert not inputs.isolated_spikes(y, 0.01, 10.0).any()
