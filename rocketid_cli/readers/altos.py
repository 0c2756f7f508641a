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
_SIGNATURE = ("version", "serial", "flight", "call", "time", "state", "state_name", "acceleration", "pressure")

_BASE = """
[columns.time]
name = "time"
unit = "s"

[columns.altitude]
name = "height"
unit = "m"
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


def detect(header) -> bool:
    """Return True for an AltOS CSV header (its first columns are fixed)."""
    names = [h.lstrip("#").strip() for h in header[: len(_SIGNATURE)]]
    return tuple(names) == _SIGNATURE


def column_maps(header) -> tuple[ColumnMap, dict]:
    """Return (the map, fallbacks): fallbacks maps a canonical column to an alternative spec."""
    names = {h.lstrip("#").strip() for h in header}
    axial = parse_map(_BASE + _AXIAL, "AltOS built-in map")
    if {"accel_x", "accel_y", "gyro_pitch"} <= names:
        imu = parse_map(_BASE + _IMU, "AltOS built-in map")
        return imu, {"accel_x": axial.columns["accel_x"]}
    return axial, {}
