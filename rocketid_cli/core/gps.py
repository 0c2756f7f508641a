"""A logger's GPS as telemetry channels: the geometric height above the pad and the horizontal
ground speed, one value per new fix.

Loggers write their last fix on every row (AltOS repeats it at the log's 100 Hz while the
receiver gives 1 to 10 fixes a second), so a fix is a row whose latitude, longitude or height
differs from the row before; the rows between carry no new reading and are left missing.
A fix is dropped where the receiver says it is poor: fewer than MIN_SATS satellites, or a
dilution of precision over MAX_DOP. The height is taken above the pad's fixes (their median
before liftoff) where the log has them, else above the barometer's height at the first fix,
which the metadata says. The horizontal speed is the distance between consecutive fixes
(on the local tangent plane of the first) over their interval, at the interval's middle.
"""

from __future__ import annotations

import numpy as np

MIN_SATS = 5  # satellites: a fix from fewer is dropped
MAX_DOP = 5.0  # a fix whose dilution of precision is larger is dropped
EARTH_RADIUS = 6371008.8  # m, the mean radius
MIN_FIXES = 3  # a log with fewer good fixes after liftoff has no GPS channel
INPUTS = ("gps_altitude", "latitude", "longitude", "gps_sats", "gps_dop")


def channels(t, raw: dict, liftoff, altitude) -> tuple[dict, dict]:
    """Return (columns, record): ``gps_altitude`` (m above the pad, geometric) and, where the log
    has positions, ``gps_speed`` (m/s, horizontal), each (K,) on the log's times and NaN except
    at a new fix; and the record for the metadata (fixes, rate, drops, reference). ``raw`` holds
    the converted columns of :data:`INPUTS` the map gives (``gps_altitude`` above sea level);
    ``altitude`` is the barometer's height above the pad. Empty where there is no usable GPS."""
    z = raw.get("gps_altitude")
    if z is None:
        return {}, {}
    lat, lon = raw.get("latitude"), raw.get("longitude")
    has_pos = lat is not None and lon is not None
    rows = [z] + ([lat, lon] if has_pos else [])
    fresh = np.zeros(t.size, bool)
    finite = np.all([np.isfinite(r) for r in rows], axis=0)
    for r in rows:
        change = np.concatenate([[True], r[1:] != r[:-1]])
        fresh |= change
    fresh &= finite
    poor = np.zeros(t.size, bool)
    sats, dop = raw.get("gps_sats"), raw.get("gps_dop")
    if sats is not None:
        poor |= ~(sats >= MIN_SATS)
    if dop is not None:
        poor |= ~(dop <= MAX_DOP)
    good = fresh & ~poor
    record = {"fixes": int(fresh.sum()), "dropped_poor": int((fresh & poor).sum()),
              "min_sats": MIN_SATS, "max_dop": MAX_DOP}
    after = good & (t >= liftoff) if liftoff is not None else good
    if after.sum() < MIN_FIXES:
        record["used"] = False
        record["reason"] = f"{int(after.sum())} good fixes in flight; expected at least {MIN_FIXES}"
        return {}, record
    k = np.flatnonzero(good)
    pad = k[t[k] < liftoff] if liftoff is not None else k[:0]
    if pad.size:
        ref = float(np.median(z[pad]))
        record["reference"] = f"the median of {pad.size} pad fixes"
    else:
        first = k[0]
        base = altitude[first] if np.isfinite(altitude[first]) else float(np.nanmedian(altitude[: max(first, 1) + 1]))
        ref = float(z[first] - base)
        record["reference"] = f"the barometer's height at the first fix ({t[first]:.2f} s): the log has no pad fixes"
    height = np.full(t.size, np.nan)
    height[k] = z[k] - ref
    out = {"gps_altitude": height}
    if has_pos and k.size >= 2:
        lat0, lon0 = float(lat[k[0]]), float(lon[k[0]])
        north = (lat[k] - lat0) * EARTH_RADIUS
        east = (lon[k] - lon0) * EARTH_RADIUS * np.cos(lat0)
        dt = np.diff(t[k])
        ok = dt > 0
        speed = np.hypot(np.diff(north), np.diff(east))[ok] / dt[ok]
        mid = 0.5 * (t[k][1:] + t[k][:-1])[ok]
        at = np.clip(np.searchsorted(t, mid), 0, t.size - 1)
        col = np.full(t.size, np.nan)
        col[at] = speed
        out["gps_speed"] = col
    span = t[k[-1]] - t[k[0]]
    record.update({"used": True, "good_fixes": int(k.size), "rate_hz": float((k.size - 1) / span) if span > 0 else None,
                   "positions": bool("gps_speed" in out), "pad_altitude_asl": ref})
    return out, record
