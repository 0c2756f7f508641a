"""Gravity and the Earth's radius for the point-mass equations (paper eq. 1).

    g(h) = g0 (R_e / (R_e + h))²

with h the geometric altitude above mean sea level.
"""

from __future__ import annotations

import numpy as np

from .atmosphere import G0

R_EARTH = 6371000.0  # m, mean radius of the Earth (the paper's a_e)


def gravity(altitude):
    """Return gravitational acceleration (m/s²) at geometric altitude above sea level (m)."""
    h = np.asarray(altitude, dtype=float)
    return G0 * (R_EARTH / (R_EARTH + h)) ** 2
