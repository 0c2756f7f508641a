
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from rocketid_cli.core import atmosphere
from rocketid_cli.errors import InputError
from rocketid_cli.stages.ingest import ingest, run
from rocketid_cli.tables import read_table

MAP = """[columns.time]
name = "Time (ms)"
unit = "ms"
[columns.altitude]
name = "Alt (ft)"
unit = "ft"
[columns.accel_x]
name = "Acc X (g)"
unit = "g"
"""


def test_vendor_log_normalises_to_its_truth(tmp_path, vendor, excited_flight):
    # The excited sample flight written as a vendor CSV (ft, g, deg/s, four fins in deg) must
    # come back within sensor noise and rounding of the simulation's truth.
    c = excited_flight.columns
    log, cmap = tmp_path / "flight.csv", tmp_path / "map.toml"
    vendor.write_vendor_csv(c, log, 50.0)
    cmap.write_text(vendor.MAP)
    result = ingest(log, cmap)
    out = result.columns
    np.testing.assert_allclose(out["time"], c["time"], atol=1e-9)
    checks = {  # channel: (truth column, tolerance: 5 sigma of the sensor noise + rounding)
        "altitude": ("true_altitude", 5 * 1.0 + 0.01),
        "velocity": ("true_velocity", 5 * 0.3 + 0.01),
        "accel_x": ("true_accel_x", 5 * 0.05 + 1e-4),
        "accel_y": ("true_accel_y", 5 * 0.05 + 1e-4),
        "pitch_rate": ("true_pitch_rate", 5 * 0.002 + 1e-5),
        "pitch": ("true_pitch", 5 * 0.002 + 1e-5),
        "elevator": ("true_elevator", 5 * 0.001 + 1e-5),
    }
    for name, (truth, tol) in checks.items():
        err = np.abs(out[name] - c[truth]).max()
        assert err < tol, f"{name}: expected within {tol} of the truth, got {err:.4g}"
    # The four fins mix back into the logged elevator exactly (up to the CSV's 4 decimals in deg).
    np.testing.assert_allclose(out["elevator"], c["elevator"], atol=1e-4 * np.pi / 180)
    np.testing.assert_allclose(out["mass"], c["mass"], rtol=1e-4)
    m = result.metadata
    assert m["liftoff_time"] == pytest.approx(excited_flight.summary["liftoff_time"], abs=0.05)
    assert m["burnout_time"] == pytest.approx(excited_flight.summary["burnout_time"], abs=0.1)
    assert m["apogee_time"] == pytest.approx(excited_flight.summary["apogee_time"], abs=0.5)
    assert m["gaps"] == [] and m["duplicates_dropped"] == 0 and result.warnings == []


def _csv(tmp_path, rows, header='"Time (ms)","Alt (ft)","Acc X (g)"', name="log.csv"):
    path = tmp_path / name
    path.write_text("# a logger\n" + header + "\n" + "\n".join(rows) + "\n")
    (tmp_path / "map.toml").write_text(MAP)
    return path, tmp_path / "map.toml"


def _three_columns(tmp_path, t, h, a, alt_unit="m", accel_unit="g", sep=","):
    """Write a log of time (s), altitude and axial acceleration, and its map; return both paths."""
    path = tmp_path / "log.csv"
    path.write_text(f"t{sep}h{sep}a\n" + "\n".join(f"{x:.3f}{sep}{y:.5f}{sep}{z:.5f}" for x, y, z in zip(t, h, a)))
    (tmp_path / "m.toml").write_text(f'[columns.time]\nname = "t"\nunit = "s"\n[columns.altitude]\nname = "h"\n'
                                     f'unit = "{alt_unit}"\n[columns.accel_x]\nname = "a"\nunit = "{accel_unit}"\n')
    return path, tmp_path / "m.toml"


def test_duplicates_are_dropped_with_a_count_and_gaps_stay_gaps(tmp_path):
    t = list(range(0, 2000, 10)) + list(range(3000, 4000, 10))  # a 1 s gap
    rows = [f"{ms},{ms / 100:.2f},{1 + 0.01 * np.sin(ms):.5f}" for ms in t]  # a live accelerometer, not a stuck one
    rows.insert(5, rows[4])
    rows.insert(9, rows[8])
    log, cmap = _csv(tmp_path, rows)
    result = ingest(log, cmap)
    assert result.metadata["duplicates_dropped"] == 2
    assert "2 rows repeat the previous timestamp and were dropped (first at row 8)" in result.warnings[0]
    assert result.metadata["gaps"] == [{"start": 1.99, "end": 3.0, "duration": pytest.approx(1.01)}]
    # Resampled at 50 Hz, nothing is invented inside the gap.
    res = ingest(log, cmap, rate_hz=50.0).columns
    inside = (res["time"] > 1.99) & (res["time"] < 3.0)
    assert inside.sum() == 50 and np.isnan(res["altitude"][inside]).all()
    assert np.isfinite(res["altitude"][~inside]).all()


