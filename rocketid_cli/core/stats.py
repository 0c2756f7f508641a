"""Robust statistics of sensor readings: white-noise level and a mean that a spike cannot move."""

from __future__ import annotations

import numpy as np

from .rules import MAD_TO_SIGMA, ROBUST_SIGMAS


def mad_noise(y, floor: float) -> float:
    """Return the white-noise sigma of readings ``y`` (NaN = missing) from their second
    differences, MAD_TO_SIGMA MAD(d2 y) / sqrt(6) (a second difference of white noise has
    variance 6 sigma²; a smooth signal's is near zero), and at least ``floor``."""
    d2 = np.diff(y[np.isfinite(y)], 2)
    if d2.size < 5:
        return floor
    return max(MAD_TO_SIGMA * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0), floor)


def robust_mean(x, limit: float = ROBUST_SIGMAS):
    """Return (the mean of the finite readings within ``limit`` robust sigmas (MAD_TO_SIGMA
    MAD) of their median, how many those are): as efficient as the mean on clean readings, and a
    spike does not move it."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    med = float(np.median(x))
    mad = MAD_TO_SIGMA * float(np.median(np.abs(x - med)))
    kept = x[np.abs(x - med) <= limit * mad] if mad > 0 else x[x == med]
    return float(np.mean(kept)), int(kept.size)
