"""``rocketid identify``: UKF identification of the aerodynamic parameters (paper §2-3).

Reads telemetry, chooses the model and the window, sets the filter up from the data and the
vehicle (priors from its coefficient table, measurement noise from the data), runs the
filter of :mod:`rocketid_cli.core.filter`, and writes one row per filter step with the
estimates, their sigma, the coefficients along the flight, the innovations and the NIS.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass

import numpy as np

from ..core import events, filter as ukf_filter, idmodels, smoother
from ..core.atmosphere import G0, isa
from ..errors import InputError, UsageError, WorkFailed
from ..tables import input_record, read_table, write_table
from .common import present, resolve_vehicle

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
# cd0 follows the drag curve's Mach dependence (the drag model estimates nothing else), so it walks faster.
WALK_FACTOR = {"cd0": 2.0}
# Process noise of the dynamic states, one sigma per sqrt(s): model error of the equations.
STATE_WALK = {"altitude": 0.1, "velocity": 0.1, "pitch": 0.002, "alpha": 0.007, "pitch_rate": 0.05, "flight_path": 0.01}
BIAS_PRIOR = {"accel_x": 0.3, "accel_y": 0.3, "pitch_rate": 0.005}  # one sigma of the turn-on bias
BIAS_WALK = {"accel_x": 1e-4, "accel_y": 1e-4, "pitch_rate": 1e-5}  # per sqrt(s)
# Floors of the measurement noise estimated from the data; a barometer's error is mostly lag
# and pressure-port error, not white noise, so its floor is half a metre.
NOISE_FLOOR = {"accel_x": 0.005, "accel_y": 0.005, "altitude": 0.5, "velocity": 0.02, "pitch_rate": 1e-4, "pitch": 1e-4, "alpha": 1e-4}
CONVERGED_SIGMA = 0.05  # relative sigma under which a parameter counts as identified
CONVERGED_BAND = 0.05  # and its estimate moves by less than this fraction
CONVERGED_HOLD = 2.0  # over this many seconds


@dataclass
class IdentifyResult:
    columns: dict
    metadata: dict
    warnings: list
    settings: dict  # the command's settings, for the file's metadata


def _mad_noise(y, floor):
    """White-noise sigma from the second differences: 1.4826 MAD(d2 y) / sqrt(6)."""
    d2 = np.diff(y[np.isfinite(y)], 2)
    if d2.size < 5:
        return floor
    return max(1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0), floor)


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
    allowed = {"noise": MEASURED, "process": tuple(STATE_WALK) + ("parameters",), "filter": ("alpha", "beta", "kappa", "gate", "max_substep", "divergence_nis"),
               "prior": tuple(GENERIC_PRIORS), "bias": tuple(BIAS_PRIOR)}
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
    n = int(pad.sum())
    if "pitch_rate" in biases and present(frame, "pitch_rate"):
        out["pitch_rate"] = (float(np.nanmean(col("pitch_rate"))), float(np.hypot(noise["pitch_rate"] / np.sqrt(n), PAD_DRIFT["pitch_rate"])))
    phi = float(np.nanmean(col("pitch"))) if present(frame, "pitch") and np.isfinite(col("pitch")).any() else elevation
    if phi is not None:
        g = G0
        for c, comp in (("accel_x", np.sin(phi)), ("accel_y", np.cos(phi))):
            if c in biases and present(frame, c):
                out[c] = (float(np.nanmean(col(c))) - g * comp, float(np.hypot(noise[c] / np.sqrt(n), PAD_DRIFT[c])))
    return out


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


def boost_reconstruction(frame, liftoff, burnout, t_start, gamma0=None, rail_length=None):
    """Return (V, gamma) at ``t_start`` from the boost, or None: for logs without a speed channel.

    The axial accelerometer reads (T - D)/m along the body; with zero lift the boost is the
    point mass dV/dt = a_x - g sin(gamma), dgamma/dt = -(g/V) cos(gamma), dh/dt = V sin(gamma),
    from rest at liftoff. The launch angle gamma_0 is the one whose altitude history best
    matches the log's from liftoff to burnout (bounded 1-D search,
    scipy.optimize.minimize_scalar); the same equations then carry V and gamma on to
    ``t_start`` on the accelerometer alone (past any barometer transient at burnout). A
    launch angle ``gamma0`` known from the vehicle's ``[launch] elevation_deg`` bounds the fit
    to within 5 deg of it (a barometer lags in the boost, which biases a free fit low; thrust
    and weathercocking make the effective angle differ a little from the rail's), and the
    path starts to turn at ``rail_length`` along the rail (else at 30 m/s).
    """
    from scipy.optimize import minimize_scalar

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

    def fly(gamma0):
        v, g_, alt, dist = 0.0, gamma0, h0, 0.0
        out = np.empty(ts.size)
        out[0] = alt
        for i in range(1, ts.size):
            dt = ts[i] - ts[i - 1]
            v = max(v + (a[i - 1] - G0 * np.sin(g_)) * dt, 0.0)
            dist += v * dt
            if (dist >= rail_length) if rail_length is not None else (v > 30.0):  # off the rail: gravity turns the path
                g_ = g_ - G0 * np.cos(g_) / v * dt
            alt = alt + v * np.sin(g_) * dt
            out[i] = alt
        return out, v, g_

    def cost(gamma0):
        model, _, _ = fly(gamma0)
        ok = np.isfinite(h) & fit
        return float(np.mean((model[ok] - h[ok]) ** 2))

    bounds = (np.radians(20.0), np.radians(90.0)) if gamma0 is None else (gamma0 - np.radians(5.0), min(gamma0 + np.radians(5.0), np.pi / 2))
    best = minimize_scalar(cost, bounds=bounds, method="bounded", options={"xatol": 1e-4})
    _, v, g_ = fly(best.x)
    return (v, g_) if v > 20.0 else None


def _initial_state(layout, frame, k0, k1, sigma_alt, boost=None):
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


SMOOTH_MAX_FLOATS = 50_000_000  # the smoother keeps K n² floats (400 MB); longer logs are refused


def identify(telemetry_path, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
             progress=None, smooth=False) -> IdentifyResult:
    """Identify the aerodynamic parameters from a telemetry file; return the table and metadata."""
    if model not in ("auto", "full", "lumped", "drag"):
        raise UsageError(f"--model: expected auto, full, lumped or drag, got {model!r}")
    frame, meta = read_table(telemetry_path, "telemetry")
    vehicle, vehicle_inputs = resolve_vehicle(vehicle_path, meta, telemetry_path)
    tuning = load_tuning(tuning_path)
    warnings: list = []
    t_all = frame["time"].to_numpy(dtype=float)
    w0, w1, window_reason = detect_window(frame, meta, start, end)
    in_window = (t_all >= w0) & (t_all <= w1)
    if in_window.sum() < 10:
        raise UsageError(f"the window {w0:.2f} to {w1:.2f} s holds {int(in_window.sum())} samples; expected at least 10")
    try:
        chosen, reason, corr = choose_model(frame, in_window, model, vehicle)
    except InputError as exc:
        raise InputError(exc.detail, file=telemetry_path, column=exc.column) from None
    sub = frame[in_window].reset_index(drop=True)
    t = sub["time"].to_numpy(dtype=float)
    has_elevator = present(sub, "elevator")
    elevator = np.nan_to_num(sub["elevator"].to_numpy(dtype=float)) if has_elevator else np.zeros(t.size)
    mass = sub["mass"].to_numpy(dtype=float) if present(sub, "mass") else np.full(t.size, vehicle.mass)
    mass = np.where(np.isfinite(mass), mass, vehicle.mass)

    params = idmodels.PARAMETERS[chosen]
    if chosen in ("full", "lumped") and not has_elevator:
        params = tuple(p for p in params if not p.endswith("delta_e"))
    channels = [c for c in MEASURED if present(sub, c)]
    if chosen == "drag":
        channels = [c for c in channels if c in ("accel_x", "altitude", "velocity")]
    # Bias states where the flight makes them observable: accel_x against the altitude (and
    # speed) history, the gyro against the pitch channel. The normal accelerometer's bias trades
    # against the lift slope and alpha in flight (tests/acceptance show it absorbing model
    # error), so it is measured on the pad instead, where a pitch channel (or the vehicle's
    # launch elevation) gives the attitude.
    bias_candidates = ["accel_x"] + (["pitch_rate"] if chosen != "drag" and "pitch" in channels else [])
    if estimate_bias is False:
        biases = ()
    else:
        biases = tuple(b for b in bias_candidates if b in channels)
    layout = idmodels.Layout(model=chosen, params=params, biases=biases)

    # Measurement noise from the data, unless the tuning file says.
    R = {}
    noise_source = {}
    for c in channels:
        if c in tuning.get("noise", {}):
            R[c], noise_source[c] = float(tuning["noise"][c]), "tuning"
        else:
            R[c], noise_source[c] = _mad_noise(sub[c].to_numpy(dtype=float), NOISE_FLOOR[c]), "estimated"
    # Priors: the tuning file, else the vehicle's table at the window's start, else generic.
    h0_site = float(np.nanmedian(sub["altitude"].to_numpy(dtype=float)[:3]))
    boost = None
    if not present(sub, "velocity") and meta.get("liftoff_time") is not None:
        burnout = meta.get("burnout_time") or events.detect_burnout(t_all, frame["accel_x"].to_numpy(dtype=float), meta["liftoff_time"])
        if burnout is not None:
            elevation = np.radians(vehicle.launch.elevation_deg) if vehicle.launch_given else None
            rail = vehicle.launch.rail_length if vehicle.launch_given else None
            boost = boost_reconstruction(frame, meta["liftoff_time"], burnout, w0, elevation, rail)
    x_dyn, s_dyn = _initial_state(layout, sub, 0, min(t.size, int(np.searchsorted(t, t[0] + 2.0))), R.get("altitude", 1.0), boost)
    mach0 = float(x_dyn[1] / isa(h0_site + vehicle.site_altitude)[3])
    table = table_priors(vehicle, mach0) if vehicle.aero_table is not None else None
    priors = {}
    for p in params:
        if p in tuning.get("prior", {}):
            entry = tuning["prior"][p]
            base = table[p] if table else GENERIC_PRIORS[p][0]
            priors[p] = (float(entry.get("value", base)), float(entry.get("std", max(0.3 * abs(base), PRIOR_FLOOR[p])))), "tuning"
        elif table is not None:
            priors[p] = (table[p], max(0.3 * abs(table[p]), PRIOR_FLOOR[p])), f"table at Mach {mach0:.2f}"
        else:
            priors[p] = GENERIC_PRIORS[p], "generic"
    pad = pad_biases(frame, meta, biases + (("accel_y",) if estimate_bias is not False else ()),
                     {c: R.get(c, NOISE_FLOOR[c]) for c in MEASURED},
                     np.radians(vehicle.launch.elevation_deg) if vehicle.launch_given else None)
    fixed_bias = {}
    if "accel_y" in channels and "accel_y" in pad:
        fixed_bias["accel_y"] = pad["accel_y"]
        Z_correction = {"accel_y": pad["accel_y"][0]}
    else:
        Z_correction = {}
    bias_prior = {}
    for b in biases:
        if b in tuning.get("bias", {}):
            bias_prior[b] = (0.0, float(tuning["bias"][b]), "tuning")
        elif b in pad:
            bias_prior[b] = (*pad[b], "pad, before liftoff")
        else:
            bias_prior[b] = (0.0, BIAS_PRIOR[b], "generic")
    bias_sigma = {b: bias_prior[b][1] for b in biases}

    x0 = np.concatenate([x_dyn, [priors[p][0][0] for p in params], [bias_prior[b][0] for b in biases]])
    sig0 = np.concatenate([s_dyn, [priors[p][0][1] for p in params], [bias_sigma[b] for b in biases]])
    walk_frac = float(tuning.get("process", {}).get("parameters", PARAM_WALK))
    q = [float(tuning.get("process", {}).get(s, STATE_WALK[s])) for s in layout.dynamic]
    q += [walk_frac * WALK_FACTOR.get(p, 1.0) * max(abs(priors[p][0][0]), PRIOR_FLOOR[p]) for p in params]
    q += [BIAS_WALK[b] for b in biases]
    settings = ukf_filter.FilterSettings(**{k: float(v) for k, v in tuning.get("filter", {}).items()})
    Z = np.column_stack([sub[c].to_numpy(dtype=float) - Z_correction.get(c, 0.0) for c in channels])
    R_diag = np.array([R[c] ** 2 for c in channels])
    airframe = idmodels.Airframe(vehicle.reference_area, vehicle.reference_length, vehicle.inertia, vehicle.site_altitude)
    if smooth and t.size * layout.n**2 > SMOOTH_MAX_FLOATS:
        raise UsageError(f"--smooth: the window holds {t.size} steps, too many to keep every covariance "
                         f"({t.size * layout.n**2 * 8 / 1e9:.1f} GB); shorten it with --start/--end or drop --smooth")
    Q_rate = np.diag(np.square(q))
    result = ukf_filter.run(layout, airframe, t, Z, channels, elevator, mass, x0, np.diag(sig0**2), Q_rate,
                            R_diag, settings, progress, keep_covariance=smooth)
    if result.diverged_at is not None:
        raise WorkFailed(f"the filter diverged at t = {result.diverged_at:.3f} s: {result.diverged_why}; no output written "
                         "(check the window, the channels' units and signs, or give measurement noise in --tuning)", file=telemetry_path)
    for ch, count in result.rejected.items():
        if count:
            warnings.append(f"{count} {ch} readings failed the {settings.gate:g}-sigma innovation gate and were not used")
    if result.repairs:
        warnings.append(f"the covariance needed repair {len(result.repairs)} times (first: {result.repairs[0]})")

    columns = _columns(layout, result, t, elevator, mass, airframe, channels)
    summary = _summary(layout, result, t)
    smoothed = None
    if smooth:
        x_s, s_s = smoother.smooth(layout, airframe, t, result.x, result.P_history, elevator, mass, Q_rate, settings, progress)
        smoothed = _smoothed(layout, x_s, s_s, t, elevator, airframe, columns)
    for p in params:
        if summary["parameters"][p]["rel_std_pct"] > 100 * CONVERGED_SIGMA * 4:
            warnings.append(f"{p} is poorly identified: relative sigma {summary['parameters'][p]['rel_std_pct']:.0f} %")
    metadata = {
        "model": chosen,
        "model_reason": reason,
        "alpha_elevator_correlation": corr,
        "window": {"start": w0, "end": w1, "reason": window_reason, "steps": int(t.size)},
        **summary,
        "biases": {**{b: {**summary["parameters"].pop(f"bias_{b}"), "source": "estimated in flight"} for b in biases},
                   **{b: {"value": v, "std": sd, "source": "measured on the pad and removed from the readings"}
                      for b, (v, sd) in fixed_bias.items()}},
        "bias_estimation": "on" if biases or fixed_bias else "off",
        "channels": channels,
        "tuning": {
            "measurement_noise": {c: {"sigma": R[c], "unit": UNITS[c], "source": noise_source[c]} for c in channels},
            "priors": {p: {"value": priors[p][0][0], "std": priors[p][0][1], "source": priors[p][1]} for p in params},
            "bias_priors": {b: {"value": v, "std": sd, "source": src} for b, (v, sd, src) in bias_prior.items()},
            "process_noise_per_sqrt_s": dict(zip(layout.names, q)),
            "sigma_points": {"alpha": settings.alpha, "beta": settings.beta, "kappa": settings.kappa},
            "gate_sigma": settings.gate,
            "max_substep": settings.max_substep,
            "initial_state": dict(zip(layout.names, x0.tolist())),
            "initial_speed_from": "velocity channel" if present(sub, "velocity") else ("boost reconstruction" if boost else "altitude fit"),
            "initial_std": dict(zip(layout.names, sig0.tolist())),
        },
        "smoothed": smoothed,
        "gate_rejections": result.rejected,
        "covariance_repairs": len(result.repairs),
        "warnings": warnings,
        "vehicle": vehicle.to_metadata(),
    }
    settings_meta = {"model": model, "start": start, "end": end, "estimate_bias": estimate_bias, "smooth": smooth,
                     "vehicle": None if vehicle_path is None else str(vehicle_path), "tuning": None if tuning_path is None else str(tuning_path)}
    return IdentifyResult(columns=columns, metadata=metadata, warnings=warnings, settings=settings_meta), vehicle_inputs


def _columns(layout, result, t, elevator, mass, airframe, channels):
    x, s = result.x, result.std
    cols = {"time": t}
    for name in layout.dynamic:
        cols[name] = x[:, layout.index(name)]
    cols["flight_path"] = idmodels.flight_path(layout, x)
    for name in layout.params + tuple(f"bias_{b}" for b in layout.biases):
        cols[name] = x[:, layout.index(name)]
        cols[f"{name}_std"] = s[:, layout.index(name)]
    cl, cd, cm = idmodels.coefficients(layout, x, elevator, airframe)
    if layout.model != "drag":
        cols["cl"] = cl
    cols["cd"] = cd
    if layout.model != "drag":
        cols["cm"] = cm
    cols["mach"] = x[:, 1] / isa(x[:, 0] + airframe.site_altitude)[3]
    for j, c in enumerate(channels):
        cols[f"innov_{c}"] = result.innovations[:, j]
        cols[f"innov_{c}_std"] = result.innovation_std[:, j]
    cols["nis"] = result.nis
    return cols


def _smoothed(layout, x_s, s_s, t, elevator, airframe, columns):
    """Add the smoother's histories as smoothed_<name> columns; return its summary for the metadata.

    The summary gives each parameter's smoothed estimate averaged over the window (a constant
    parameter's best offline value) with the mean of its smoothed sigma.
    """
    for name in layout.dynamic + layout.params + tuple(f"bias_{b}" for b in layout.biases):
        i = layout.index(name)
        columns[f"smoothed_{name}"] = x_s[:, i]
        if name in layout.params or name.startswith("bias_"):
            columns[f"smoothed_{name}_std"] = s_s[:, i]
    cl, cd, cm = idmodels.coefficients(layout, x_s, elevator, airframe)
    columns["smoothed_cd"] = cd
    if layout.model != "drag":
        columns["smoothed_cl"], columns["smoothed_cm"] = cl, cm
    return {
        "method": "unscented Rauch-Tung-Striebel smoother over the filter's history (offline; the online filter above is the paper's method)",
        "parameters": {name: {"value": float(np.mean(x_s[:, layout.index(name)])), "std": float(np.mean(s_s[:, layout.index(name)]))}
                       for name in layout.params + tuple(f"bias_{b}" for b in layout.biases)},
    }


def _summary(layout, result, t):
    """Final estimates, correlations and the convergence time."""
    P = result.P_final
    d = np.sqrt(np.maximum(np.diag(P), 1e-300))
    corr = P / np.outer(d, d)
    est = [n for n in layout.params + tuple(f"bias_{b}" for b in layout.biases)]
    idx = [layout.index(n) for n in est]
    params = {}
    for n, i in zip(est, idx):
        v, s = float(result.x[-1, i]), float(d[i])
        params[n] = {"value": v, "std": s, "rel_std_pct": 100.0 * s / abs(v) if v != 0 else float("inf")}
    sub = corr[np.ix_(idx, idx)]
    pairs = [{"a": est[i], "b": est[j], "r": float(sub[i, j])} for i in range(len(est)) for j in range(i + 1, len(est))
             if abs(sub[i, j]) > 0.9]
    # converged_at: the first time from which every well-identified force parameter (cl_*, cd*)
    # keeps its relative sigma under 5 % to the end of the window, and moves by less than 5 %
    # over the next 2 s (steady, while still free to follow a slow Mach dependence).
    force = [n for n in layout.params if n.startswith(("cl", "cd")) and params[n]["rel_std_pct"] < 100 * CONVERGED_SIGMA]
    converged_at = None
    if force:
        ok = np.ones(t.size, dtype=bool)
        for n in force:
            i = layout.index(n)
            x, sd = result.x[:, i], result.std[:, i]
            sigma_ok = sd < CONVERGED_SIGMA * np.abs(x)
            # sigma under the limit from each time to the end
            ok &= np.flip(np.logical_and.accumulate(np.flip(sigma_ok)))
            ahead = np.searchsorted(t, t + CONVERGED_HOLD, side="right")
            steady = np.array([np.all(np.abs(x[k:ahead[k]] - x[k]) <= CONVERGED_BAND * abs(x[k])) for k in range(t.size)])
            ok &= steady & (t + CONVERGED_HOLD <= t[-1])
        k = np.flatnonzero(ok)
        converged_at = float(t[k[0]]) if k.size else None
    return {
        "parameters": params,
        "correlation": {"names": est, "matrix": sub.tolist()},
        "high_correlations": pairs,
        "converged_at": converged_at,
        "converged_definition": (f"the first time from which each of {', '.join(force) or 'no parameter'} (the force parameters "
                                 f"with final relative sigma under {100 * CONVERGED_SIGMA:g} %) keeps its relative sigma under "
                                 f"{100 * CONVERGED_SIGMA:g} % to the end of the window and moves by less than "
                                 f"{100 * CONVERGED_BAND:g} % over the next {CONVERGED_HOLD:g} s"),
    }


def run(telemetry_path, output, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
        progress=None, smooth=False) -> IdentifyResult:
    """Identify and write the identification table to ``output`` (atomically)."""
    result, vehicle_inputs = identify(telemetry_path, vehicle_path, model, start, end, estimate_bias, tuning_path, progress, smooth)
    inputs = [input_record(telemetry_path)] + vehicle_inputs + ([input_record(tuning_path)] if tuning_path else [])
    write_table(output, result.columns, "identification", "identify", result.settings, inputs, result.metadata)
    return result
