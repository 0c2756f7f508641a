"""Resampling onto a uniform grid, with anti-alias filtering when downsampling.

Each contiguous segment of the log (between time gaps) is put on a uniform grid at its own
median rate by linear interpolation, low-passed with a zero-phase 4th-order Butterworth
filter at 0.4 x the new rate when the new rate is lower (scipy.signal.sosfiltfilt), and
read off at the new grid's times. Grid points inside a gap, or nearest to a missing
sample, are missing: a gap stays a gap.
"""

from __future__ import annotations

import numpy as np

from .events import in_gaps


def uniform_grid(t0, t1, rate_hz):
    """Return the grid times k / rate_hz within [t0, t1]."""
    k0 = int(np.ceil(t0 * rate_hz - 1e-9))
    k1 = int(np.floor(t1 * rate_hz + 1e-9))
    return np.arange(k0, k1 + 1) / rate_hz


def _segments(t, gaps):
    edges = [0]
    for a, _ in gaps:
        edges.append(int(np.searchsorted(t, a, side="right")))
    edges.append(t.size)
    return [(edges[i], edges[i + 1]) for i in range(len(edges) - 1) if edges[i + 1] > edges[i]]


def resample(t, columns, rate_hz, gaps):
    """Resample ``columns`` (name -> array over ``t``) onto a uniform grid at ``rate_hz``.

    Returns (new time array, dict of new arrays).
    """
    grid = uniform_grid(t[0], t[-1], rate_hz)
    out = {name: np.full(grid.shape, np.nan) for name in columns}
    for i0, i1 in _segments(t, gaps):
        ts = t[i0:i1]
        sel = (grid >= ts[0]) & (grid <= ts[-1])
        if not sel.any():
            continue
        tg = grid[sel]
        native = 1.0 / float(np.median(np.diff(ts))) if ts.size > 1 else rate_hz
        if ts.size > 1:
            j = np.clip(np.searchsorted(ts, tg), 1, ts.size - 1)
            nearest = np.where(tg - ts[j - 1] <= ts[j] - tg, j - 1, j)
        else:
            nearest = np.zeros(tg.shape, dtype=int)
        for name, y in columns.items():
            ys = y[i0:i1]
            ok = np.isfinite(ys)
            if ok.sum() < 2:
                continue
            filled = np.interp(ts, ts[ok], ys[ok])
            if rate_hz < native and ts.size > 27:
                from scipy import signal  # imported here: it costs 0.6 s, and only downsampling needs it

                fine = uniform_grid(ts[0], ts[-1], native)
                yf = np.interp(fine, ts, filled)
                sos = signal.butter(4, 0.4 * rate_hz, fs=native, output="sos")
                yf = signal.sosfiltfilt(sos, yf)
                values = np.interp(tg, fine, yf)
            else:
                values = np.interp(tg, ts, filled)
            values[~ok[nearest]] = np.nan
            out[name][np.flatnonzero(sel)] = values
    inside = in_gaps(grid, gaps)
    for name in out:
        out[name][inside] = np.nan
    return grid, out
