"""``rocketid identify``: UKF identification of the aerodynamic parameters (paper §2-3).

Reads telemetry, chooses the model and the window, sets the filter up from the data and the
vehicle (priors from its coefficient table, measurement noise from the data), runs the
filter of :mod:`rocketid_cli.core.filter` (the readings first cleaned as :mod:`.idinputs`
says), and writes one row per filter step with the estimates, their sigma, the coefficients
along the flight, the innovations and the NIS (:mod:`.idresult`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import events, filter as ukf_filter, idmodels, inputs, smoother
from ..core.atmosphere import isa
from ..errors import InputError, UsageError, WorkFailed
from ..tables import input_record, read_table, write_table
from . import idresult
from .common import fill_gaps, present, resolve_vehicle
from .idinputs import EARLY_SPIKE_SIGMAS, early_spikes, elevator_input
from .idsetup import (BIAS_PRIOR, BIAS_WALK, FAST_ELEVATOR, GENERIC_PRIORS, MEASURED, NOISE_FLOOR, PARAM_WALK, PRIOR_FLOOR,
                      STATE_WALK, UNITS, boost_reconstruction, choose_model, detect_window, elevator_reversals, initial_state,
                      load_tuning, mad_noise, pad_biases, table_priors)

@dataclass
class IdentifyResult:
    columns: dict
    metadata: dict
    warnings: list
    settings: dict  # the command's settings, for the file's metadata


SMOOTH_MAX_FLOATS = 50_000_000  # the smoother keeps K n² floats (400 MB); longer logs are refused


def identify(telemetry_path, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
             progress=None, smooth=False) -> tuple[IdentifyResult, list]:
    """Identify the aerodynamic parameters from a telemetry file; return (result, the vehicle files' input records)."""
    if model not in ("auto", "full", "lumped", "drag"):
        raise UsageError(f"--model: expected auto, full, lumped or drag, got {model!r}")
    frame, meta = read_table(telemetry_path, "telemetry")
    vehicle, vehicle_inputs = resolve_vehicle(vehicle_path, meta, telemetry_path)
    tuning = load_tuning(tuning_path)
    warnings: list = []
    for name in ("altitude", "accel_x"):  # required by the schema, and the filter cannot start without readings
        if not present(frame, name):
            raise InputError("no readings (every value is missing); identify needs the altitude and the axial acceleration",
                             file=telemetry_path, column=name)
    t_all = frame["time"].to_numpy(dtype=float)
    w0, w1, window_reason = detect_window(frame, meta, start, end)
    in_window = (t_all >= w0) & (t_all <= w1)
    if in_window.sum() < 10:
        raise UsageError(f"the window {w0:.2f} to {w1:.2f} s holds {int(in_window.sum())} samples; expected at least 10")
    try:
        chosen, reason, corr = choose_model(frame, in_window, model, vehicle)
    except InputError as exc:
        raise InputError(exc.detail, file=telemetry_path, column=exc.column) from None
    if model == "auto" and chosen == "lumped":
        return _collinear_choice(reason, telemetry_path, vehicle_path, start, end, estimate_bias, tuning_path, progress, smooth)
    sub = frame[in_window].reset_index(drop=True)
    t = sub["time"].to_numpy(dtype=float)
    has_elevator = present(sub, "elevator")
    elevator = fill_gaps(t, sub["elevator"].to_numpy(dtype=float)) if has_elevator else np.zeros(t.size)
    mass = sub["mass"].to_numpy(dtype=float) if present(sub, "mass") else np.full(t.size, vehicle.mass)
    mass = np.where(np.isfinite(mass), mass, vehicle.mass)

    params = idmodels.PARAMETERS[chosen]
    if chosen in ("full", "lumped") and not has_elevator:
        params = tuple(p for p in params if not p.endswith("delta_e"))
    channels = [c for c in MEASURED if present(sub, c)]
    if chosen == "drag":
        channels = [c for c in channels if c in ("accel_x", "altitude", "velocity")]
    # Measurement noise from the data, unless the tuning file says.
    R = {}
    noise_source = {}
    for c in channels:
        if c in tuning.get("noise", {}):
            R[c], noise_source[c] = float(tuning["noise"][c]), "tuning"
        else:
            R[c], noise_source[c] = mad_noise(sub[c].to_numpy(dtype=float), NOISE_FLOOR[c]), "estimated"
    # Bias states where the flight makes them observable: accel_x against the altitude (and
    # speed) history, the gyro against the pitch channel. The normal accelerometer's bias is
    # measured on the pad where it can be (a pitch channel or the vehicle's launch elevation
    # gives the attitude there): in flight it trades against the lift slope and alpha, and
    # absorbs model error. Without a pad measurement it is a state of a first pass (below):
    # the bias does not scale with the dynamic pressure as the lift does. Without a pitch
    # channel the gyro's bias is measured on the pad, else it is a state: the integrated rate
    # must agree with the flight path (from h and V) and alpha (from a_y).
    requested = () if estimate_bias is False else tuple(b for b in ("accel_x", "accel_y", "pitch_rate") if b in channels)
    pad = pad_biases(frame, meta, requested,
                     {c: R.get(c, NOISE_FLOOR[c]) for c in MEASURED},
                     np.radians(vehicle.launch.elevation_deg) if vehicle.launch_given else None)
    states = ["accel_x"]
    if chosen != "drag":
        if "pitch" in channels or "pitch_rate" not in pad:
            states.append("pitch_rate")
        if "accel_y" not in pad:
            states.append("accel_y")
    biases = () if estimate_bias is False else tuple(b for b in states if b in channels)
    # A barometer lags (its port, its filter): the altitude's delay is a state, read as
    # h - tau dh/dt, where the pitch and lift pin the flight path (not in the drag model,
    # whose free flight path takes up a lag: 0.055 s found of 0.2). Off with the biases
    # (--no-estimate-bias).
    delays = ("altitude",) if estimate_bias is not False and chosen != "drag" and "altitude" in channels else ()
    layout = idmodels.Layout(model=chosen, params=params, biases=biases, delays=delays)

    # Priors: the tuning file, else the vehicle's table at the window's start, else generic.
    h0_site = float(np.nanmedian(sub["altitude"].to_numpy(dtype=float)[:3]))
    boost = None
    if meta.get("liftoff_time") is not None:
        burnout = meta.get("burnout_time") or events.detect_burnout(t_all, frame["accel_x"].to_numpy(dtype=float), meta["liftoff_time"])
        if burnout is not None:
            elevation = np.radians(vehicle.launch.elevation_deg) if vehicle.launch_given else None
            rail = vehicle.launch.rail_length if vehicle.launch_given else None
            boost = boost_reconstruction(frame, meta["liftoff_time"], burnout, w0, elevation, rail)
    # A barometer that lags shows the boost late: where the boost fit finds a delay that
    # explains the climb far better than none, the altitude readings are moved back by it.
    boost_lag = None
    if boost is not None and estimate_bias is not False and boost[2] >= BOOST_LAG_MIN and boost[3] < BOOST_LAG_FIT * boost[4]:
        boost_lag = boost[2]
        h_all = frame["altitude"].to_numpy(dtype=float)
        good = np.isfinite(h_all)
        shifted = np.interp(t + boost_lag, t_all[good], h_all[good], right=np.nan)
        shifted[~np.isfinite(sub["altitude"].to_numpy(dtype=float))] = np.nan  # a missing reading stays missing
        sub["altitude"] = shifted
    x_dyn, s_dyn = initial_state(layout, sub, 0, min(t.size, int(np.searchsorted(t, t[0] + 2.0))), R.get("altitude", 1.0), boost)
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
    # Pad biases of channels without a bias state (the normal accelerometer; the gyro where no
    # pitch channel makes its bias a state) are removed from the readings.
    fixed_bias = {c: (*pad[c], "measured on the pad and removed from the readings")
                  for c in ("accel_y", "pitch_rate") if c in channels and c in pad and c not in biases}
    Z_correction = {c: v[0] for c, v in fixed_bias.items()}
    bias_prior = {}
    for b in biases:
        if b in tuning.get("bias", {}):
            bias_prior[b] = (0.0, float(tuning["bias"][b]), "tuning")
        elif b in pad:
            bias_prior[b] = (*pad[b], "pad, before liftoff")
        else:
            bias_prior[b] = (0.0, BIAS_PRIOR[b], "generic")
    bias_sigma = {b: bias_prior[b][1] for b in biases}

    x0 = np.concatenate([x_dyn, [priors[p][0][0] for p in params], [bias_prior[b][0] for b in biases], [0.0] * len(delays)])
    sig0 = np.concatenate([s_dyn, [priors[p][0][1] for p in params], [bias_sigma[b] for b in biases],
                           [DELAY_PRIOR] * len(delays)])
    walk_frac = float(tuning.get("process", {}).get("parameters", PARAM_WALK))
    q = [float(tuning.get("process", {}).get(s, STATE_WALK[s])) for s in layout.dynamic]
    q += [walk_frac * max(abs(priors[p][0][0]), PRIOR_FLOOR[p]) for p in params]
    q += [BIAS_WALK[b] for b in biases]
    q += [DELAY_WALK] * len(delays)
    filter_tuning = dict(tuning.get("filter", {}))
    smooth_elevator = filter_tuning.pop("elevator_smoothing", True)
    elevator_lag = float(filter_tuning.pop("elevator_lag", inputs.DEFAULT_LAG))
    settings = ukf_filter.FilterSettings(**{k: v if k == "elevator_hold" else float(v) for k, v in filter_tuning.items()})
    reversals = elevator_reversals(sub["elevator"].to_numpy(dtype=float)) if has_elevator else 0.0
    elevator_record = {"smoothing": "off"}
    if has_elevator and chosen != "drag":
        elevator, elevator_record = elevator_input(sub, t, reversals, params, priors, vehicle, tuning, smooth_elevator,
                                                    elevator_lag, warnings)
    Z = np.column_stack([sub[c].to_numpy(dtype=float) - Z_correction.get(c, 0.0) for c in channels])
    # a commanded manoeuvre: the elevator stepped beyond five times its noise since the last sample
    moved = (np.abs(np.diff(elevator, prepend=elevator[:1])) > 5.0 * elevator_record["noise_sigma"]
             if "noise_sigma" in elevator_record else None)
    early = early_spikes(Z, t, channels, R, settings.gate_after, moved) if reversals <= FAST_ELEVATOR else {}
    if early:
        warnings.append(f"{sum(early.values())} readings in the first {settings.gate_after:g} s, before the innovation gate "
                        f"applies, were isolated spikes (over {EARLY_SPIKE_SIGMAS:g} noise sigmas off their neighbours) "
                        f"and were not used: " + ", ".join(f"{c} {n}" for c, n in early.items()))
    R_diag = np.array([R[c] ** 2 for c in channels])
    airframe = idmodels.Airframe(vehicle.reference_area, vehicle.reference_length, vehicle.inertia, vehicle.site_altitude)
    if smooth and t.size * layout.n**2 > SMOOTH_MAX_FLOATS:
        raise UsageError(f"--smooth: the window holds {t.size} steps, too many to keep every covariance "
                         f"({t.size * layout.n**2 * 8 / 1e9:.1f} GB); shorten it with --start/--end or drop --smooth")
    fast = (f"the elevator reverses within two samples at {100 * reversals:.0f} % of them: it moves faster than "
            f"this {1 / float(np.median(np.diff(t))):.3g} Hz log resolves, and the filter holds it over each interval")

    def run_filter(layout, x0, sig0, q, Z, keep_covariance=smooth):
        result = ukf_filter.run(layout, airframe, t, Z, channels, elevator, mass, x0, np.diag(sig0**2), np.diag(np.square(q)),
                                R_diag, settings, progress, keep_covariance=keep_covariance, manoeuvre=moved)
        if result.diverged_at is not None:
            hint = "check the window, the channels' units and signs, or give measurement noise in --tuning"
            if reversals > FAST_ELEVATOR:
                hint = f"{fast}; log it faster, or end the window (--end) before the excitation"
            raise WorkFailed(f"the filter diverged at t = {result.diverged_at:.3f} s: {result.diverged_why}; no output written "
                             f"({hint})", file=telemetry_path)
        return result

    # A first pass decides two states: the normal accelerometer's bias without a pad
    # measurement, and the altitude's delay. The bias state settles only once the flight
    # separates alpha from the elevator (after a guidance switch, or with doublets), and until
    # then trades against the lift: its final estimate is removed from the readings, as a pad
    # measurement would be. A delay within DELAY_SIGNIFICANT sigmas of zero is dropped: the
    # state would only trade against the flight path (at 10 Hz it moved cm_alpha by 2 points);
    # so is a significant lead, which a barometer cannot have (there the state took up faults
    # or a missing speed channel: -0.01 to -0.05 s on flights with no delay).
    # The filter then runs again without them.
    y_pass = "accel_y" in layout.biases and bias_prior["accel_y"][2] == "generic"
    kept = smooth and not (y_pass or delays)  # the smoother's covariances, kept only by a pass that is final
    result = run_filter(layout, x0, sig0, q, Z, keep_covariance=kept)
    delay_record = {}
    if delays:
        j = layout.index("delay_altitude")
        tau, sd = float(result.x[-1, j]), float(result.std[-1, j])
        # a lead is no barometer's; after a boost shift the residual may be either sign
        lead = tau < -DELAY_SIGNIFICANT * sd and (boost_lag or 0.0) + tau < 0
        if abs(tau) <= DELAY_SIGNIFICANT * sd or lead:
            why = "a lead, not a lag," if lead else f"within {DELAY_SIGNIFICANT:g} sigma of zero,"
            delay_record["altitude"] = {"value": tau, "std": sd, "unit": "s",
                                        "source": f"estimated in a first filter pass; {why} so not carried"}
            delays = ()
    drop = [layout.index(n) for n in layout.extras if (n == "bias_accel_y" and y_pass) or (n.startswith("delay_") and not delays)]
    if drop or smooth and not kept:  # (with nothing to drop, only to keep the covariances for --smooth)
        if y_pass:
            j = layout.index("bias_accel_y")
            b, sd = float(result.x[-1, j]), float(result.std[-1, j])
            biases = tuple(x for x in biases if x != "accel_y")
            Z[:, channels.index("accel_y")] -= b
            fixed_bias["accel_y"] = (b, sd, "estimated over the window in a first filter pass (no pad measurement) and "
                                            "removed from the readings")
            bias_prior.pop("accel_y")
        layout = idmodels.Layout(model=chosen, params=params, biases=biases, delays=delays)
        x0, sig0 = np.delete(x0, drop), np.delete(sig0, drop)
        q = [v for i, v in enumerate(q) if i not in drop]
        result = run_filter(layout, x0, sig0, q, Z)
    Q_rate = np.diag(np.square(q))
    if reversals > FAST_ELEVATOR:
        warnings.append(f"{fast}: the elevator's terms and the pitching moment are unreliable; log it faster, or end "
                        "the window (--end) before the excitation")
    for ch, count in result.rejected.items():
        if count:
            warnings.append(f"{count} {ch} readings failed the {settings.gate:g}-sigma innovation gate and were not used")
    if result.repairs:
        warnings.append(f"the covariance needed repair {len(result.repairs)} times (first: {result.repairs[0]})")

    columns = idresult.columns(layout, result, t, elevator, mass, airframe, channels)
    summary = idresult.summary(layout, result, t)
    smoothed = None
    if smooth:
        x_s, s_s = smoother.smooth(layout, airframe, t, result.x, result.P_history, elevator, mass, Q_rate, settings, progress)
        smoothed = idresult.smoothed(layout, x_s, s_s, t, elevator, airframe, columns)
    for p in params:
        if summary["parameters"][p]["rel_std_pct"] > 100 * idresult.CONVERGED_SIGMA * 4:
            warnings.append(f"{p} is poorly identified: relative sigma {summary['parameters'][p]['rel_std_pct']:.0f} %")
    metadata = {
        "model": chosen,
        "model_reason": reason,
        "alpha_elevator_correlation": corr,
        "window": {"start": w0, "end": w1, "reason": window_reason, "steps": int(t.size)},
        **summary,
        "biases": {**{b: {**summary["parameters"].pop(f"bias_{b}"), "source": "estimated in flight"} for b in biases},
                   **{b: {"value": v, "std": sd, "source": src} for b, (v, sd, src) in fixed_bias.items()}},
        "bias_estimation": "on" if biases or fixed_bias else "off",
        "delays": idresult.delay_record(delay_record, {d: summary["parameters"].pop(f"delay_{d}") for d in delays}, boost_lag),
        "channels": channels,
        "tuning": {
            "measurement_noise": {c: {"sigma": R[c], "unit": UNITS[c], "source": noise_source[c]} for c in channels},
            "priors": {p: {"value": priors[p][0][0], "std": priors[p][0][1], "source": priors[p][1]} for p in params},
            "bias_priors": {b: {"value": v, "std": sd, "source": src} for b, (v, sd, src) in bias_prior.items()},
            "process_noise_per_sqrt_s": dict(zip(layout.names, q)),
            "sigma_points": {"alpha": settings.alpha, "beta": settings.beta, "kappa": settings.kappa},
            "gate_sigma": settings.gate,
            "gate_release_s": settings.gate_release,
            "max_substep": settings.max_substep,
            "elevator_hold": settings.elevator_hold,
            "elevator": elevator_record,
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


LUMPED_FIT = 1.05  # auto keeps the lumped model while its a_y innovations' RMS is within this factor of the full model's


def _collinear_choice(reason, telemetry_path, *args) -> tuple[IdentifyResult, list]:
    """Where alpha and the elevator move together (|r| > COLLINEAR) auto fits both the lumped
    and the full model, and keeps the lumped one unless its lift fits the normal accelerometer
    worse: its a_y innovations' RMS (after the first 5 s) more than LUMPED_FIT times the full
    model's. On the paper's collinear segment the two fit a_y alike (ratio 0.98-1.00); where
    the flight still separates alpha from the elevator the lumped lift, cl_alpha* alpha, leaves
    the elevator's own part out (ratio 1.07-1.20, and a cl RMS error two to five times the
    full model's)."""
    fits, failed = {}, {}
    for m in ("lumped", "full"):
        try:
            fits[m] = identify(telemetry_path, args[0], m, *args[1:])
        except WorkFailed as exc:
            failed[m] = exc
    if not fits:
        raise failed["lumped"]

    def rms(result):
        c = result.columns
        k = c["time"] >= c["time"][0] + 5.0
        return float(np.sqrt(np.nanmean(c["innov_accel_y"][k] ** 2)))

    if len(fits) == 2:
        a_y = {m: rms(fits[m][0]) for m in fits}
        ratio = a_y["lumped"] / a_y["full"]
        pick = "lumped" if ratio <= LUMPED_FIT else "full"
        why = (f"; the lumped model's a_y innovations are {ratio:.2f} times the full model's RMS "
               f"({a_y['lumped']:.4f} against {a_y['full']:.4f} m/s²), " +
               ("so the lumped model" if pick == "lumped" else
                f"over {LUMPED_FIT:g}: the flight still separates them, so the full model"))
    else:
        pick = next(iter(fits))
        other = "full" if pick == "lumped" else "lumped"
        a_y, why = None, f"; the {other} model diverged ({failed[other].detail}), so the {pick} model"
    result, inputs_ = fits[pick]
    head = reason.split(", so the lumped model")[0]
    result.metadata["model_reason"] = head + why
    result.metadata["model_comparison"] = {"accel_y_innovation_rms": a_y, "threshold": LUMPED_FIT}
    result.settings["model"] = "auto"
    return result, inputs_


DELAY_PRIOR = 0.3  # s, one sigma of the altitude channel's delay before the flight says
DELAY_WALK = 1e-4  # s per sqrt(s): the delay is the sensor's, and steady
BOOST_LAG_MIN = 0.02  # s: a boost-fitted barometer delay under this is left to the delay state
BOOST_LAG_FIT = 0.5  # ... and one is used only where it halves the boost fit's RMS residual
DELAY_SIGNIFICANT = 3.0  # a first pass's delay is carried only if it is a lag of more than this many sigmas


def run(telemetry_path, output, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
        progress=None, smooth=False) -> IdentifyResult:
    """Identify and write the identification table to ``output`` (atomically)."""
    result, vehicle_inputs = identify(telemetry_path, vehicle_path, model, start, end, estimate_bias, tuning_path, progress, smooth)
    inputs = [input_record(telemetry_path)] + vehicle_inputs + ([input_record(tuning_path)] if tuning_path else [])
    write_table(output, result.columns, "identification", "identify", result.settings, inputs, result.metadata)
    return result
