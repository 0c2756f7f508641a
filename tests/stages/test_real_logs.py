"""Real logs from real flight computers (../shared/flight_logs/); skipped where that folder is absent."""

import re

import numpy as np
import pytest

from rocketid_cli.stages.ingest import ingest

from ..conftest import SHARED

LOGS = SHARED / "flight_logs"
MAPS = __import__("pathlib").Path(__file__).resolve().parents[1] / "real"
pytestmark = pytest.mark.skipif(not LOGS.is_dir(), reason="../shared/flight_logs is not here")

TELEMETRUM = LOGS / "prometheus-2022" / "2022-06-24-serial-5115-flight-0001-TeleMetrum.csv"
TELEMEGA = LOGS / "prometheus-2022" / "2022-06-24-serial-6583-flight-0003-TeleMega.csv"
JACKPOT = LOGS / "ncsu-jackpot-1" / "jackpot_launch_1.csv"


def test_telemetrum_is_recognised_and_reaches_the_published_apogee():
    r = ingest(TELEMETRUM)
    m = r.metadata
    assert m["source_format"] == "AltOS CSV"
    assert set(r.columns) == {"time", "altitude", "accel_x", "gps_altitude", "gps_speed"}
    # the GPS: 239 fixes at 1 Hz, the pad's among them, none poor
    assert m["gps"]["good_fixes"] == 239 and m["gps"]["dropped_poor"] == 0 and abs(m["gps"]["rate_hz"] - 1.0) < 0.01
    # The team's flight card: apogee 3898 m.
    assert abs(m["apogee"] / 3898.0 - 1) < 0.01, f"expected apogee within 1 % of 3898 m, got {m['apogee']:.0f} m"
    assert -0.2 < m["liftoff_time"] < 0.1 and 4.0 < m["burnout_time"] < 5.5
    # Pad-zeroed axial accelerometer + g: about 1 g on the pad, about 0 g (free fall) near apogee.
    pad = r.columns["time"] < -0.2
    assert np.median(r.columns["accel_x"][pad]) == pytest.approx(9.80665, abs=0.3)
    assert m["duplicates_dropped"] > 0 and "repeat the previous timestamp" in r.warnings[0]


def test_telemega_corrupt_imu_is_reported_channel_by_channel():
    r = ingest(TELEMEGA)
    ch = r.channels
    assert ch["accel_x"]["status"] == "replaced" and ch["accel_x"]["source"] == "'acceleration'"
    assert ch["accel_y"]["status"] == "dropped" and "stuck" in ch["accel_y"]["reason"]
    assert ch["pitch_rate"]["status"] == "dropped" and "implausible" in ch["pitch_rate"]["reason"]
    assert "pitch_rate" not in r.columns and "accel_y" not in r.columns
    assert sum("gyro_pitch" in w for w in r.warnings) == 1
    assert abs(r.metadata["apogee"] / 3898.0 - 1) < 0.01


def test_jackpot_firm_log_with_a_tilted_imu_and_pressure_altitude():
    r = ingest(JACKPOT, MAPS / "jackpot.toml")
    m = r.metadata
    # metadata.json: apogee 762.28 m; pad pressure 1015.14 mbar at the site's weather station.
    assert abs(m["apogee"] / 762.28 - 1) < 0.02, f"expected apogee within 2 % of 762.28 m, got {m['apogee']:.1f} m"
    assert m["pad_pressure"] == pytest.approx(101514.0, rel=0.005)
    # The recovered body axis reads cos(20 deg) g on the 20 deg rod, and the boost is 5-9 g.
    t, a = r.columns["time"], r.columns["accel_x"]
    pad = t < m["liftoff_time"] - 1.0
    assert np.median(a[pad]) / 9.80665 == pytest.approx(np.cos(np.radians(20.0)), abs=0.02)
    boost = (t > m["liftoff_time"] + 0.2) & (t < m["burnout_time"] - 0.2)
    assert 4.0 < np.median(a[boost]) / 9.80665 < 10.0
    # The logger's buffer left a long gap before the flight: listed, not filled.
    assert len(m["gaps"]) == 1 and m["gaps"][0]["duration"] > 1000


