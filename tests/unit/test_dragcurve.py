"""The drag curve by output error (rocketid_cli.core.dragcurve): a coast flown with a known
curve is fitted back to it, within its sigma band, and the band is not a token."""

from __future__ import annotations

import numpy as np

from rocketid_cli.core import dragcurve
from rocketid_cli.core.atmosphere import air_point


def _coast(bias=0.15, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 14.0, 0.01)
    knots = np.array([0.0, 1.3])  # a straight curve, which every knot placement represents exactly
    cd = np.array([0.36, 0.62])
    x0 = np.array([800.0, 330.0, 1.35])
    mass = np.full(t.size, 12.0)
    path = dragcurve.fly_coast(np.diff(t), x0, knots, cd, mass, 0.0154, 1400.0, 0.0)
    accel = path[:, 3] + bias + rng.normal(0.0, 0.3, t.size)
    baro = path[:, 0] + rng.normal(0.0, 1.0, t.size)
    sound = np.array([air_point(h, 1400.0, 0.0)[3] for h in path[:, 0]])
    return t, {"accel_x": accel, "altitude": baro}, x0, mass, (knots, cd), path[:, 1] / sound


def test_recovers_the_curve_it_was_flown_with():
    t, ch, x0, mass, (knots, cd), mach = _coast()
    fit = dragcurve.fit(t, ch, 0.0, 13.99, x0 + [5.0, -3.0, 0.01], (10.0, 5.0, 0.02), mass, 0.0154, 1400.0, 0.0, (0.0, 0.3))
    true = np.interp(fit.mach, knots, cd)
    loaded = fit.mach > 0.45  # where the dynamic pressure carries the drag
    assert loaded.sum() >= 3
    err = np.abs(fit.cd - true)[loaded]
    assert np.all(err < 4 * fit.cd_std[loaded] + 0.005), (fit.cd, true, fit.cd_std)
    assert np.all(err / true[loaded] < 0.03)
    assert np.all(fit.cd_std[loaded] > 1e-4)  # an honest band, not a token one
    assert abs(fit.bias[0] - 0.15) < 4 * fit.bias[1] + 0.01
    assert abs(fit.start["velocity"][0] - 330.0) < 2.0


def test_knots_follow_the_coasts_readings():
    t, ch, x0, mass, _, mach = _coast()
    knots = dragcurve.knots_for(mach)
    assert dragcurve.MIN_KNOTS <= knots.size <= dragcurve.MAX_KNOTS
    assert knots[0] == round(mach.min(), 4) and knots[-1] == round(mach.max(), 4)
    assert np.all(np.diff(knots) > 0)


def test_too_short_a_window_is_no_fit():
    t, ch, x0, mass, _, _ = _coast()
    assert dragcurve.fit(t, ch, 0.0, 0.2, x0, (1, 1, 0.01), mass, 0.0154, 1400.0, 0.0) is None