def test_downsampling_is_anti_aliased(tmp_path):
    # A 31 Hz vibration on a 200 Hz accelerometer must not alias into a 10 Hz resample.
    t = np.arange(0, 20, 0.005)
    a = 1.0 + 0.5 * np.sin(2 * np.pi * 31.0 * t)
    rows = [f"{ms:.0f},{np.sin(ms):.2f},{x:.6f}" for ms, x in zip(t * 1000, a)]  # on the pad
    log, cmap = _csv(tmp_path, rows)
    res = ingest(log, cmap, rate_hz=10.0).columns
    core = (res["time"] > 1) & (res["time"] < 19)
    assert np.abs(res["accel_x"][core] / 9.80665 - 1.0).max() < 0.01
    naive = np.interp(res["time"], t, a)
    assert np.abs(naive[core] - 1.0).max() > 0.2  # plain decimation would alias


def test_out_of_range_values_are_reported_and_missing(tmp_path):
    rows = [f"{ms},{ms / 100:.2f},{1 + 0.01 * np.sin(ms):.5f}" for ms in range(0, 1000, 10)]
    rows[10] = "100,1.0,500.0"  # 500 g
    log, cmap = _csv(tmp_path, rows)
    result = ingest(log, cmap)
    assert np.isnan(result.columns["accel_x"][10])
    assert any("column 'Acc X (g)' (accel_x): 1 values outside the physical range -2000 to 2000 m/s^2" in w and "row 13" in w
               for w in result.warnings)
    assert result.channels["accel_x"]["out_of_range"] == 1


def test_pressure_becomes_altitude_above_the_pad(tmp_path):
    # A pad at 1200 m ASL; the log gives pressure in mbar.
    t = np.arange(0, 30, 0.05)
    h = 40.0 * np.clip(t - 5, 0, None) ** 1.5
    p = atmosphere.pressure(1200.0 + h) / 100.0
    a = np.where((t >= 5) & (t < 8), 6.0, np.where(t < 5, 1.0, -0.5)) + 0.001 * np.sin(37 * t)
    result = ingest(*_three_columns(tmp_path, t, p, a, alt_unit="mbar", sep=";"))
    np.testing.assert_allclose(result.columns["altitude"], h, atol=0.05)
    assert result.metadata["pad_pressure"] == pytest.approx(atmosphere.pressure(1200.0), rel=1e-6)
    assert result.metadata["liftoff_time"] == pytest.approx(4.95, abs=0.06)
    assert result.metadata["burnout_time"] == pytest.approx(8.0, abs=0.06)


def test_parquet_logs_are_read(tmp_path):
    t = np.arange(0, 10, 0.1)
    pq.write_table(pa.table({"Time (ms)": t * 1000, "Alt (ft)": t * 3, "Acc X (g)": 1 + 0.01 * np.sin(t)}), tmp_path / "log.parquet")
    (tmp_path / "map.toml").write_text(MAP)
    out = ingest(tmp_path / "log.parquet", tmp_path / "map.toml").columns
    np.testing.assert_allclose(out["altitude"], t * 3 * 0.3048)


def test_written_file_has_metadata_and_vehicle(tmp_path, vendor, excited_flight):
    from rocketid_cli.vehicle import default_vehicle

    log, cmap = tmp_path / "f.csv", tmp_path / "map.toml"
    vendor.write_vendor_csv(excited_flight.columns, log, 50.0)
    cmap.write_text(vendor.MAP)
    run(log, tmp_path / "t.parquet", cmap, default_vehicle(), None)
    frame, meta = read_table(tmp_path / "t.parquet", "telemetry")
    assert meta["command"] == "ingest" and meta["source_format"] == "CSV"
    assert [i["path"] for i in meta["inputs"]] == [str(log), str(cmap)]
    assert meta["vehicle"]["name"] == "default"
    assert set(frame.columns) == {"time", "altitude", "velocity", "accel_x", "accel_y", "pitch_rate", "pitch", "elevator", "mass"}


