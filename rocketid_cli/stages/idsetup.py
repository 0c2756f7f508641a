"""Setting the identification filter up from the data: model choice, window, priors, noise, initial state.

Everything here reads telemetry and the vehicle and returns numbers for the filter of
:mod:`rocketid_cli.core.filter`; the choices are documented in the README ("identify").
"""

from __future__ import annotations

import tomllib

import numpy as np

from ..core import events
from ..core.atmosphere import G0, isa
from ..core.filter import HOLDS
from ..errors import InputError, UsageError
from .common import present

MEASURED = ("accel_x", "accel_y", "altitude", "velocity", "pitch_rate", "pitch", "alpha")
UNITS = {"accel_x": "m/s^2", "accel_y": "m/s^2", "altitude": "m", "velocity": "m/s", "pitch_rate": "rad/s", "pitch": "rad", "alpha": "rad"}
COLLINEAR = 0.9  # |r| of alpha and the elevator above which auto chooses the lumped model
# Generic priors (value, one sigma) where the vehicle has no coefficient table: a finned
# rocket with L_ref its length; wide enough to cover most small rockets.
GENERIC_PRIORS = {
    "cl_alpha": (10.0, 10.0), "cl_delta_e": (3.0, 6.0), "cd0": (0.5, 0.3), "cd_alpha2": (2.0, 4.0),
    "cm_alpha": (-2.0, 4.0), "cm_delta_e": (-2.0, 4.0), "cm_q": (-10.0, 20.0), "cl_alpha_star": (8.0, 10.0),
}
PRIOR_FLOOR = {"cl_alpha": 1.0, "cl_delta_e": 1.0, "cd0": 0.05, "cd_alpha2": 1.0, "cm_alpha": 0.3, "cm_delta_e": 0.3,
               "cm_q": 2.0, "cl_alpha_star": 1.0}
PARAM_WALK = 0.01  # parameters drift as a random walk of this fraction of |prior| (or its floor) per sqrt(s)
# Process noise of the dynamic states, one sigma per sqrt(s): model error of the equations.
STATE_WALK = {"altitude": 0.1, "velocity": 0.1, "pitch": 0.002, "alpha": 0.007, "pitch_rate": 0.05, "flight_path": 0.01}
BIAS_PRIOR = {"accel_x": 0.3, "accel_y": 0.3, "pitch_rate": 0.005}  # one sigma of the turn-on bias
BIAS_WALK = {"accel_x": 1e-4, "accel_y": 1e-4, "pitch_rate": 1e-5}  # per sqrt(s)
# Floors of the measurement noise estimated from the data; a barometer's error is mostly lag
# and pressure-port error, not white noise, so its floor is half a metre.
NOISE_FLOOR = {"accel_x": 0.005, "accel_y": 0.005, "altitude": 0.5, "velocity": 0.02, "pitch_rate": 1e-4, "pitch": 1e-4, "alpha": 1e-4,
               "elevator": 1e-5}


def mad_noise(y, floor):
    """White-noise sigma from the second differences: 1.4826 MAD(d2 y) / sqrt(6)."""
    d2 = np.diff(y[np.isfinite(y)], 2)
    if d2.size < 5:
        return floor
    return max(1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0), floor)


FAST_ELEVATOR = 0.10  # fraction of samples at which the elevator reverses beyond its noise: faster than the log resolves


def elevator_reversals(elevator) -> float:
    """Return the fraction of samples at which the elevator reverses direction by more than
    five times its noise on both sides: a doublet shorter than two samples shows as a zigzag
    (16 % of the default excited flight's samples at 10 Hz, 4 % at 20 Hz, under 1 % unexcited)."""
    de = np.asarray(elevator, dtype=float)
    de = de[np.isfinite(de)]
    if de.size < 4:
        return 0.0
    d = np.diff(de)
    big = 5.0 * mad_noise(de, 1e-6)
    zig = (np.sign(d[1:]) != np.sign(d[:-1])) & (np.abs(d[1:]) > big) & (np.abs(d[:-1]) > big)
    return float(zig.mean())


