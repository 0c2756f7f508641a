"""``rocketid identify``: UKF identification of the aerodynamic parameters (paper §2-3).

Four steps, each a module: read the telemetry once into arrays (:mod:`.idread`); plan every
decision before the filter runs, as frozen records (:mod:`.idplan`: the window and the model,
noise, biases, delays, priors, the readings as the filter takes them); run the filter passes
the plan asks for (:mod:`.idpasses`); and build the table and its metadata from the plan and
the passes' outcome (:mod:`.idresult`).
"""

from __future__ import annotations

from dataclasses import replace

from ..core import events
from ..core.rules import APOGEE_OVERRUN, ILL_CONDITIONED, MIN_WINDOW
from ..errors import RocketidError, UsageError, WorkFailed
from ..tables import input_record, refuse_overwrite, write_table
from . import idcheck, idchoice, idguards, idpasses, idplan, idread, idresult
from .common import check_day_air, resolve_vehicle
from .idresult import IdentifyResult
from .idtuning import load_tuning

MODELS = ("auto", "full", "lumped", "drag")


def identify(telemetry_path, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
             progress=None, smooth=False) -> tuple[IdentifyResult, list]:
    """Identify the aerodynamic parameters from a telemetry file; return (result, the vehicle files' input records)."""
    if model not in MODELS:
        raise UsageError(f"--model: expected auto, full, lumped or drag, got {model!r}")
    flight = idread.read(telemetry_path)
    vehicle, vehicle_inputs = resolve_vehicle(vehicle_path, flight.meta, telemetry_path)
    check_day_air(vehicle, flight.meta, telemetry_path)
    tuning = load_tuning(tuning_path)
    options = idplan.Options(model, start, end, estimate_bias, smooth)
    settings = {**options._asdict(), "vehicle": None if vehicle_path is None else str(vehicle_path),
                "tuning": None if tuning_path is None else str(tuning_path)}
    try:
        plan, result = _attempt(flight, vehicle, tuning, options, settings, progress)
    except WorkFailed as failed:
        # A parachute whose shock falls between a slow log's samples leaves the window running
        # on into the descent, which no coast model describes: end it at the barometric apogee.
        apogee = _apogee_end(flight, options)
        if apogee is None or not _past(failed, apogee):
            raise
        options = options._replace(end=apogee)
        try:
            plan, result = _attempt(flight, vehicle, tuning, options, settings, progress)
        except WorkFailed:
            raise failed from None
        window = result.metadata["window"]
        window["reason"] = window["reason"].replace("end from --end", f"end at the barometric apogee at {apogee:.2f} s")
        why = failed.detail.split("; no output written")[0]
        result.warnings.append(f"the window to the log's own end of the coast could not be identified ({why}); it "
                               f"ends at the barometric apogee at {apogee:.2f} s instead: past it a parachute likely deployed "
                               "with a shock the log's rate does not resolve (give --end to choose the end)")
    if vehicle.launch_given and options.start is None and "pitch" not in plan.channels:
        # (with a pitch channel the attitude is logged, and [launch] only seeds the pad's)
        _launch_sensitivity(flight, vehicle, tuning, options, result)
    return result, vehicle_inputs


def _attempt(flight, vehicle, tuning, options, settings, progress):
    """Plan, run the passes, build the result and apply the guards; return (plan, result)."""
    plan = idplan.plan(flight, vehicle, tuning, options)
    if plan.choice.compare:
        outcome, comparison = idpasses.compare(plan, progress)
    else:
        outcome, comparison = idpasses.run(plan, plan.candidates[0], progress), None
    result = idresult.build(plan, outcome, comparison, vehicle.to_metadata(), settings)
    idguards.check(plan, result)
    if plan.path_record is not None:
        idcheck.cross_check(plan, result)
    return plan, result


def _apogee_end(flight, options):
    """The barometric apogee (s), where the automatic window runs more than APOGEE_OVERRUN past
    it and ends there at least MIN_WINDOW after its start; else None."""
    if options.end is not None:
        return None
    try:
        window = idchoice.detect_window(flight, options.start, None)
    except RocketidError:
        return None
    apogee = events.detect_apogee(flight.time, flight.channels["altitude"])[0]
    if apogee is None or window.end <= apogee + APOGEE_OVERRUN or apogee - window.start < MIN_WINDOW:
        return None
    return float(apogee)


def _past(failed, apogee) -> bool:
    """Whether ``failed`` may come from the window's stretch past the apogee: a divergence
    after it, or a guard on the whole window's estimates (no time)."""
    when = getattr(failed, "at", None)
    return when is None or when > apogee