def test_unrecognised_log_without_a_map_is_refused(tmp_path):
    log, _ = _csv(tmp_path, ["0,0,1"])
    with pytest.raises(InputError, match="no column map given and the log's format is not one rocketid recognises"):
        ingest(log)


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None)
@given(
    st.lists(st.floats(-900.0, 90000.0), min_size=12, max_size=40, unique=True),
    st.lists(st.floats(-500.0, 500.0), min_size=40, max_size=40, unique=True),
    st.sampled_from([("ft", 0.3048), ("m", 1.0), ("km", 1000.0)]),
    st.sampled_from([("g", 9.80665), ("m/s^2", 1.0), ("ft/s^2", 0.3048)]),
    st.sampled_from([",", ";", "\t"]),
)
def test_any_csv_the_map_describes_ingests_to_the_direct_conversion(tmp_path_factory, h_si, a_si, alt_unit, acc_unit, delim):
    tmp = tmp_path_factory.mktemp("prop")
    h = np.array(h_si) / alt_unit[1]
    a = np.array(a_si[: len(h_si)]) / acc_unit[1]
    text = delim.join(['"T (s)"', '"Height"', '"Acc"']) + "\n"
    text += "\n".join(delim.join([f"{0.01 * i:.2f}", repr(float(x)), repr(float(y))]) for i, (x, y) in enumerate(zip(h, a)))
    (tmp / "log.csv").write_text(text)
    (tmp / "m.toml").write_text(f'[columns.time]\nname = "T (s)"\nunit = "s"\n[columns.altitude]\nname = "Height"\nunit = "{alt_unit[0]}"\n'
                                f'[columns.accel_x]\nname = "Acc"\nunit = "{acc_unit[0]}"\n')
    out = ingest(tmp / "log.csv", tmp / "m.toml").columns
    np.testing.assert_allclose(out["altitude"], h * alt_unit[1], rtol=1e-12)
    np.testing.assert_allclose(out["accel_x"], a * acc_unit[1], rtol=1e-12, atol=1e-12)