# The tuning file's sections and the keys each takes ([prior.<name>] is a table per parameter).
TUNING_SECTIONS = {"noise": MEASURED + ("elevator",), "process": tuple(STATE_WALK) + ("parameters",),
                   "filter": ("alpha", "beta", "kappa", "gate", "gate_release", "max_substep", "divergence_nis", "nis_window",
                              "elevator_hold", "elevator_smoothing", "elevator_lag"),
                   "prior": tuple(GENERIC_PRIORS), "bias": tuple(BIAS_PRIOR)}


def load_tuning(path) -> dict:
    """Read a tuning TOML: [noise], [prior.<name>], [process], [filter]."""
    if path is None:
        return {}
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise InputError("tuning file not found", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML ({exc})", file=path) from None
    allowed = TUNING_SECTIONS
    for section, table in data.items():
        if section not in allowed:
            raise InputError(f"unknown section [{section}]; expected {', '.join(f'[{s}]' for s in allowed)}", file=path)
        for key, value in table.items():
            if key not in allowed[section]:
                raise InputError(f"unknown key '{section}.{key}'; expected one of: {', '.join(allowed[section])}", file=path)
            if section == "prior":
                ok = isinstance(value, dict) and set(value) <= {"value", "std"} and all(isinstance(v, (int, float)) for v in value.values())
                if not ok:
                    raise InputError(f"key 'prior.{key}': expected a table with value and std", file=path)
            elif (section, key) == ("filter", "elevator_smoothing"):
                if not isinstance(value, bool):
                    raise InputError(f"key 'filter.elevator_smoothing': expected true or false, got {value!r}", file=path)
            elif (section, key) == ("filter", "elevator_hold"):
                if value not in HOLDS:
                    raise InputError(f"key 'filter.elevator_hold': expected one of {', '.join(map(repr, HOLDS))}, got {value!r}", file=path)
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
                raise InputError(f"key '{section}.{key}': expected a number >= 0, got {value!r}", file=path)
    return data


def table_priors(vehicle, mach: float) -> dict:
    """Linearise the vehicle's table at ``mach`` into the model's parameters (finite differences)."""
    t = vehicle.aero_table
    a, d = 0.05, 0.05

    def c(alpha, de, k):
        return float(t(np.array([mach]), np.array([alpha]), np.array([de]))[0, k])

    p = {
        "cd0": c(0, 0, 0),
        "cd_alpha2": (c(a, 0, 0) + c(-a, 0, 0) - 2 * c(0, 0, 0)) / (2 * a * a),
        "cl_alpha": (c(a, 0, 1) - c(-a, 0, 1)) / (2 * a),
        "cl_delta_e": (c(0, d, 1) - c(0, -d, 1)) / (2 * d),
        "cm_alpha": (c(a, 0, 2) - c(-a, 0, 2)) / (2 * a),
        "cm_delta_e": (c(0, d, 2) - c(0, -d, 2)) / (2 * d),
        "cm_q": c(0, 0, 3),
    }
    p["cl_alpha_star"] = p["cl_alpha"] - 0.5 * p["cl_delta_e"]  # paper eq. 11 (alpha ~ -2 de)
    return p


PAD_DRIFT = {"accel_x": 0.03, "accel_y": 0.03, "pitch_rate": 2e-4}  # how far a bias may move from the pad to the flight


def pad_biases(frame, meta, biases, noise, elevation=None):
    """Return {channel: (bias, sigma)} measured on the pad, before liftoff.

    At rest on the rail the gyro reads its bias, and the accelerometers read gravity resolved
    on the body axes, a_x = g sin(phi) + b_x and a_y = g cos(phi) + b_y, with the pitch phi
    logged on the pad, or else the vehicle's launch ``elevation`` (rad). Needs at least 3 pad
    samples (and one of those attitudes for the accelerometers).
    """
    liftoff = meta.get("liftoff_time")
    if liftoff is None:
        return {}
    t = frame["time"].to_numpy(dtype=float)
    pad = t < liftoff - 0.05
    if pad.sum() < 3:
        return {}
    out = {}
    col = lambda c: frame[c].to_numpy(dtype=float)[pad]  # noqa: E731
    # At rest? The altitude still and the accelerometers reading about one g. Robust statistics
    # throughout: a spike on the pad must not move a bias or hide the pad.
    h = col("altitude")
    axes = [col(c) for c in ("accel_x", "accel_y") if present(frame, c)]
    g_read = np.sqrt(sum(np.nanmedian(a) ** 2 for a in axes))
    if np.nanpercentile(h, 95) - np.nanpercentile(h, 5) > 10.0 or (len(axes) == 2 and abs(g_read / G0 - 1.0) > 0.1):
        return {}
    if "pitch_rate" in biases and present(frame, "pitch_rate"):
        mean, kept = robust_mean(col("pitch_rate"))
        out["pitch_rate"] = (mean, float(np.hypot(noise["pitch_rate"] / np.sqrt(kept), PAD_DRIFT["pitch_rate"])))
    phi = robust_mean(col("pitch"))[0] if present(frame, "pitch") and np.isfinite(col("pitch")).any() else elevation
    if phi is not None:
        g = G0
        for c, comp in (("accel_x", np.sin(phi)), ("accel_y", np.cos(phi))):
            if c in biases and present(frame, c):
                mean, kept = robust_mean(col(c))
                out[c] = (mean - g * comp, float(np.hypot(noise[c] / np.sqrt(kept), PAD_DRIFT[c])))
    return out


def robust_mean(x, limit=5.0):
    """Return (the mean of the finite readings within ``limit`` robust sigmas (1.4826 MAD) of
    their median, how many those are): as efficient as the mean on clean readings, and a spike
    does not move it."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    med = float(np.median(x))
    mad = 1.4826 * float(np.median(np.abs(x - med)))
    kept = x[np.abs(x - med) <= limit * mad] if mad > 0 else x[x == med]
    return float(np.mean(kept)), int(kept.size)


def choose_model(frame, window, requested: str, vehicle):
    """Return (model, reason, correlation or None).

    The collinearity is measured between delta_e and alpha: the alpha channel where there is
    one, else alpha recovered from the normal accelerometer, alpha = (a_y m / (q S) -
    cl_delta_e delta_e) / cl_alpha with the table's slopes (or a_y / q without a table), over
    the samples where q is above 5 % of its maximum (below, the recovery is noise).
    """
    has = {c: present(frame, c) for c in ("accel_y", "pitch_rate", "elevator", "alpha", "velocity")}
    if requested in ("full", "lumped"):
        for ch in ("accel_y", "pitch_rate"):
            if not has[ch]:
                raise InputError(f"the {requested} model needs the {ch} channel, which the telemetry lacks; use --model drag",
                                 column=ch)
    r = None
    if has["elevator"] and has["accel_y"]:
        de = frame["elevator"].to_numpy(dtype=float)[window]
        keep = np.ones(de.shape, dtype=bool)
        if has["alpha"]:
            proxy, what = frame["alpha"].to_numpy(dtype=float)[window], "alpha"
        elif has["velocity"]:
            ay = frame["accel_y"].to_numpy(dtype=float)[window]
            v = frame["velocity"].to_numpy(dtype=float)[window]
            h = frame["altitude"].to_numpy(dtype=float)[window]
            q = 0.5 * isa(h + vehicle.site_altitude)[2] * v**2
            keep = q > 0.05 * np.nanmax(q)
            mass = frame["mass"].to_numpy(dtype=float)[window] if present(frame, "mass") else vehicle.mass
            cl = ay * mass / (q * vehicle.reference_area)
            if vehicle.aero_table is not None:
                mach = float(np.nanmedian(v / isa(h + vehicle.site_altitude)[3]))
                slopes = table_priors(vehicle, mach)
                proxy, what = (cl - slopes["cl_delta_e"] * de) / slopes["cl_alpha"], "alpha from a_y and the table's lift slopes"
            else:
                proxy, what = cl, "a_y / q (the lift coefficient)"
        else:
            proxy, what = frame["accel_y"].to_numpy(dtype=float)[window], "a_y"
        ok = np.isfinite(de) & np.isfinite(proxy) & keep
        if ok.sum() > 10 and np.std(de[ok]) > 0 and np.std(proxy[ok]) > 0:
            r = float(np.corrcoef(proxy[ok], de[ok])[0, 1])
    if requested != "auto":
        return requested, f"--model {requested}", r
    if not has["accel_y"] or not has["pitch_rate"]:
        missing = [c for c in ("accel_y", "pitch_rate") if not has[c]]
        return "drag", f"auto: no {' or '.join(missing)} channel, so the zero-lift drag model", r
    if not has["elevator"]:
        return "full", "auto: no elevator channel (a passive vehicle), so the full model without its delta_e terms", r
    if r is not None and abs(r) > COLLINEAR:
        return "lumped", (f"auto: alpha and the elevator move together over the window (r = {r:.2f} between {what} and "
                          f"delta_e, |r| > {COLLINEAR}), so the lumped model cl_alpha_star (paper §4.4)"), r
    rtext = f"r = {r:.2f}" if r is not None else "r not measurable"
    return "full", f"auto: alpha and the elevator are separable ({rtext}, |r| <= {COLLINEAR}), so the full model", r


def detect_window(frame, meta, start, end):
    """Return (start s, end s, reason): the unpowered segment, from burnout to the end of useful data."""
    t = frame["time"].to_numpy(dtype=float)
    ax = frame["accel_x"].to_numpy(dtype=float)
    h = frame["altitude"].to_numpy(dtype=float)
    reasons = []
    if start is None:
        burnout = meta.get("burnout_time")
        if burnout is None:
            burnout = events.detect_burnout(t, ax, events.detect_liftoff(t, ax, h))
        if burnout is None:
            raise InputError("no burnout found in the telemetry (no sustained deceleration after a boost); pass --start",
                             column="accel_x")
        start = burnout + 0.5
        reasons.append(f"start 0.5 s after burnout at {burnout:.2f} s")
        # A barometer often reads a transient at burnout (the wake, ejection, airbrakes): the
        # altitude drops below where it was at burnout, which a climbing rocket cannot do.
        before = (t >= burnout - 0.5) & (t <= burnout)
        if before.any() and np.isfinite(h[before]).any():
            h_b = float(np.nanmax(h[before]))
            low = np.flatnonzero((t > burnout) & (t <= burnout + 5.0) & (h < h_b - 10.0))
            if low.size and t[low[-1]] + 0.5 > start:
                start = float(t[low[-1]]) + 0.5
                reasons.append(f"moved past the barometer's burnout transient (altitude under {h_b:.0f} m until {t[low[-1]]:.2f} s)")
    else:
        reasons.append("start from --start")
    if end is None:
        end, why = float(t[-1]), "end of the log"
        apogee_t = float(t[int(np.nanargmax(h))])
        # An ejection charge: a shock above 3 g from shortly before the barometric apogee on (the
        # charge's own pressure pulse can move the barometer's maximum after it).
        chute = np.flatnonzero((t > max(start + 1.0, apogee_t - 3.0)) & (np.abs(ax) > 3 * G0))
        if chute.size and t[chute[0]] < end:
            end, why = float(t[chute[0]]) - 0.5, f"a parachute (|a_x| > 3 g) at {t[chute[0]]:.2f} s"
        if present(frame, "velocity"):
            v = frame["velocity"].to_numpy(dtype=float)
            slow = np.flatnonzero((t > start + 1.0) & (v < 25.0))
            if slow.size and t[slow[0]] < end:
                end, why = float(t[slow[0]]), f"too slow (under 25 m/s) at {t[slow[0]]:.2f} s"
        reasons.append(f"end at {why}")
    else:
        reasons.append("end from --end")
    if end - start < 2.0:
        raise UsageError(f"the window {start:.2f} to {end:.2f} s is shorter than 2 s; check --start and --end")
    return float(start), float(end), "; ".join(reasons)


BOOST_LAGS = np.arange(0.0, 0.605, 0.01)  # s: the barometer delays the boost fit tries


def boost_reconstruction(frame, liftoff, burnout, t_start, gamma0=None, rail_length=None):
    """Return (V, gamma, tau, rms, rms without a delay) from the boost, or None: V and gamma at
    ``t_start`` (for logs without a speed channel), the barometer's delay tau (s), and the fit's
    RMS residual (m) with it and with none.

    The axial accelerometer reads (T - D)/m along the body; with zero lift the boost is the
    point mass dV/dt = a_x - g sin(gamma), dgamma/dt = -(g/V) cos(gamma), dh/dt = V sin(gamma),
    from rest at liftoff; the path starts to turn at ``rail_length`` along the rail (else at
    30 m/s). The launch angle gamma_0 and the delay tau are the pair whose altitude history,
    read tau late (the pad altitude before liftoff), best matches the log's from liftoff to
    burnout (least squares on a grid: gamma_0 in 0.1 deg steps within 5 deg of the vehicle's
    ``[launch] elevation_deg`` where given, else 0.25 deg from 20 to 90 deg; tau in 0.01 s
    steps to 0.6 s, refined by a parabola). The motion starts at liftoff, which the
    accelerometer times, and a barometer that lags shows it late: the boost separates the two
    (on simulated flights tau comes back to the 0.01 s step). The same equations then carry V
    and gamma on to ``t_start`` on the accelerometer alone (past any transient at burnout).
    """
    t = frame["time"].to_numpy(dtype=float)
    sel = (t >= liftoff) & (t <= t_start)
    fit = t[sel] <= burnout
    a = frame["accel_x"].to_numpy(dtype=float)[sel]
    h = frame["altitude"].to_numpy(dtype=float)[sel]
    ts = t[sel]
    if ts.size < 10 or fit.sum() < 10 or not np.isfinite(a).any():
        return None
    a = np.interp(ts, ts[np.isfinite(a)], a[np.isfinite(a)])
    h0 = float(np.nanmedian(frame["altitude"].to_numpy(dtype=float)[t < liftoff])) if (t < liftoff).any() else float(h[0])
    if gamma0 is None:
        gammas = np.radians(np.arange(20.0, 90.0001, 0.25))
    else:
        gammas = gamma0 + np.radians(np.arange(-5.0, 5.0001, 0.1))
        gammas = gammas[gammas <= np.pi / 2]
    # every candidate launch angle at once: (samples, candidates)
    v, g_, dist = np.zeros(gammas.size), gammas.copy(), np.zeros(gammas.size)
    alt = np.empty((ts.size, gammas.size))
    alt[0] = h0
    for i in range(1, ts.size):
        dt = ts[i] - ts[i - 1]
        v = np.maximum(v + (a[i - 1] - G0 * np.sin(g_)) * dt, 0.0)
        dist = dist + v * dt
        off = (dist >= rail_length) if rail_length is not None else (v > 30.0)  # off the rail: gravity turns the path
        g_ = np.where(off, g_ - G0 * np.cos(g_) / np.maximum(v, 1e-9) * dt, g_)
        alt[i] = alt[i - 1] + v * np.sin(g_) * dt
    ok = np.isfinite(h) & fit
    tq, hq = ts[ok], h[ok]
    costs = np.empty((BOOST_LAGS.size, gammas.size))
    for k, tau in enumerate(BOOST_LAGS):
        q = tq - tau  # the barometer reads the altitude tau ago
        j = np.clip(np.searchsorted(ts, q, side="right") - 1, 0, ts.size - 2)
        w = np.clip((q - ts[j]) / (ts[j + 1] - ts[j]), 0.0, 1.0)[:, None]
        model = alt[j] * (1 - w) + alt[j + 1] * w
        model[q < ts[0]] = h0
        costs[k] = np.mean((model - hq[:, None]) ** 2, axis=0)
    k, c = np.unravel_index(int(np.argmin(costs)), costs.shape)
    tau = float(BOOST_LAGS[k])
    if 0 < k < BOOST_LAGS.size - 1:  # a parabola through the three costs about the minimum
        y0, y1, y2 = costs[k - 1, c], costs[k, c], costs[k + 1, c]
        den = y0 - 2 * y1 + y2
        if den > 0:
            tau += 0.5 * (y0 - y2) / den * (BOOST_LAGS[1] - BOOST_LAGS[0])
    if v[c] <= 20.0:
        return None
    return float(v[c]), float(g_[c]), float(tau), float(np.sqrt(costs[k, c])), float(np.sqrt(costs[0].min()))


def initial_state(layout, frame, k0, k1, sigma_alt, boost=None):
    """Return (x0 dynamic part, sigmas): states from the first samples; gamma from dh/dt and V."""
    t = frame["time"].to_numpy(dtype=float)
    h = frame["altitude"].to_numpy(dtype=float)
    ax = frame["accel_x"].to_numpy(dtype=float)
    sel = slice(k0, max(k1, k0 + 4))
    tt, hh = t[sel] - t[k0], h[sel]
    ok = np.isfinite(hh)
    fit = np.polyfit(tt[ok], hh[ok], 2) if ok.sum() >= 4 else np.array([0.0, 0.0, hh[ok][0] if ok.any() else 0.0])
    h0, hdot, hddot = fit[2], fit[1], 2 * fit[0]
    col = lambda name: frame[name].to_numpy(dtype=float)[k0:k0 + 3] if present(frame, name) else None  # noqa: E731
    first = lambda a: float(np.nanmedian(a)) if a is not None and np.isfinite(a).any() else None  # noqa: E731
    v0, pitch0, alpha0, rate0 = first(col("velocity")), first(col("pitch")), first(col("alpha")), first(col("pitch_rate"))
    sig_v = 1.0
    if v0 is None and boost is not None:
        v0, sig_v = boost[0], max(0.05 * boost[0], 5.0)
        if pitch0 is None:
            gamma0 = boost[1]
            if layout.model == "drag":
                return np.array([h0, v0, gamma0]), np.array([3 * sigma_alt, sig_v, 0.03])
            return np.array([h0, v0, gamma0, 0.0, rate0 or 0.0]), np.array([3 * sigma_alt, sig_v, 0.05, 0.03, 0.02])
    if v0 is None:
        if pitch0 is not None:
            sin_g = np.sin(pitch0 - (alpha0 or 0.0))
        else:  # zero-lift: hddot = a_x sin(gamma) - g
            a0 = float(np.nanmedian(ax[sel]))
            sin_g = (hddot + G0) / a0 if a0 < -0.5 else 0.9
        sin_g = float(np.clip(sin_g, 0.15, 1.0))
        v0, sig_v = max(abs(hdot) / sin_g, 20.0), max(0.1 * abs(hdot) / sin_g, 10.0)
    gamma0 = float(np.arcsin(np.clip(hdot / v0, -1.0, 1.0)))
    if layout.model == "drag":
        return np.array([h0, v0, gamma0]), np.array([3 * sigma_alt, sig_v, 0.05])
    a0 = alpha0 if alpha0 is not None else (float(np.clip(pitch0 - gamma0, -0.1, 0.1)) if pitch0 is not None else 0.0)
    phi0 = pitch0 if pitch0 is not None else gamma0 + a0
    return (np.array([h0, v0, phi0, a0, rate0 if rate0 is not None else 0.0]),
            np.array([3 * sigma_alt, sig_v, 0.02 if pitch0 is not None else 0.1, 0.03, 0.02]))
