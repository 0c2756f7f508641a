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


def present(frame, name) -> bool:
    """Return True if ``frame`` has column ``name`` with at least one finite value."""
    return name in frame.columns and bool(np.isfinite(frame[name].to_numpy(dtype=float)).any())


TRUTH_COLUMNS = ("true_cl", "true_cd", "true_cm", "true_alpha", "true_elevator", "true_pitch_rate", "true_velocity")


def truth_reference(frame, t0, t1, reference_length) -> dict:
    """The paper's reference values: the least-squares fit of a simulation's true coefficients
    to each model's structure over t0 <= time <= t1 (parameter name -> value)."""
    t = frame["time"].to_numpy(dtype=float)
    T = frame[(t >= t0) & (t <= t1)]
    ref = dict(zip(aero.FULL, aero.fit_full_model(*(T[c].to_numpy(dtype=float) for c in TRUTH_COLUMNS), reference_length)))
    alpha, cl = T["true_alpha"].to_numpy(dtype=float), T["true_cl"].to_numpy(dtype=float)
    ref["cl_alpha_star"] = float(np.linalg.lstsq(alpha[:, None], cl, rcond=None)[0][0])
    return ref