def test_a_log_that_starts_in_the_coast_keeps_its_accelerometer(tmp_path, vendor, excited_flight):
    # A logger switched on after burnout: no pad, no boost; decelerating from the first row.
    c = {k: v[v.shape[0] // 5:] if hasattr(v, "shape") else v for k, v in excited_flight.columns.items()}
    log, cmap = tmp_path / "coast.csv", tmp_path / "map.toml"
    vendor.write_vendor_csv(c, log, 50.0)
    cmap.write_text(vendor.MAP)
    result = ingest(log, cmap)
    assert result.channels["accel_x"]["status"] == "ok" and "accel_x" in result.columns


def test_two_time_bases_are_merged_onto_the_union_of_their_times(tmp_path):
    # A Raven-style export: the accelerometer at 40 Hz on its own time column (to 3 s), the
    # altitude at 10 Hz on another, side by side in one file; rows past 3 s have no accel time.
    ta, th = np.arange(0, 3.0, 0.025), np.arange(0.0125, 12.0, 0.1)
    n = max(ta.size, th.size)
    a = np.where((ta > 0.5) & (ta < 2.0), 6.0, np.where(ta <= 0.5, 1.0, -0.4)) + 0.01 * np.sin(37 * ta)
    h = 30.0 * np.clip(th - 0.5, 0.0, None) ** 1.5
    rows = []
    for i in range(n):
        acc = f"{ta[i]:.4f},{a[i]:.4f}" if i < ta.size else ","
        alt = f"{th[i]:.4f},{h[i]:.3f}" if i < th.size else ","
        rows.append(f"{acc},{alt}")
    path = tmp_path / "raven.csv"
    path.write_text("Time-Accel,Accel (g),Time (s),Alt (m)\n" + "\n".join(rows) + "\n")
    (tmp_path / "m.toml").write_text('[columns.time]\nname = "Time (s)"\nunit = "s"\n[columns.altitude]\nname = "Alt (m)"\n'
                                     'unit = "m"\n[columns.accel_x]\nname = "Accel (g)"\nunit = "g"\ntime = "Time-Accel"\n')
    r = ingest(path, tmp_path / "m.toml")
    t = r.columns["time"]
    assert t.size == ta.size + th.size and np.all(np.diff(t) > 0)
    got_a = np.isfinite(r.columns["accel_x"])
    np.testing.assert_allclose(t[got_a], ta)
    np.testing.assert_allclose(r.columns["accel_x"][got_a], a * 9.80665, atol=1e-3)
    np.testing.assert_allclose(t[np.isfinite(r.columns["altitude"])], th)
    assert r.metadata["liftoff_time"] == pytest.approx(0.5, abs=0.03)
    assert r.metadata["burnout_time"] == pytest.approx(2.0, abs=0.05)


def test_a_channel_zeroed_to_the_end_after_liftoff_is_cut_there_not_refused(tmp_path):
    # CATS sets its filtered acceleration to exactly 0 once it enters its drogue state.
    t = np.arange(0, 40, 0.01)
    a = np.where((t > 1) & (t < 4), 60.0, -5.0 + 0.1 * t) + 0.01 * np.sin(50 * t)
    a[t >= 20.0] = 0.0
    h = np.where(t > 1, 50 * (t - 1), 0.0)
    r = ingest(*_three_columns(tmp_path, t, h, a, accel_unit="m/s^2"))
    acc = r.columns["accel_x"]
    assert np.isnan(acc[t >= 20.0]).all() and np.isfinite(acc[t < 19.99]).all()
    assert r.channels["accel_x"]["stopped_at"] == pytest.approx(20.0, abs=0.011)
    assert any("reads exactly 0 m/s^2 from t = 20.00 s to the end of the log" in w for w in r.warnings), r.warnings


def test_a_barometer_jump_on_the_pad_does_not_make_a_log_start_in_flight(tmp_path):
    # The ignition's blast at the static port: the altitude jumps 30 m in the first 0.3 s while
    # the accelerometer reads 1 g at rest. The log starts on the pad, and liftoff is found.
    t = np.arange(0, 30, 0.02)
    h = np.where(t > 2, 40.0 * np.clip(t - 2, 0, None) ** 1.5, 0.0)
    h[(t > 0.1) & (t < 0.3)] = 30.0
    a = np.where((t >= 2) & (t < 5), 6.0, np.where(t < 2, 1.0, -0.5)) + 0.002 * np.sin(37 * t)
    r = ingest(*_three_columns(tmp_path, t, h, a))
    assert r.metadata["liftoff_time"] == pytest.approx(2.0, abs=0.05)
    assert any("taken as a barometer transient on the pad" in w for w in r.warnings), r.warnings


def test_a_warm_days_barometer_height_is_read_as_geometric_height(tmp_path):
    # A logger's altitude is the standard atmosphere's height for the pressure; with the day's
    # temperature in the vehicle file ingest turns it into the height above the pad, and says so.
    from ..conftest import vehicle_from_text

    t = np.arange(0, 30, 0.02)
    h = np.where(t > 2, 40.0 * np.clip(t - 2, 0, None) ** 1.5, 0.0)
    a = np.where((t >= 2) & (t < 5), 6.0, np.where(t < 2, 1.0, -0.5)) + 0.002 * np.sin(37 * t)
    base = 'name = "v"\nmass = 10.0\nreference_area = 0.01\nreference_length = 1.0\ninertia = 1.0\nsite_altitude = 1400.0\n'
    standard = ingest(*_three_columns(tmp_path, t, h, a), vehicle=vehicle_from_text(base))
    warm = ingest(*_three_columns(tmp_path, t, h, a), vehicle=vehicle_from_text(base + "site_temperature = 300.0\n"))
    assert np.allclose(standard.columns["altitude"], h, rtol=0, atol=1e-5)  # as logged (5 decimals)
    dtemp = 300.0 - float(atmosphere.isa(1400.0)[0])
    assert np.array_equal(warm.columns["altitude"], atmosphere.geometric_height(standard.columns["altitude"], 1400.0, dtemp))
    ratio = warm.metadata["apogee"] / standard.metadata["apogee"]
    assert 1.075 < ratio < 1.085  # about (T + dT) / T over the 5 km climb: 21 K on 262 K at its middle
    assert warm.metadata["atmosphere"]["temperature_offset"] == pytest.approx(dtemp)
    assert standard.metadata["atmosphere"] == {"site_temperature": None, "temperature_offset": 0.0,
                                               "altitude": "the barometer's standard-atmosphere height, taken as the height "
                                                           "(no site_temperature)"}


def test_a_noisy_accelerometer_at_rest_before_the_boost_keeps_the_log_on_the_pad(tmp_path):
    # A TeleMega's: the log begins 0.2 s before the boost, its high-g accelerometer reads 1 g
    # at rest with 0.14 g of noise, and the ignition's blast dips the barometer 21 m. The first
    # 0.5 s hold the boost, so only the readings before it can say the vehicle was at rest.
    rng = np.random.default_rng(3)
    t = np.arange(0, 30, 0.01)
    boost = t >= 0.2
    h = np.where(boost, 30.0 * (t - 0.2) ** 2, 0.0) + rng.normal(0, 0.5, t.size)
    h[(t > 0.2) & (t < 0.24)] = -21.0
    a = np.where(boost & (t < 3.2), 9.0, np.where(boost, -0.5, 1.0)) + rng.normal(0, 0.14, t.size)
    r = ingest(*_three_columns(tmp_path, t, np.minimum(h, 5000.0), a))
    assert r.metadata["liftoff_time"] is not None and r.metadata["liftoff_time"] < 0.4, r.warnings
    assert any("at rest before its boost: taken as a barometer transient on the pad" in w for w in r.warnings), r.warnings
