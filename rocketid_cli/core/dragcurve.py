"""The drag curve Cd(Mach) by output error: the second estimator beside the filter.

The coast is flown from the reconstructed path's state at the window's start by the zero-lift
point mass whose drag coefficient is a curve of Mach with constant coefficients, a linear
B-spline (the coefficients are cd at KNOTS Mach numbers, spaced so that each interval holds
the same share of the coast's readings), and the flown trajectory is fitted to the readings:

    dh/dt = V sin(gamma),  dV/dt = -q S cd(M) / m - g sin(gamma),  dgamma/dt = -g cos(gamma) / V,
    accel_x = -q S cd(M) / m + b,   altitude = h,   gps_altitude = h.

Maximum likelihood with each channel's noise unknown (Gauss-Newton by scipy's trust-region
least squares, the noise from the residuals, three passes), as FVSysID and SIDPAC fit output
error. The start (h, V, gamma) and the accelerometer's bias are parameters too, with the path's
sigma as their prior; the knots have none beyond a generic, weak one (cd 0.5 +- 1), so the
coefficient table and [launch] do not steer the curve. The sigma band is the inverse of the
information, each channel's weight corrected for its residuals' colour (Morelli: coloured
residuals overstate the information by about (1 + rho) / (1 - rho) for a lag-one correlation
rho).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .atmosphere import G0, air_point
from .jit import kernel
from .stats import colour_inflation

KNOT_SECONDS = 2.5  # s of coast per knot (placed by the dynamic pressure: knots_for)
MAX_KNOTS = 8
MIN_KNOTS = 2
CD_PRIOR = (0.5, 1.0)
STEP = 0.02  # s
NOISE_FLOOR = {"accel_x": 0.02, "altitude": 0.3, "gps_altitude": 1.0}
BARO_MACH = 0.8  # the barometer's readings at this Mach number or more are not fitted (its port)


@dataclass(frozen=True)
class DragCurve:
    mach: np.ndarray  # (K,) the knots
    cd: np.ndarray  # (K,)
    cd_std: np.ndarray  # (K,)
    start: dict  # the fitted start: altitude, velocity, flight_path (value, std)
    bias: tuple  # the accelerometer's (value, std) or None
    rms: dict  # channel -> RMS residual
    noise: dict  # channel -> the noise its residuals show (colour included)
    colour: dict  # channel -> the sigma's inflation for its residuals' colour
    cost: float  # the negative log-likelihood per reading (Gaussian, each channel its own noise)
    apogee: float  # m above the site: the fitted trajectory's highest point
    readings: dict

    def at(self, mach):
        return np.interp(mach, self.mach, self.cd)

    def record(self) -> dict:
        return {"mach": self.mach.tolist(), "cd": self.cd.tolist(), "cd_std": self.cd_std.tolist(), "start": self.start,
                "accel_bias": None if self.bias is None else {"value": self.bias[0], "std": self.bias[1]},
                "rms": self.rms, "noise": self.noise, "residual_colour": self.colour, "readings": self.readings,
                "neg_log_likelihood_per_reading": self.cost, "apogee": self.apogee,
                "method": "output error: the coast flown with cd a linear B-spline in Mach, maximum likelihood"}


@kernel
def fly_coast(dts, x0, knots, cd, mass, area, site, dtemp):
    """Fly the zero-lift point mass (RK4, steps ``dts``) from ``x0`` (h, V, gamma) with cd the
    linear B-spline (``knots`` Mach, ``cd``), ``mass`` per step; return (steps + 1, 4): h, V,
    gamma, and the axial specific force."""
    n = dts.size + 1
    out = np.empty((n, 4))
    h, v, g = x0[0], x0[1], x0[2]
    for i in range(n):
        m = mass[min(i, n - 2)]
        here = air_point(h, site, dtemp)
        rho, a = here[2], here[3]
        f = -0.5 * rho * v * v * area * np.interp(v / a, knots, cd) / m
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = h, v, g, f
        if i == n - 1:
            break
        dt = dts[i]
        k = np.empty((4, 3))
        hh, vv, gg = h, v, g
        for s in range(4):
            if s == 1 or s == 2:
                hh, vv, gg = h + 0.5 * dt * k[s - 1, 0], v + 0.5 * dt * k[s - 1, 1], g + 0.5 * dt * k[s - 1, 2]
            elif s == 3:
                hh, vv, gg = h + dt * k[2, 0], v + dt * k[2, 1], g + dt * k[2, 2]
            vs = max(vv, 1.0)
            st = air_point(hh, site, dtemp)
            drag = 0.5 * st[2] * vs * vs * area * np.interp(vs / st[3], knots, cd) / m
            k[s, 0] = vs * math.sin(gg)
            k[s, 1] = -drag - G0 * math.sin(gg)
            k[s, 2] = -G0 * math.cos(gg) / vs
        h += dt / 6.0 * (k[0, 0] + 2 * k[1, 0] + 2 * k[2, 0] + k[3, 0])
        v += dt / 6.0 * (k[0, 1] + 2 * k[1, 1] + 2 * k[2, 1] + k[3, 1])
        g += dt / 6.0 * (k[0, 2] + 2 * k[1, 2] + 2 * k[2, 2] + k[3, 2])
        v = max(v, 1.0)
    return out


def knots_for(mach_path) -> np.ndarray:
    """Knots at equal shares of the coast's drag information in Mach: quantiles of the Mach
    number weighted by its square (the dynamic pressure, for a given height), so that the slow
    stretch by the apogee, which carries little drag, does not take the knots; the range's ends
    included."""
    seconds = mach_path.size * STEP
    k = int(np.clip(round(seconds / KNOT_SECONDS), MIN_KNOTS, MAX_KNOTS))
    order = np.argsort(mach_path)
    m = mach_path[order]
    share = np.cumsum(m**2)
    share = share / share[-1]
    inner = np.interp(np.linspace(0.0, 1.0, k)[1:-1], share, m)
    knots = np.unique(np.round(np.concatenate([[m[0]], inner, [m[-1]]]), 4))
    if knots.size < 2:
        knots = np.array([knots[0] - 0.01, knots[0] + 0.01])
    return knots


def fit(t, channels, t0, t1, start, start_std, mass, area, site, dtemp, bias_prior=None, cd_guess=0.5):
    """Fit the drag curve to the readings (``t`` (K,), ``channels``: accel_x, altitude,
    gps_altitude as the filter takes them, NaN where missing) from ``t0`` to ``t1``; ``start``
    and ``start_std``: (h, V, gamma) at ``t0`` and their sigma (the reconstructed path's);
    ``mass`` (K,) kg; ``bias_prior`` (value, sigma) of the accelerometer's. None where the
    window is too short or holds no reading to fit."""
    from scipy.optimize import least_squares

    grid = np.arange(t0, t1 + 1e-9, STEP)
    if grid.size < 20:
        return None
    dts = np.diff(grid)
    m = np.interp(grid, t, mass)
    obs = {}
    for c in ("accel_x", "altitude", "gps_altitude"):
        y = channels.get(c)
        if y is None:
            continue
        k = np.flatnonzero((t >= t0) & (t <= t1) & np.isfinite(y))
        if c != "gps_altitude" and k.size > 20 * (t1 - t0):  # thinned to about 20 Hz
            k = k[np.unique(np.round((t[k] - t0) * 20.0), return_index=True)[1]]
        if k.size >= 5:
            obs[c] = (t[k], y[k])
    if not obs:
        return None
    use_bias = "accel_x" in obs and bias_prior is not None
    # first guess of the Mach range: fly the start with the guess
    x0 = np.asarray(start, float)
    guess = fly_coast(dts, x0, np.array([0.0, 5.0]), np.array([cd_guess, cd_guess]), m, area, site, dtemp)
    sound = np.array([air_point(h, site, dtemp)[3] for h in guess[:, 0]])
    knots = knots_for(guess[:, 1] / sound)
    K = knots.size
    names = [f"cd@{k:.3f}" for k in knots] + ["h0", "V0", "gamma0"] + (["bias"] if use_bias else [])
    prior = np.concatenate([np.full(K, CD_PRIOR[0]), x0, [bias_prior[0]] if use_bias else []])
    prior_std = np.concatenate([np.full(K, CD_PRIOR[1]), np.maximum(np.asarray(start_std, float), [1.0, 0.5, 0.002]),
                                [max(bias_prior[1], 0.01)] if use_bias else []])
    lo = np.concatenate([np.full(K, 0.01), [x0[0] - 2000, 1.0, -math.pi / 2], [-5.0] if use_bias else []])
    hi = np.concatenate([np.full(K, 5.0), [x0[0] + 2000, 3000.0, math.pi / 2], [5.0] if use_bias else []])
    p0 = np.clip(np.concatenate([np.full(K, cd_guess), x0, [bias_prior[0]] if use_bias else []]), lo + 1e-9, hi - 1e-9)
    noise = {c: NOISE_FLOOR[c] * 10 for c in obs}
    weight = {}

    def flown(p):
        return fly_coast(dts, p[K:K + 3].copy(), knots, p[:K].copy(), m, area, site, dtemp)

    def predict(p):
        path = flown(p)
        out = {}
        for c, (tc, _) in obs.items():
            if c == "accel_x":
                out[c] = np.interp(tc, grid, path[:, 3]) + (p[-1] if use_bias else 0.0)
            else:
                out[c] = np.interp(tc, grid, path[:, 0])
        return out, path

    if "altitude" in obs:  # the barometer's readings at speed are not fitted (its port)
        sound0 = np.interp(obs["altitude"][0], grid, guess[:, 1] / sound)
        weight["altitude"] = (sound0 < BARO_MACH).astype(float)

    def residuals(p):
        pred, _ = predict(p)
        parts = [(pred[c] - obs[c][1]) / noise[c] * weight.get(c, 1.0) for c in obs]
        parts.append((p - prior) / prior_std)
        return np.concatenate(parts)

    p = p0
    colour = {c: 1.0 for c in obs}
    for _ in range(3):
        sol = least_squares(residuals, p, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=100)
        p = sol.x
        pred, _ = predict(p)
        for c in obs:
            r = (pred[c] - obs[c][1])[weight.get(c, np.ones(obs[c][0].size)) > 0]
            colour[c] = colour_inflation(r) if r.size > 3 else 1.0
            noise[c] = max(float(np.sqrt(np.mean(r**2))) if r.size else NOISE_FLOOR[c], NOISE_FLOOR[c]) * colour[c]
    sol = least_squares(residuals, p, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=100)
    p = sol.x
    J = sol.jac
    cov = np.linalg.pinv(J.T @ J)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    pred, path = predict(p)
    rms, cost, n = {}, 0.0, 0
    for c in obs:
        w = weight.get(c, np.ones(obs[c][0].size)) > 0
        r = (pred[c] - obs[c][1])[w]
        rms[c] = float(np.sqrt(np.mean(r**2))) if r.size else float("nan")
        s = noise[c] / colour[c]
        cost += float(np.sum(0.5 * (r / s) ** 2 + math.log(s)))
        n += r.size
    start_fit = {"altitude": (float(p[K]), float(std[K])), "velocity": (float(p[K + 1]), float(std[K + 1])),
                 "flight_path": (float(p[K + 2]), float(std[K + 2]))}
    return DragCurve(knots, p[:K].copy(), std[:K].copy(), start_fit, (float(p[-1]), float(std[-1])) if use_bias else None,
                     rms, {c: float(v) for c, v in noise.items()}, colour, cost / max(n, 1), float(path[:, 0].max()),
                     {c: int(obs[c][0].size) for c in obs})
