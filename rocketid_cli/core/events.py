"""Flight events and time-base facts from telemetry arrays: liftoff, burnout, apogee, gaps.

All inputs are 1-D arrays in SI units over the same time base ``t`` (s); NaN marks a
missing value. Thresholds are in the docstrings; they suit small rockets (boost above 2 g).
"""

from __future__ import annotations

import warnings

import numpy as np

from .atmosphere import G0

APOGEE_MEDIAN = 5  # readings the apogee's running median spans at least ...
APOGEE_SPAN = 0.5  # s: ... or the readings in this long, if more


def _sustained(t, mask, duration):
    """Return the first index i where ``mask`` holds for every sample in [t_i, t_i + duration]."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return None
    # Break the true runs and keep the first one long enough.
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    for s, e in zip(starts, ends):
        if t[e] - t[s] >= duration:
            return int(s)
    return None


sustained = _sustained


def detect_liftoff(t, accel_x=None, altitude=None):
    """Return the liftoff time (s) or None.

    From ``accel_x`` (specific force): the first time it exceeds 2 g for 0.2 s, walked back
    to the last sample at or below 1.2 g. Otherwise from ``altitude``: the first time it is
    20 m above the first second's median for 1 s, walked back to the last sample within
    2 m of that median.
    """
    # Each channel is judged on its own samples (a log with two time bases has each missing
    # where the other was sampled).
    if accel_x is not None and np.isfinite(accel_x).sum() > 10:
        ts, a = t[np.isfinite(accel_x)], accel_x[np.isfinite(accel_x)]
        i = _sustained(ts, a > 2.0 * G0, 0.2)
        if i is not None:
            below = np.flatnonzero(a[: i + 1] <= 1.2 * G0)
            return float(ts[below[-1]]) if below.size else float(ts[0])
    if altitude is not None and np.isfinite(altitude).sum() > 10:
        ts, h = t[np.isfinite(altitude)], altitude[np.isfinite(altitude)]
        pad = np.median(h[ts <= ts[0] + 1.0])
        i = _sustained(ts, h > pad + 20.0, 1.0)
        if i is not None:
            near = np.flatnonzero(h[: i + 1] <= pad + 2.0)
            return float(ts[near[-1]]) if near.size else float(ts[0])
    return None


def detect_burnout(t, accel_x, liftoff):
    """Return the burnout time (s) or None.

    After liftoff, the axial specific force turns negative once thrust falls below drag and
    stays negative for 0.3 s; the motor's tail-off ends where the deceleration is greatest,
    so burnout is the first time, within 1 s of that crossing, that the 0.1 s moving average
    of a_x comes within 3 % of its minimum there.
    """
    if accel_x is None or liftoff is None:
        return None
    seen = np.isfinite(accel_x)
    t, accel_x = t[seen], accel_x[seen]
    if t.size < 2:
        return None
    after = t > liftoff + 0.1
    a = accel_x
    i = _sustained(t, after & (a < 0.0), 0.3)
    if i is None:
        return None
    window = (t >= t[i]) & (t <= t[i] + 1.0) & np.isfinite(accel_x)
    idx = np.flatnonzero(window)
    dt = float(np.median(np.diff(t[idx]))) if idx.size > 1 else 0.1
    n = max(1, int(round(0.1 / dt)))
    smooth = np.convolve(accel_x[idx], np.ones(n) / n, mode="same") if idx.size >= n else accel_x[idx]
    core = slice(n // 2, idx.size - n // 2) if idx.size > n else slice(None)
    smooth = smooth[core]
    floor = smooth.min()
    k = idx[core][int(np.flatnonzero(smooth <= floor + 0.03 * abs(floor))[0])]
    return float(t[k])


def later_burns(t, accel_x, burnout, until=None, limit=4):
    """Return the burns after the first motor's ``burnout`` (s) and before ``until`` (s), as
    (ignition s, burnout s) pairs, at most ``limit``: a later stage's motor or an air-start.
    In a coast the axial specific force is the drag's, negative; another motor is a specific
    force above 2 g for 0.2 s (an ejection's shock is shorter, and comes after ``until``). Its
    ignition is the last sample at or under zero before that, its burnout as
    :func:`detect_burnout` finds the first's (None while it still burns at the log's end)."""
    if accel_x is None or burnout is None:
        return []
    seen = np.isfinite(accel_x)
    ts, a = t[seen], accel_x[seen]
    horizon = ts < (until if until is not None else np.inf)
    burns = []
    while len(burns) < limit and burnout is not None:
        after = (ts > burnout) & horizon
        i = _sustained(ts, after & (a > 2.0 * G0), 0.2)
        if i is None:
            break
        quiet = np.flatnonzero(after[: i + 1] & (a[: i + 1] <= 0.0))
        ignition = float(ts[quiet[-1]]) if quiet.size else float(ts[i])
        burnout = detect_burnout(ts, a, ignition)
        burns.append((ignition, burnout))
    return burns


def coasts(burnout, burns, end):
    """Return the unpowered stretches as (start s, end s): from each motor's burnout to the
    next one's ignition, the last to ``end``."""
    out, last = [], burnout
    for ignition, next_burnout in burns:
        out.append((last, ignition))
        if next_burnout is None:
            return out
        last = next_burnout
    out.append((last, end))
    return out


