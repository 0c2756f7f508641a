"""Altimeter-only logs: PerfectFlite StratoLogger (DataCap's export) and Eggtimer flight data,
recognised without a map, and any CSV of time and altitude with one.

The logs are written in each vendor's layout (headers as the vendors' own exports have them:
a DataCap tab-separated export with its temperature's unit letter, an Eggtimer TRS download
with its filtered columns and event flags) from a simulated passive flight, in feet, starting
at the logger's launch detection as both do.
"""

import re

import numpy as np
import pandas as pd
import pytest

from rocketid_cli.stages import identify, simulate
from rocketid_cli.stages.ingest import ingest, run

from ..conftest import default_vehicle_text, vehicle_from_text

FT = 0.3048


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    text = re.sub(r"\[controller\].*?\n\n", "", default_vehicle_text(), flags=re.S).replace("elevation_deg = 70.0", "elevation_deg = 85.0")
    path = tmp_path_factory.mktemp("altimeter") / "sim.parquet"
    simulate.run(path, vehicle_from_text(text), [], seed=4, rate_hz=20.0)
    sim = pd.read_parquet(path)
    launch = sim["time"].to_numpy() >= 1.95  # ignition at 2 s: the logger's clock starts at launch detection
    return sim[launch].reset_index(drop=True), vehicle_from_text(text), float(sim["time"][launch].iloc[0])


def _stratologger(path, sim):
    t, h = sim["time"].to_numpy() - sim["time"].iloc[0], sim["altitude"].to_numpy() / FT
    rows = "".join(f"{a:.2f}\t{b:.0f}\t58.7F\t9.6\n" for a, b in zip(t, h))
    path.write_text("Time\tAltitude\tTemp.\tVoltage\n" + rows)


def _eggtimer(path, sim):
    t, h = sim["time"].to_numpy() - sim["time"].iloc[0], sim["altitude"].to_numpy() / FT
    v = np.gradient(h, t)
    rows = "".join(f"{1000 * a:.0f},{b:.0f},{c:.0f},{b:.2f},{c:.2f},{c:.2f},0,0,0,0,0,0\n" for a, b, c in zip(t, h, v))
    path.write_text("T,Alt,Veloc,FAlt,FVeloc,FVeloc2,LDA,LowV,Apogee,N-O,Drogue,Main\n" + rows)


@pytest.mark.parametrize("vendor,writer,name", [("StratoLogger", _stratologger, "flight.txt"),
                                                ("Eggtimer", _eggtimer, "flight.csv")])
def test_altimeter_exports_are_recognised_and_read_in_metres(tmp_path, flight, vendor, writer, name):
    sim, _, t0 = flight
    writer(tmp_path / name, sim)
    r = ingest(tmp_path / name)
    assert vendor in r.metadata["source_format"]
    assert set(r.columns) == {"time", "altitude"}
    true_apogee = float(sim["true_altitude"].max())
    assert abs(r.metadata["apogee"] - true_apogee) < 2.0, (r.metadata["apogee"], true_apogee)  # feet read as feet
    # Burnout from the altitude alone: where the climb rate peaks, in the motor's tail-off (4.3-4.5 s after ignition).
    burnout = r.metadata["burnout_time"] + t0
    assert 2.0 + 4.0 <= burnout <= 2.0 + 4.7, burnout


def test_an_altimeter_log_identifies_the_drag_from_the_altitude(tmp_path, flight):
    sim, vehicle, t0 = flight
    _stratologger(tmp_path / "flight.txt", sim)
    run(tmp_path / "flight.txt", tmp_path / "tel.parquet", vehicle=vehicle)
    result, _ = identify.identify(tmp_path / "tel.parquet")
    m = result.metadata
    assert m["model"] == "drag" and m["channels"] == ["altitude"]
    assert "barometric apogee" in m["window"]["reason"] and "gravity" in m["tuning"]["initial_speed_from"]
    truth = np.interp(result.columns["time"] + t0, sim["time"], sim["true_cd"])
    loaded = m["loaded_drag"]
    assert abs(loaded["median"] / np.median(truth) - 1) < 0.05, (loaded, float(np.median(truth)))
    # Its sigma is honest and larger than an accelerometer gives (about 1 % of cd on this flight).
    assert 0.02 < m["parameters"]["cd0"]["rel_std_pct"] / 100 < 0.2, m["parameters"]["cd0"]


def test_a_csv_of_time_and_altitude_ingests_with_a_map(tmp_path, flight):
    sim, _, _ = flight
    pd.DataFrame({"t_ms": 1000 * sim["time"], "alt_ft": sim["altitude"] / FT}).to_csv(tmp_path / "log.csv", index=False)
    (tmp_path / "map.toml").write_text('[columns.time]\nname = "t_ms"\nunit = "ms"\n[columns.altitude]\nname = "alt_ft"\n'
                                       'unit = "ft"\n')
    r = ingest(tmp_path / "log.csv", tmp_path / "map.toml")
    assert set(r.columns) == {"time", "altitude"} and r.metadata["burnout_time"] is not None
