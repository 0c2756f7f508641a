"""Altus Metrum AltOS CSV exports (TeleMega, EasyMega, TeleMetrum, EasyMini), recognised by their header.

Columns as AltOS's AltosCSV writes them: ``time`` (s), ``acceleration`` (m/s², along the
rocket's axis, zeroed on the pad: it reads 0 at rest and -g in free fall, so the specific
force is ``acceleration + g``), ``pressure`` (Pa), ``altitude`` (m ASL, barometric; GPS
altitude comes later as ``altitude#2``), ``height`` (m above the pad), ``speed`` (the
logger's Kalman estimate of vertical speed: not airspeed, so not mapped), and on IMU
devices ``accel_x/y/z`` (m/s², x along the body) and ``gyro_roll/pitch/yaw`` (deg/s).

The IMU channels are mapped where present (``accel_y`` and ``gyro_pitch`` for the pitch
plane, valid for a vehicle that does not roll) and, like every channel, checked by ingest;
``accel_x`` has the pad-zeroed axial accelerometer as its fallback, so a log whose IMU is
corrupt still ingests on its high-g accelerometer.
"""

from __future__ import annotations

from ..colmap import ColumnMap, parse_map

NAME = "AltOS CSV"
# Names only AltOS's CSV export writes (AltosCSV: general, radio, flight state, basic sensors and
# voltages); a header is AltOS's when it has ``time`` and ``height`` and at least two of them,
# in any order, so that exports with or without ``call`` or ``clock``, ground-station
# telemetry records (``rssi``, ``lqi``) and exports trimmed to a few columns are all recognised.
_AOS_NAMES = {"version", "serial", "flight", "call", "clock", "rssi", "lqi", "state", "state_name", "speed", "accel_speed",
              "baro_speed", "drogue_voltage", "main_voltage", "battery_voltage", "pyro", "tilt"}

_TIME = """
[columns.time]
name = "time"
unit = "s"
"""
_HEIGHT = """
[columns.altitude]
name = "height"
unit = "m"
"""
_PRESSURE = """
[columns.altitude]
name = "pressure"
unit = "Pa"
"""
_AXIAL = """
[columns.accel_x]
name = "acceleration"
unit = "m/s^2"
offset = 9.80665
"""
_IMU = """
[columns.accel_x]
name = "accel_x"
unit = "m/s^2"

[columns.accel_y]
name = "accel_y"
unit = "m/s^2"

[columns.pitch_rate]
name = "gyro_pitch"
unit = "deg/s"
"""


_GPS = """
[columns.gps_altitude]
name = "altitude#2"
unit = "m"

[columns.latitude]
name = "latitude"
unit = "deg"

[columns.longitude]
name = "longitude"
unit = "deg"

[columns.gps_sats]
name = "nsat"
unit = "1"

[columns.gps_dop]
name = "pdop"
unit = "1"
"""


def _gps(names) -> str:
    """The GPS's columns where the export has them: its altitude is the second ``altitude``."""
    if not {"altitude#2", "latitude", "longitude"} <= names:
        return ""
    text = _GPS
    for col, section in (("nsat", "gps_sats"), ("pdop", "gps_dop")):
        if col not in names:
            text = text.replace(f"\n[columns.{section}]\nname = \"{col}\"\nunit = \"1\"\n", "")
    return text


def _names(header) -> set:
    return {h.lstrip("#").strip() for h in header}


def detect(header) -> bool:
    """Return True for an AltOS CSV header: ``time`` and an altitude (``height`` or
    ``pressure``), and at least two names only AltOS writes."""
    names = _names(header)
    return "time" in names and bool(names & {"height", "pressure"}) and len(names & _AOS_NAMES) >= 2


def column_maps(header) -> tuple[ColumnMap, dict]:
    """Return (the map, fallbacks): fallbacks maps a canonical column to an alternative spec.

    The altitude is ``height`` (above the pad), else the ``pressure``; the axial acceleration is
    the IMU's ``accel_x`` where the log has the pitch-plane IMU channels (with the pad-zeroed
    ``acceleration`` as its fallback), else ``acceleration`` + g. A log with neither (an
    EasyMini, a barometer only) maps the altitude alone."""
    names = _names(header)
    base = _TIME + (_HEIGHT if "height" in names else _PRESSURE) + _gps(names)
    axial = parse_map(base + _AXIAL, "AltOS built-in map") if "acceleration" in names else None
    if {"accel_x", "accel_y", "gyro_pitch"} <= names:
        imu = parse_map(base + _IMU, "AltOS built-in map")
        return imu, ({"accel_x": axial.columns["accel_x"]} if axial is not None else {})
    if axial is not None:
        return axial, {}
    return parse_map(base, "AltOS built-in map"), {}
