"""PerfectFlite StratoLogger flight data as PerfectFlite's DataCap exports it, recognised by its header.

DataCap writes one row per sample (20 Hz) with the columns ``Time`` (s from launch
detection), ``Altitude`` (feet above the pad), and then ``Velocity`` (ft/s, DataCap's
derivative of the altitude: not mapped), ``Temp.`` (with a unit letter, ``58.7F``) and
``Voltage``. The altitude is the barometer's, the only flight channel the logger has. DataCap
can also export in metres; such a file needs a column map (the ingest summary's apogee shows
a feet/metres slip at once).
"""

from __future__ import annotations

from ..colmap import ColumnMap, parse_map

NAME = "PerfectFlite StratoLogger (DataCap)"
_OTHERS = {"velocity", "temp.", "temp", "temperature", "voltage"}


def _names(header) -> list:
    return [h.strip().lower() for h in header]


def detect(header) -> bool:
    """Return True for DataCap's header: ``Time`` and ``Altitude`` first, then only DataCap's
    own columns, with ``Temp.`` or ``Voltage`` among them."""
    names = _names(header)
    return (names[:2] == ["time", "altitude"] and set(names[2:]) <= _OTHERS
            and bool(set(names[2:]) & {"temp.", "temp", "temperature", "voltage"}))


def column_maps(header) -> tuple[ColumnMap, dict]:
    time, altitude = header[0], header[1]
    text = f'[columns.time]\nname = "{time}"\nunit = "s"\n\n[columns.altitude]\nname = "{altitude}"\nunit = "ft"\n'
    return parse_map(text, "StratoLogger built-in map"), {}
