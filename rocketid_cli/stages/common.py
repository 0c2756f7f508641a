"""Helpers shared by the stages that read telemetry: the vehicle, and channel presence."""

from __future__ import annotations

import numpy as np

from ..core import aero
from ..errors import InputError
from ..tables import input_record
from ..vehicle import load_vehicle, vehicle_from_metadata


def resolve_vehicle(vehicle_path, meta: dict, source):
    """Return (vehicle, inputs) from ``--vehicle`` or else the vehicle recorded in ``meta``."""
    if vehicle_path is not None:
        v = load_vehicle(vehicle_path)
        inputs = [input_record(vehicle_path)]
        if v.aero_table_file:
            inputs.append(input_record(vehicle_path.parent / v.aero_table_file))
        return v, inputs
    record = meta.get("vehicle")
    if not record:
        raise InputError("no vehicle: pass --vehicle V.toml (or ingest with --vehicle so that it is recorded)", file=source)
    return vehicle_from_metadata(record, str(source)), []


def day_air(vehicle) -> dict:
    """The metadata's ``atmosphere``: the day's air the altitude channel was read in.

    A barometric logger (and ingest, from a pressure) computes a standard-atmosphere height. With
    the vehicle's ``site_temperature`` it is turned into the geometric height above the pad
    (core.atmosphere.geometric_height); without it the standard atmosphere is assumed."""
    if vehicle is None or vehicle.site_temperature is None:
        return {"site_temperature": None, "temperature_offset": 0.0,
                "altitude": "the barometer's standard-atmosphere height, taken as the height (no site_temperature)"}
    dtemp = vehicle.temperature_offset
    return {"site_temperature": vehicle.site_temperature, "temperature_offset": dtemp,
            "altitude": f"the geometric height above the pad, from the barometer's standard-atmosphere height on a day "
                        f"{dtemp:+.1f} K from the standard atmosphere at the site ({vehicle.site_temperature:g} K)"}


def check_day_air(vehicle, telemetry_meta: dict, source) -> None:
    """Refuse a vehicle whose day's air is not the one the telemetry's altitude was read in.

    ingest (and simulate) record in ``atmosphere`` the temperature offset the altitude channel
    was turned into geometric height with (a telemetry file without the record: the standard
    atmosphere). Identifying it in other air would take the heights of one day with the density
    of another."""
    recorded = (telemetry_meta.get("atmosphere") or {}).get("temperature_offset", 0.0)
    wanted = vehicle.temperature_offset
    if abs(recorded - wanted) > 1e-6:
        given = "no site_temperature" if vehicle.site_temperature is None else f"site_temperature = {vehicle.site_temperature:g} K"
        raise InputError(f"its altitude was read in air {recorded:+.1f} K from the standard atmosphere, and the vehicle "
                         f"{vehicle.source} has {given} ({wanted:+.1f} K); expected the same: ingest the log again with "
                         "this --vehicle", file=source)


def present(frame, name) -> bool:
    """Return True if ``frame`` has column ``name`` with at least one finite value."""
    return name in frame.columns and bool(np.isfinite(frame[name].to_numpy(dtype=float)).any())


def fill_gaps(t, y):
    """Return ``y`` with its missing samples interpolated linearly in ``t`` (held beyond its
    first and last finite ones): an input such as the elevator is never zero for a dropout."""
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if ok.all() or not ok.any():
        return np.nan_to_num(y)
    return np.interp(t, np.asarray(t, dtype=float)[ok], y[ok])


TRUTH_COLUMNS = ("true_cl", "true_cd", "true_cm", "true_alpha", "true_elevator", "true_pitch_rate", "true_velocity")


def truth_reference(frame, t0, t1, reference_length) -> dict:
    """The paper's reference values: the least-squares fit of a simulation's true coefficients
    to each model's structure over t0 <= time <= t1 (parameter name -> value). The drag fit
    lets C_d0 follow the true Mach number where the log has it (:func:`.aero.fit_full_model`)."""
    t = frame["time"].to_numpy(dtype=float)
    T = frame[(t >= t0) & (t <= t1)]
    mach = T["true_mach"].to_numpy(dtype=float) if "true_mach" in T else None
    ref = dict(zip(aero.FULL, aero.fit_full_model(*(T[c].to_numpy(dtype=float) for c in TRUTH_COLUMNS), reference_length,
                                                  mach=mach)))
    alpha, cl = T["true_alpha"].to_numpy(dtype=float), T["true_cl"].to_numpy(dtype=float)
    ref["cl_alpha_star"] = float(np.linalg.lstsq(alpha[:, None], cl, rcond=None)[0][0])
    return ref


def accuracy_against_truth(telemetry, columns, metadata, reference_length, settle=8.0) -> dict:
    """How well an identification matches a simulation's truth, from ``settle`` s after its
    window starts: the drag coefficient's median and 95th-percentile relative error, the lift
    coefficient's RMS error as a fraction of its RMS, the least-squares reference of each
    parameter (:func:`truth_reference`) and the selection of identification rows used."""
    tt = telemetry["time"].to_numpy(dtype=float)
    ti = np.searchsorted(tt, columns["time"] - 1e-9)
    sel = columns["time"] >= metadata["window"]["start"] + settle
    cd_err = np.abs(columns["cd"][sel] / telemetry["true_cd"].to_numpy(dtype=float)[ti][sel] - 1)
    true_cl = telemetry["true_cl"].to_numpy(dtype=float)[ti][sel]
    cl_rms = np.sqrt(np.mean((columns["cl"][sel] - true_cl) ** 2)) / np.sqrt(np.mean(true_cl**2))
    return {
        "cd_median": float(np.median(cd_err)), "cd_p95": float(np.percentile(cd_err, 95)), "cl_rms": float(cl_rms),
        "reference": truth_reference(telemetry, metadata["window"]["start"] + settle, metadata["window"]["end"], reference_length),
        "selection": sel,
    }
