"""Helpers shared by the stages that read telemetry: the vehicle, and channel presence."""

from __future__ import annotations

import numpy as np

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