def test_jackpot_identified_drag_is_refused(tmp_path):
    # The airbrakes deployed early in the coast (metadata.json), so no one drag describes it.
    # Before the flight path's reconstruction, the identified drag re-flew the apogee +25.3 %
    # and reconstruct refused it; from the reconstruction's start, the filter's accelerometer
    # bias takes the brakes' drag up (+1.2 m/s², past a sensor's 0.5) and identify refuses it,
    # naming the bias and the window.
    from rocketid_cli.errors import WorkFailed
    from rocketid_cli.stages import identify
    from rocketid_cli.stages.ingest import run as ingest_run
    from rocketid_cli.vehicle import load_vehicle

    tel, ident = tmp_path / "t.parquet", tmp_path / "i.parquet"
    ingest_run(JACKPOT, tel, MAPS / "jackpot.toml", load_vehicle(MAPS / "jackpot_vehicle.toml"), MAPS / "jackpot_vehicle.toml")
    with pytest.raises(WorkFailed) as err:
        identify.run(tel, ident, smooth=True)
    said = str(err.value)
    assert re.search(r"the accel_x bias came out \+1\.[0-9]+ m/s²", said) and "over the window 1213.69 to 1222.40 s" in said, said
    assert not ident.exists()


def _altos_shape(tmp_path, name, columns, insert=None):
    """Write the TeleMega log with only ``columns`` (in that order; ``insert`` = {name: value}
    adds a constant column, as clock, rssi and lqi are in other exports)."""
    import csv

    with open(TELEMEGA, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.lstrip("#") for h in rows[0]]
    index = {h: header.index(h) for h in header}  # the first of a repeated name (altitude: barometric, then GPS)
    out = []
    for row in rows[1:]:
        cells = {**{h: row[index[h]].strip() for h in columns if h in index}, **(insert or {})}
        out.append(",".join(cells[h] for h in columns))
    path = tmp_path / f"{name}.csv"
    path.write_text("#" + ",".join(columns) + "\n" + "\n".join(out) + "\n")
    return path


ALTOS_SHAPES = {
    # EasyMega/TeleMega eeprom export without a callsign (no call column)
    "no call": ["version", "serial", "flight", "time", "state", "state_name", "acceleration", "pressure", "altitude", "height",
                "speed", "temperature", "accel_x", "accel_y", "accel_z", "gyro_roll", "gyro_pitch", "gyro_yaw"],
    # older exports: the tick clock after time
    "with clock": ["version", "serial", "flight", "call", "time", "clock", "state", "state_name", "acceleration", "pressure",
                   "altitude", "height", "speed"],
    # a ground station's telemetry record: radio columns first
    "telemetry record": ["version", "serial", "flight", "call", "time", "rssi", "lqi", "state", "state_name", "acceleration",
                         "pressure", "altitude", "height", "speed", "battery_voltage"],
    # a user's trimmed export, in another order
    "trimmed": ["height", "time", "acceleration", "speed", "state_name"],
    # trimmed to the pressure: the altitude comes from it
    "trimmed to pressure": ["time", "state", "state_name", "acceleration", "pressure"],
}


@pytest.mark.parametrize("shape", list(ALTOS_SHAPES), ids=list(ALTOS_SHAPES))
def test_altos_exports_are_recognised_by_their_columns(tmp_path, shape):
    cols = ALTOS_SHAPES[shape]
    path = _altos_shape(tmp_path, shape.replace(" ", "-"), cols, {"clock": "0", "rssi": "-70", "lqi": "90"})
    r = ingest(path)
    assert r.metadata["source_format"] == "AltOS CSV"
    assert abs(r.metadata["apogee"] / 3898.0 - 1) < 0.02, f"{shape}: apogee {r.metadata['apogee']:.0f} m, expected about 3898 m"
    assert {"time", "altitude", "accel_x"} <= set(r.columns)


def test_an_altos_export_without_an_accelerometer_is_read_as_an_altimeter(tmp_path):
    # An EasyMini writes the barometer alone: the telemetry holds the altitude, and the events
    # come from it (burnout where the climb rate peaks).
    path = _altos_shape(tmp_path, "easymini", ["version", "serial", "flight", "time", "state", "state_name", "pressure",
                                               "altitude", "height", "speed"])
    r = ingest(path)
    assert set(r.columns) == {"time", "altitude"}
    assert abs(r.metadata["apogee"] / 3898.0 - 1) < 0.02, r.metadata["apogee"]
    assert r.metadata["liftoff_time"] < r.metadata["burnout_time"] < r.metadata["apogee_time"]
