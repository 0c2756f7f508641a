"""Gravity and the Earth's radius for the point-mass equations (paper eq. 1).

    g(h) = g0 (R_e / (R_e + h))²

with h the geometric altitude above mean sea level.
"""

from __future__ import annotations

import numpy as np

from .atmosphere import G0
from .jit import kernel

R_EARTH = 6371000.0  # m, mean radius of the Earth (the paper's a_e)


def _gravity(altitude):
    return G0 * (R_EARTH / (R_EARTH + altitude)) ** 2


gravity_point = kernel(_gravity)  # compiled, for one altitude inside the kernels


def gravity(altitude):
    """Return gravitational acceleration (m/s²) at geometric altitude above sea level (m), any shape."""
    return _gravity(np.asarray(altitude, dtype=float))
