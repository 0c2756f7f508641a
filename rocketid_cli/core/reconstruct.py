"""Trajectory reconstruction: integrate the contract's equations with given aerodynamics.

Two modes (docs/method.md, "reconstruct"):

- ``attitude``: the pitch phi(t) is an input (from the log); only the translational states
  ``[h, V, gamma]`` are integrated, with alpha = phi(t) - gamma:

      dh/dt = V sin(gamma),  dV/dt = -D/m - g sin(gamma),
      dgamma/dt = L/(m V) - (g/V - V/r) cos(gamma)

  With no attitude at all (``phi`` is None) the vehicle is a zero-lift point mass.
- ``full``: all five states ``[h, V, phi, alpha, omega]`` of :mod:`.eom`, with the elevator
  replayed and the moment from the coefficients.

``coeffs(t, mach, alpha, elevator, omega, V) -> (cl, cd, cm)`` gives the aerodynamics (a
table, or the identified model); inputs are linearly interpolated between samples, and RK4
takes substeps of at most ``max_step`` seconds.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from . import eom
from .atmosphere import air_point
from .rk4 import rk4_step


class Lerp:
    """``np.interp(x, xp, fp)`` at one point at a time, to the bit, on Python floats: an
    integrator's inner loop calls it tens of thousands of times, where numpy's call costs
    more than the arithmetic. Held at the ends, as np.interp is."""

    __slots__ = ("xp", "fp", "last")

    def __init__(self, xp, fp):
        self.xp, self.fp = [float(v) for v in xp], [float(v) for v in fp]
        self.last = len(self.xp) - 1

    def __call__(self, x):
        xp, fp = self.xp, self.fp
        j = bisect_right(xp, x) - 1  # xp[j] <= x < xp[j + 1], as numpy's search
        if j < 0:
            return fp[0]
        if j >= self.last:
            return fp[-1]
        if xp[j] == x:
            return fp[j]
        return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j]


def integrate(t, x0, mode, coeffs, mass, airframe, elevator=None, pitch=None, max_step=0.01):
    """Integrate from ``x0`` at ``t[0]`` and return the states at every ``t`` (K, n).

    ``mode`` is "attitude" (x = [h, V, gamma], ``pitch`` (K,) or None) or "full"
    (x = [h, V, phi, alpha, omega]). ``mass`` and ``elevator`` are (K,) arrays.
    """
    S, L, inertia, site = airframe.reference_area, airframe.reference_length, airframe.inertia, airframe.site_altitude
    dtemp = airframe.temperature_offset
    mass_of = Lerp(t, mass)
    de_of = (lambda tt: 0.0) if elevator is None else Lerp(t, elevator)
    pitch_of = None if pitch is None else Lerp(t, pitch)

    def f(tt, x):
        h, v = x[0], max(x[1], eom.MIN_SPEED)
        _, _, rho, sound = air_point(h, site, dtemp)
        q = 0.5 * rho * v * v
        m = mass_of(tt)
        de = de_of(tt)
        if mode == "attitude":
            gamma = x[2]
            alpha = 0.0 if pitch_of is None else pitch_of(tt) - gamma
            cl, cd, _ = coeffs(tt, v / sound, alpha, de, 0.0, v)
            return np.array(eom.point_mass(h, v, gamma, q * S * cl, q * S * cd, m, site))
        cl, cd, cm = coeffs(tt, v / sound, x[3], de, x[4], v)
        lift, drag, moment = eom.loads(q, cl, cd, cm, S, L)
        xx = x.copy()
        xx[1] = v
        return eom.rhs(xx, lift, drag, moment, 0.0, m, inertia, site)

    out = np.empty((t.size, len(x0)))
    x = np.array(x0, dtype=float)
    out[0] = x
    for k in range(1, t.size):
        dt = t[k] - t[k - 1]
        n = max(1, int(np.ceil(dt / max_step - 1e-9)))
        h = dt / n
        for j in range(n):
            x = rk4_step(f, t[k - 1] + j * h, x, h)
        out[k] = x
    return out


def coast_to_apogee(t0, h0, v0, gamma0, cd_of, mass, airframe, step=0.05, limit=600.0):
    """Fly a zero-lift point mass from (h0, v0, gamma0) at ``t0`` until its climb stops, and
    return (time, altitude) of its apogee (the peak of a parabola through the highest of the last five
    steps), or None if it does not stop climbing within ``limit`` s. ``cd_of(t, mach, v)``
    gives the drag coefficient; ``mass`` is constant (a coast). Already falling: None. Climbing
    is sin(gamma) > 0: a path past the vertical (gamma over 90 degrees) still climbs."""
    S, site, dtemp = airframe.reference_area, airframe.site_altitude, airframe.temperature_offset
    if not np.sin(gamma0) > 0.0:
        return None

    def f(tt, x):
        h, v = x[0], max(x[1], eom.MIN_SPEED)
        _, _, rho, sound = air_point(h, site, dtemp)
        return np.array(eom.point_mass(h, v, x[2], 0.0, 0.5 * rho * v * v * S * cd_of(tt, v / sound, v), mass, site))

    ts, hs = [t0], [h0]
    x = np.array([h0, v0, gamma0], dtype=float)
    tt = t0
    while tt < t0 + limit:
        x = rk4_step(f, tt, x, step)
        tt += step
        ts.append(tt)
        hs.append(float(x[0]))
        if np.sin(x[2]) <= 0.0:
            return peak(np.array(ts[-5:]), np.array(hs[-5:]))
    return None


def peak(t, y):
    """Return (time, value) of the maximum of ``y``, refined by a parabola through its neighbours."""
    k = int(np.nanargmax(y))
    if 0 < k < y.size - 1:
        t3, y3 = t[k - 1:k + 2], y[k - 1:k + 2]
        a, b, c = np.polyfit(t3 - t[k], y3, 2)
        if a < 0:
            dt = -b / (2 * a)
            return float(t[k] + dt), float(c - b * b / (4 * a))
    return float(t[k]), float(y[k])