def _launch_sensitivity(flight, vehicle, tuning, options, result) -> None:
    """Run the plan and passes again without the vehicle's optional [launch] section (without a
    pitch channel its elevation and rail steer the boost fit, the start state and the pad
    biases); where that moves a parameter by more than its sigma and ILL_CONDITIONED, warn
    that the result is ill-conditioned on it, and record the figures in the metadata
    (``launch_sensitivity``). The warnings list is the metadata's, so it is appended to."""
    try:
        alt_plan = idplan.plan(flight, replace(vehicle, launch_given=False), tuning, options)
        # the same noises the search kept: the question is [launch], not the noise
        kept = result.metadata["tuning"]["process_noise_per_sqrt_s"]
        alt_plan = replace(alt_plan, gust_search=False, final_walks={s: kept[s] for s in ("velocity", "alpha") if s in kept})
        alt = idpasses.compare(alt_plan)[0] if alt_plan.choice.compare else idpasses.run(alt_plan, alt_plan.candidates[0])
    except RocketidError as exc:
        result.metadata["launch_sensitivity"] = {"without_launch": None, "error": exc.detail}
        result.warnings.append(f"the result is ill-conditioned on the vehicle's [launch] section: without it the "
                               f"identification fails ({exc.detail})")
        return
    moved = {}
    for p, est in result.metadata["parameters"].items():
        if p in alt.layout.names:
            other = float(alt.result.x[-1, alt.layout.index(p)])
            moved[p] = {"with": est["value"], "without": other, "sigmas": abs(other - est["value"]) / est["std"],
                        "relative": abs(other / est["value"] - 1) if est["value"] else float("inf")}
    result.metadata["launch_sensitivity"] = {"without_launch": moved}
    # past its sigma and past ILL_CONDITIONED of its value (a random-walk parameter's final
    # sigma is its last seconds': on a clean flight cd0 moves 1.05 sigma, 0.9 %)
    big = {p: m for p, m in moved.items() if m["sigmas"] > 1.0 and m["relative"] > ILL_CONDITIONED
           and not p.startswith(("bias_", "delay_"))}
    if big:
        result.warnings.append("the result is ill-conditioned on the vehicle's [launch] section: leaving it out moves "
                               + ", ".join(f"{p} from {m['with']:.4g} to {m['without']:.4g} ({m['sigmas']:.1f} sigma)"
                                           for p, m in big.items())
                               + " (its elevation and rail steer the start state and the pad biases)")


def identify_causal(telemetry_path, vehicle_path=None, model="auto", estimate_bias=None, tuning_path=None,
                    progress=None) -> tuple[IdentifyResult, list]:
    """Identify as ``rocketid live`` does, each step from the readings up to it (:mod:`.causal`),
    from a finished telemetry file; return (result, the vehicle files' input records)."""
    from . import causal

    if model not in MODELS:
        raise UsageError(f"--model: expected auto, full, lumped or drag, got {model!r}")
    flight = idread.read(telemetry_path)
    vehicle, vehicle_inputs = resolve_vehicle(vehicle_path, flight.meta, telemetry_path)
    check_day_air(vehicle, flight.meta, telemetry_path)
    tuning = load_tuning(tuning_path)
    settings = {"model": model, "estimate_bias": estimate_bias, "causal": True,
                "vehicle": None if vehicle_path is None else str(vehicle_path),
                "tuning": None if tuning_path is None else str(tuning_path)}
    online = causal.run_file(flight, vehicle, tuning, model, estimate_bias, progress)
    return online.finish(vehicle.to_metadata(), settings), vehicle_inputs


def run(telemetry_path, output, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
        progress=None, smooth=False, causal=False) -> IdentifyResult:
    """Identify and write the identification table to ``output`` (atomically); ``causal``: as
    :func:`identify_causal` does."""
    refuse_overwrite([output], [telemetry_path, vehicle_path, tuning_path])
    if causal:
        for name, given in (("--start", start is not None), ("--end", end is not None), ("--smooth", smooth)):
            if given:
                raise UsageError(f"{name}: not with --causal, which finds the window as the readings arrive and looks at "
                                 "no later reading")
        result, vehicle_inputs = identify_causal(telemetry_path, vehicle_path, model, estimate_bias, tuning_path, progress)
    else:
        result, vehicle_inputs = identify(telemetry_path, vehicle_path, model, start, end, estimate_bias, tuning_path,
                                          progress, smooth)
    inputs = [input_record(telemetry_path)] + vehicle_inputs + ([input_record(tuning_path)] if tuning_path else [])
    write_table(output, result.columns, "identification", "identify", result.settings, inputs, result.metadata)
    return result
