"""Column maps (docs/contract.md, "Column map for ingest"): which log columns make each canonical column.

A map is TOML with one ``[columns.<canonical>]`` table per canonical telemetry column:

    [columns.altitude]
    name = "Alt (ft)"          # or names = [...] with weights = [...] (a weighted sum)
    unit = "ft"                # any unit pint parses; "g" is standard gravity for accelerations
    scale = 1.0                # optional: value = scale * raw + offset, in the log's unit,
    offset = 0.0               #   before the conversion to SI

A channel logged on a time base of its own (a logger that writes two series side by side)
names that column: ``time = "Accel time (s)"``, with ``time_unit`` (default ``"s"``); the
channels are merged onto the union of the times, each missing where it was not sampled.

``altitude`` may be mapped from a pressure column (a pressure unit): it is then converted
through the standard atmosphere relative to the pad pressure before liftoff.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from functools import lru_cache

from .errors import InputError, read_text

# Canonical column -> (SI unit, pint dimensionality description).
CANONICAL = {
    "time": "s",
    "altitude": "m",
    "accel_x": "m/s^2",
    "accel_y": "m/s^2",
    "velocity": "m/s",
    "pitch_rate": "rad/s",
    "pitch": "rad",
    "alpha": "rad",
    "elevator": "rad",
    "mass": "kg",
    "airbrake": "dimensionless",  # deployment, 0 to 1 ("percent" converts)
    # the GPS's inputs; ingest turns them into gps_altitude above the pad and gps_speed (core.gps)
    "gps_altitude": "m",  # geometric, above sea level
    "latitude": "rad",
    "longitude": "rad",
    "gps_sats": "dimensionless",
    "gps_dop": "dimensionless",
}
_ACCELERATIONS = {"accel_x", "accel_y"}
_GRAVITY_WORDS = re.compile(r"(?<![A-Za-z_])(g|G|gs|g's|gee)(?![A-Za-z_0-9])")


@dataclass(frozen=True)
class ColumnSpec:
    """How one canonical column is made: SI = factor * (scale * sum(w_i * raw_i) + offset)."""

    canonical: str
    names: tuple
    weights: tuple
    unit: str
    scale: float
    offset: float
    factor: float  # to SI (Pa for a pressure-mapped altitude)
    pressure: bool = False  # altitude given as pressure
    time: str | None = None  # the log column of this channel's own times (a log with two time bases)
    time_factor: float = 1.0  # that column's unit to s

    def describe(self) -> str:
        """Return the log column(s) behind this channel, for messages."""
        if len(self.names) == 1:
            return f"'{self.names[0]}'"
        return " + ".join(f"{w:g}*'{n}'" for n, w in zip(self.names, self.weights))


@dataclass(frozen=True)
class ColumnMap:
    source: str
    columns: dict  # canonical -> ColumnSpec

    def __contains__(self, canonical: str) -> bool:
        return canonical in self.columns


@lru_cache(maxsize=1)
def _registry():
    import pint

    try:  # pint's own cache of its parsed definitions halves the registry's start-up (0.33 s to 0.16 s)
        return pint.UnitRegistry(cache_folder=":auto:")
    except OSError:
        return pint.UnitRegistry()


def unit_factor(unit: str, canonical: str, source: str) -> tuple[float, bool]:
    """Return (factor to SI, is_pressure) for ``unit`` on canonical column ``canonical``."""
    import pint

    ureg = _registry()
    text = unit.strip()
    if canonical in _ACCELERATIONS:
        text = re.sub(r"(?<![A-Za-z_])m[gG](?![A-Za-z_0-9])", "(0.001*g0)", text)  # milli-g, not milligram
        text = _GRAVITY_WORDS.sub("g0", text)
    try:
        q = ureg.parse_expression(text) if text else ureg.Quantity(1.0)
        if not isinstance(q, pint.Quantity):
            q = ureg.Quantity(float(q))
    except Exception:  # pint's parser raises many kinds (AssertionError for "m/", ZeroDivisionError for "1/0"): all mean the same
        raise InputError(f"unknown unit {unit!r}; expected a unit such as m, ft, ms, g, deg/s", file=source, column=canonical) from None
    target = CANONICAL[canonical]
    factor, pressure = None, False
    if canonical == "altitude":
        try:
            factor, pressure = float(q.to("Pa").magnitude), True
        except pint.errors.DimensionalityError:
            pass
    if factor is None:
        try:
            factor = float(q.to(target).magnitude)
        except pint.errors.DimensionalityError:
            extra = " or a pressure unit" if canonical == "altitude" else ""
            raise InputError(f"unit {unit!r} cannot be converted to {target}{extra}", file=source, column=canonical) from None
    if not math.isfinite(factor) or factor == 0:
        raise InputError(f"unit {unit!r} is {factor:g} {target}; expected a unit such as m, ft, ms, g, deg/s",
                         file=source, column=canonical)
    return factor, pressure


def _number(table, key, default, source, canonical):
    v = table.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"key '{key}': expected a number, got {v!r}", file=source, column=canonical)
    return float(v)


def parse_map(text: str, source: str) -> ColumnMap:
    """Parse column-map TOML ``text``; ``source`` names it in messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML ({exc})", file=source) from None
    for key in data:
        if key != "columns":
            raise InputError(f"unknown key '{key}'; expected only [columns.<name>] tables", file=source)
    cols = data.get("columns")
    if not isinstance(cols, dict) or not cols:
        raise InputError("no [columns.<name>] tables; expected at least time and altitude", file=source)
    out = {}
    for canonical, table in cols.items():
        if canonical not in CANONICAL:
            raise InputError(f"unknown canonical column '{canonical}'; expected one of: {', '.join(CANONICAL)}", file=source)
        if not isinstance(table, dict):
            raise InputError(f"[columns.{canonical}] must be a table with name and unit", file=source)
        for key in table:
            if key not in ("name", "names", "weights", "unit", "scale", "offset", "time", "time_unit"):
                raise InputError(f"unknown key '{key}' in [columns.{canonical}]; expected name or names/weights, unit, scale, "
                                 "offset, time, time_unit", file=source)
        if ("name" in table) == ("names" in table):
            raise InputError(f"[columns.{canonical}] needs exactly one of 'name' or 'names'", file=source)
        if "name" in table:
            if not isinstance(table["name"], str) or "weights" in table:
                raise InputError(f"[columns.{canonical}] 'name' must be a string (use names/weights for a sum)", file=source)
            names, weights = (table["name"],), (1.0,)
        else:
            names, weights = table["names"], table.get("weights")
            if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
                raise InputError(f"[columns.{canonical}] 'names' must be a list of column names", file=source)
            if not isinstance(weights, list) or len(weights) != len(names) or not all(
                isinstance(w, (int, float)) and not isinstance(w, bool) for w in weights
            ):
                raise InputError(f"[columns.{canonical}] 'weights' must be a list of {len(names)} numbers, one per name", file=source)
            names, weights = tuple(names), tuple(float(w) for w in weights)
        unit = table.get("unit")
        if not isinstance(unit, str):
            raise InputError(f"[columns.{canonical}] needs a 'unit' string (use \"1\" for a dimensionless column)", file=source)
        factor, pressure = unit_factor(unit, canonical, source)
        own_time, time_factor = table.get("time"), 1.0
        if own_time is not None:
            if canonical == "time" or not isinstance(own_time, str):
                raise InputError(f"[columns.{canonical}] 'time' must name the log column of this channel's own times"
                                 + (" (not in [columns.time])" if canonical == "time" else ""), file=source)
            time_unit = table.get("time_unit", "s")
            if not isinstance(time_unit, str):
                raise InputError(f"[columns.{canonical}] 'time_unit' must be a unit string such as \"s\" or \"ms\"", file=source)
            time_factor, _ = unit_factor(time_unit, "time", source)
        elif "time_unit" in table:
            raise InputError(f"[columns.{canonical}] 'time_unit' needs 'time' (the column of this channel's own times)", file=source)
        out[canonical] = ColumnSpec(
            canonical=canonical,
            names=names,
            weights=weights,
            unit=unit,
            scale=_number(table, "scale", 1.0, source, canonical),
            offset=_number(table, "offset", 0.0, source, canonical),
            factor=factor,
            pressure=pressure,
            time=own_time,
            time_factor=time_factor,
        )
    for required in ("time", "altitude"):
        if required not in out:
            raise InputError(f"the map has no [columns.{required}]; time and altitude are required", file=source)
    return ColumnMap(source=source, columns=out)


def load_map(path) -> ColumnMap:
    """Read and parse the column map at ``path``."""
    return parse_map(read_text(path, "column map"), str(path))
