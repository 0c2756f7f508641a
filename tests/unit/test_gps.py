"""The GPS channels from a logger's held fixes (rocketid_cli.core.gps)."""

from __future__ import annotations

import numpy as np

from rocketid_cli.core import gps


def _log(rate=100.0, fix_hz=1.0, speed=20.0, climb=50.0, liftoff=2.0, span=20.0):
    t = np.arange(0.0, span, 1.0 / rate)
    fix_t = np.floor(t * fix_hz) / fix_hz  # each row holds the last fix
    flying = np.clip(fix_t - liftoff, 0.0, None)
    lat0 = np.radians(32.9395)
    north = speed * flying
    raw = {"gps_altitude": 1400.0 + climb * flying, "latitude": lat0 + north / gps.EARTH_RADIUS,
           "longitude": np.full(t.size, np.radians(-106.9)), "gps_sats": np.full(t.size, 9.0), "gps_dop": np.full(t.size, 1.4)}
    return t, raw


def test_speed_and_height_at_each_new_fix():
    t, raw = _log()
    cols, rec = gps.channels(t, raw, 2.0, np.zeros(t.size))
    h, v = cols["gps_altitude"], cols["gps_speed"]
    assert rec["used"] and rec["positions"]
    k = np.isfinite(h)
    # one value per new fix (the held rows are missing; the pad's and the first flying fix are
    # the same, so one fix of the pad), above the pad's fixes
    assert k.sum() == rec["good_fixes"] == 18
    assert abs(rec["rate_hz"] - 17 / 19) < 1e-9
    assert np.allclose(h[k], 50.0 * np.clip(t[k] - 2.0, 0.0, None), atol=1e-6)
    flying = np.isfinite(v) & (t > 3.0)
    assert flying.sum() >= 15
    assert np.allclose(v[flying], 20.0, rtol=1e-3)


def test_poor_fixes_are_dropped_and_counted():
    t, raw = _log()
    bad = (t >= 10.0) & (t < 12.0)
    raw["gps_sats"][bad] = 3.0
    raw["gps_dop"][(t >= 14.0) & (t < 15.0)] = 9.0
    cols, rec = gps.channels(t, raw, 2.0, np.zeros(t.size))
    assert rec["dropped_poor"] == 3
    assert not np.isfinite(cols["gps_altitude"][bad]).any()


def test_height_only_and_too_few_fixes():
    t, raw = _log()
    only = {"gps_altitude": raw["gps_altitude"]}
    cols, rec = gps.channels(t, only, 2.0, np.zeros(t.size))
    assert set(cols) == {"gps_altitude"} and rec["positions"] is False
    raw["gps_sats"][t > 3.0] = 2.0  # the receiver lost the sky in flight
    cols, rec = gps.channels(t, raw, 2.0, np.zeros(t.size))
    assert cols == {} and not rec["used"] and "good fixes in flight" in rec["reason"]


def test_no_pad_fixes_take_the_barometer_at_the_first():
    t, raw = _log(liftoff=0.0)
    baro = np.full(t.size, 7.0)
    cols, rec = gps.channels(t, raw, 0.0, baro)
    first = np.flatnonzero(np.isfinite(cols["gps_altitude"]))[0]
    assert cols["gps_altitude"][first] == 7.0
    assert "no pad fixes" in rec["reference"]
