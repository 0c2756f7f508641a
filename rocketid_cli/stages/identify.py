"""``rocketid identify``: UKF identification of the aerodynamic parameters (paper §2-3).

Four steps, each a module: read the telemetry once into arrays (:mod:`.idread`); plan every
decision before the filter runs, as frozen records (:mod:`.idplan`: the window and the model,
noise, biases, delays, priors, the readings as the filter takes them); run the filter passes
the plan asks for (:mod:`.idpasses`); and build the table and its metadata from the plan and
the passes' outcome (:mod:`.idresult`).
"""

from __future__ import annotations

from ..errors import UsageError
from ..tables import input_record, refuse_overwrite, write_table
from . import idguards, idpasses, idplan, idread, idresult
from .common import resolve_vehicle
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
    tuning = load_tuning(tuning_path)
    options = idplan.Options(model, start, end, estimate_bias, smooth)
    plan = idplan.plan(flight, vehicle, tuning, options)
    if plan.choice.compare:
        outcome, comparison = idpasses.compare(plan, progress)
    else:
        outcome, comparison = idpasses.run(plan, plan.candidates[0], progress), None
    settings = {**options._asdict(), "vehicle": None if vehicle_path is None else str(vehicle_path),
                "tuning": None if tuning_path is None else str(tuning_path)}
    result = idresult.build(plan, outcome, comparison, vehicle.to_metadata(), settings)
    idguards.check(plan, result)
    return result, vehicle_inputs


def run(telemetry_path, output, vehicle_path=None, model="auto", start=None, end=None, estimate_bias=None, tuning_path=None,
        progress=None, smooth=False) -> IdentifyResult:
    """Identify and write the identification table to ``output`` (atomically)."""
    refuse_overwrite([output], [telemetry_path, vehicle_path, tuning_path])
    result, vehicle_inputs = identify(telemetry_path, vehicle_path, model, start, end, estimate_bias, tuning_path, progress, smooth)
    inputs = [input_record(telemetry_path)] + vehicle_inputs + ([input_record(tuning_path)] if tuning_path else [])
    write_table(output, result.columns, "identification", "identify", result.settings, inputs, result.metadata)
    return result
