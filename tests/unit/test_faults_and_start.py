"""Short faults before the gate, the spike-proof apogee, and the start's speed and alpha."""

import numpy as np

from rocketid_cli.core import events, inputs
from rocketid_cli.core.initial import speed_and_alpha


def test_a_fault_of_two_or_three_samples_is_found_and_a_step_is_kept():
    rng = np.random.default_rng(1)
    y = rng.normal(0.0, 0.1, 200)
    y[50:52] += 40.0  # two samples out, then back
    y[120:123] -= 30.0  # three
    y[160:] += 25.0  # a step that stays
    y[80] = np.nan  # a missing reading beside nothing in particular
    mask = inputs.short_faults(y, 2.0, 3)
    assert set(np.flatnonzero(mask)) == {50, 51, 120, 121, 122}


def test_a_fault_beside_a_dropout_is_found():
    y = np.zeros(40)
    y[10:14] = np.nan
    y[14] = 50.0
    assert np.flatnonzero(inputs.short_faults(y, 1.0, 3)).tolist() == [14]


def test_the_apogee_is_not_an_altitude_spike():
    t = np.arange(0.0, 30.0, 0.1)
    h = 2000.0 - 5.0 * (t - 20.0) ** 2
    h[80] += 1500.0  # a spike at 8 s, higher than the apogee
    at, top = events.detect_apogee(t, h)
    assert abs(at - 20.0) < 0.15 and abs(top - 2000.0) < 1.0


def test_the_start_blends_a_steep_climb_with_the_boost_speed_and_a_small_alpha():
    # At 80 deg, alpha = pitch - asin(climb / V) turns a 2 % speed error into about 6 deg.
    pitch, v_true = np.radians(80.0), 250.0
    climb = v_true * np.sin(pitch)
    v, a = speed_and_alpha(climb, pitch, 0.98 * v_true, 0.05 * v_true)
    assert abs(np.degrees(a)) < 1.0 and abs(v / v_true - 1) < 0.01, (v, np.degrees(a))
    # At a shallow path the climb rate pins alpha, and a real alpha is found.
    pitch = np.radians(30.0)
    climb = v_true * np.sin(pitch - np.radians(3.0))
    v, a = speed_and_alpha(climb, pitch, v_true, 0.05 * v_true)
    assert abs(np.degrees(a) - 3.0) < 1.0, np.degrees(a)