def climb_rate(t, altitude, span=0.5):
    """Return dh/dt (m/s) at every sample: the slope of a local straight-line fit to the
    finite altitudes within ``span`` s either side (NaN where fewer than 3 samples)."""
    ok = np.isfinite(altitude)
    ts, h = t[ok], altitude[ok]
    out = np.full(t.shape, np.nan)
    if ts.size < 3:
        return out
    # Running sums over the window [t - span, t + span] give each local least-squares slope at once.
    lo = np.searchsorted(ts, ts - span)
    hi = np.searchsorted(ts, ts + span, side="right")
    tc = ts - ts[0]
    cs = lambda y: np.concatenate([[0.0], np.cumsum(y)])  # noqa: E731
    n, st, sh, stt, sth = hi - lo, cs(tc), cs(h), cs(tc * tc), cs(tc * h)
    s_t, s_h = st[hi] - st[lo], sh[hi] - sh[lo]
    s_tt, s_th = stt[hi] - stt[lo], sth[hi] - sth[lo]
    den = n * s_tt - s_t**2
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.where((n >= 3) & (den > 0), (n * s_th - s_t * s_h) / den, np.nan)
    out[ok] = slope
    return out


def detect_burnout_altitude(t, altitude, liftoff, apogee_time=None):
    """Return the burnout time (s) from the altitude alone, or None: where the climb rate
    (:func:`climb_rate`) is greatest in the first half of the climb from liftoff to apogee.
    The speed peaks where the thrust falls to the drag and weight, in the motor's tail-off;
    a motor burns for less than half the climb, and a barometer's jumps near Mach 1 or at
    apogee must not read as the peak."""
    if liftoff is None or altitude is None:
        return None
    up = t >= liftoff
    if apogee_time is not None:
        up &= t <= liftoff + 0.5 * (apogee_time - liftoff)
    v = climb_rate(t, altitude)
    v = np.where(up, v, np.nan)
    if not np.isfinite(v).any():
        return None
    k = int(np.nanargmax(v))
    return float(t[k]) if t[k] > liftoff else None


def detect_apogee(t, altitude):
    """Return (apogee time s, apogee altitude m) or (None, None) without altitude: the top of
    the climb is found as the highest point of the altitude's running median over APOGEE_SPAN
    s (at least APOGEE_MEDIAN readings), so that neither a spike of a few readings nor a
    recovery event's pressure transient after the apogee (an ejection charge can read
    hundreds of metres high for a few tenths of a second) is taken for it, where the log's
    maximum would be. The apogee is then the highest point, within APOGEE_SPAN s of there, of
    the running median over APOGEE_MEDIAN readings."""
    if altitude is None or not np.isfinite(altitude).any():
        return None, None
    y = np.asarray(altitude, dtype=float)
    ok = np.isfinite(y)
    t, y = np.asarray(t, dtype=float)[ok], y[ok]  # the readings alone: another channel's rows between them are no span
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    width = max(APOGEE_MEDIAN, 2 * int(round(APOGEE_SPAN / (2 * step))) + 1) if step > 0 else APOGEE_MEDIAN
    # A window's median is at most its highest reading, so only the readings within half a
    # window of one as high as the median at the log's highest reading can hold the top: an
    # hour on the pad costs nothing.
    floor = running_median(y, width, np.array([int(np.argmax(y))]))[0]
    reach = np.concatenate([[0], np.cumsum(y >= floor)])
    half = width // 2
    idx = np.arange(y.size)
    could = np.flatnonzero(reach[np.minimum(idx + half + 1, y.size)] > reach[np.maximum(idx - half, 0)])
    top = int(could[int(np.argmax(running_median(y, width, could)))])
    near = np.flatnonzero(np.abs(t - t[top]) <= APOGEE_SPAN)  # the top of the climb ...
    smooth = running_median(y, APOGEE_MEDIAN, near)  # ... read with the short median, which a peak lowers less
    k = int(np.argmax(smooth))
    return float(t[near[k]]), float(smooth[k])


def running_median(y, width: int, at=None):
    """The median of each reading of ``y`` (or of those at the indices ``at``) and its
    neighbours, ``width`` (odd) readings in all, missing readings passed over (NaN where none
    is present)."""
    half = width // 2
    padded = np.concatenate([np.full(half, np.nan), y, np.full(half, np.nan)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, width)
    if at is not None:
        windows = windows[at]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a window with no reading gives NaN
        return np.nanmedian(windows, axis=1)


def find_gaps(t, min_gap=0.15, factor=3.0):
    """Return the time gaps as a list of (start s, end s): steps longer than
    max(``factor`` x the median step, ``min_gap``)."""
    if t.size < 3:
        return []
    dt = np.diff(t)
    threshold = max(factor * float(np.median(dt)), min_gap)
    k = np.flatnonzero(dt > threshold)
    return [(float(t[i]), float(t[i + 1])) for i in k]


def in_gaps(t, gaps):
    """Return a mask of the times ``t`` that fall strictly inside one of ``gaps``."""
    mask = np.zeros(np.shape(t), dtype=bool)
    for a, b in gaps:
        mask |= (t > a) & (t < b)
    return mask


def mode_fraction(values):
    """Return the fraction of finite samples that equal the most common value (1.0 if < 2)."""
    v = values[np.isfinite(values)]
    if v.size < 2:
        return 1.0
    _, counts = np.unique(v, return_counts=True)
    return float(counts.max() / v.size)
