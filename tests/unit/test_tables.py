import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from rocketid_cli import __version__
from rocketid_cli.errors import SchemaError, InputError
from rocketid_cli.tables import input_record, load_schema, read_table, write_table


def _cols(n=5):
    t = np.arange(n) * 0.1
    return {"time": t, "altitude": 10 * t, "accel_x": -np.ones(n)}


def test_round_trip_keeps_values_units_and_metadata(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("x")
    path = tmp_path / "t.parquet"
    write_table(path, _cols(), "telemetry", "test", {"seed": 1}, [input_record(src)], {"liftoff_time": 0.3})
    frame, meta = read_table(path, "telemetry")
    np.testing.assert_array_equal(frame["altitude"].to_numpy(), _cols()["altitude"])
    assert meta["schema"] == "telemetry/1"
    assert meta["created_by"] == f"rocketid {__version__}"
    assert meta["settings"] == {"seed": 1} and meta["liftoff_time"] == 0.3
    assert meta["inputs"] == [{"path": str(src), "sha256": "2d711642b726b04401627ca9fbac32f5c8530fb1903cc4db02258717921a4881"}]
    schema = pq.read_schema(path)
    assert schema.field("accel_x").metadata[b"unit"] == b"m/s^2"


def test_schema_declares_every_contract_column():
    s = load_schema("telemetry")
    for name in ("time", "altitude", "accel_x", "velocity", "accel_y", "pitch_rate", "pitch", "alpha", "elevator", "mass",
                 "true_altitude", "true_velocity", "true_pitch", "true_alpha", "true_pitch_rate", "true_elevator",
                 "true_cl", "true_cd", "true_cm", "true_mach", "true_thrust"):
        assert s.column(name) is not None, name
    # An altimeter-only log has nothing but these two (docs/contract.md departs from the shared contract here).
    assert [c for c in s.columns.values() if c.required] == [s.columns["time"], s.columns["altitude"]]


def _write_raw(path, meta):
    table = pa.table({"time": [0.0, 1.0], "altitude": [0.0, 1.0], "accel_x": [0.0, 0.0]})
    table = table.replace_schema_metadata(None if meta is None else {b"rocketid": json.dumps(meta)})
    pq.write_table(table, path)


@pytest.mark.parametrize(
    "meta,message",
    [
        ({"schema": "identification/1"}, "this is an identification table (identification/1); expected a telemetry table (telemetry/1)"),
        ({"schema": "telemetry/2"}, "schema telemetry/2 is newer than this rocketid reads (telemetry/1); upgrade rocketid"),
        ({"schema": "telemetry/0"}, "schema telemetry/0 is older than this rocketid reads (telemetry/1); recreate the file"),
        ({"schema": 7}, "metadata 'schema' is 7; expected 'telemetry/1'"),
        (None, "no 'rocketid' metadata; expected a table written by rocketid"),
    ],
)
def test_another_schema_or_a_newer_major_version_is_refused(tmp_path, meta, message):
    path = tmp_path / "x.parquet"
    _write_raw(path, meta)
    with pytest.raises(SchemaError) as info:
        read_table(path, "telemetry")
    assert str(info.value) == f"{path}: {message}"


def test_a_minor_version_is_read(tmp_path):
    path = tmp_path / "x.parquet"
    _write_raw(path, {"schema": "telemetry/1.3"})
    frame, _ = read_table(path, "telemetry")
    assert len(frame) == 2


def test_not_parquet_and_missing_files_are_named(tmp_path):
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(InputError, match="bad.parquet: not a Parquet file"):
        read_table(bad, "telemetry")
    with pytest.raises(InputError, match="none.parquet: file not found"):
        read_table(tmp_path / "none.parquet", "telemetry")


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda c: c.update(wind=c["time"]), "column 'wind': column not in schema telemetry/1"),
        (lambda c: c.pop("altitude"), "column 'altitude': required column missing"),
        (lambda c: c.update(time=np.array([0, 0.1, 0.1, 0.3, 0.4])), "row 2, column 'time': time must be strictly increasing"),
        (lambda c: c.update(time=np.array([0, 0.1, np.nan, 0.3, 0.4])), "row 2, column 'time': time must be finite"),
    ],
)
def test_invalid_tables_are_not_written(tmp_path, edit, message):
    cols = _cols()
    edit(cols)
    path = tmp_path / "t.parquet"
    with pytest.raises(SchemaError, match=message):
        write_table(path, cols, "telemetry", "test", {}, [])
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    path = tmp_path / "t.parquet"

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(pq, "write_table", boom)
    with pytest.raises(OSError):
        write_table(path, _cols(), "telemetry", "test", {}, [])
    assert list(tmp_path.iterdir()) == []


def test_writing_replaces_an_existing_file_atomically(tmp_path):
    path = tmp_path / "t.parquet"
    write_table(path, _cols(3), "telemetry", "test", {}, [])
    write_table(path, _cols(7), "telemetry", "test", {}, [])
    assert len(read_table(path, "telemetry")[0]) == 7
    assert [p.name for p in tmp_path.iterdir()] == ["t.parquet"]


def test_read_columns_matches_read_table_with_nulls_and_chunks(tmp_path):
    # identify reads without pandas, from Arrow's buffers: nulls become NaN, as pandas makes them,
    # and a table written in several row groups reads the same.
    from rocketid_cli.tables import read_columns
    path = tmp_path / "t.parquet"
    write_table(path, _cols(7), "telemetry", "test", {}, [])
    table = pq.read_table(path)
    alt = pa.array([0.0, None, 2.0, 3.0, None, 5.0, 6.0])
    table = table.set_column(table.schema.get_field_index("altitude"), table.schema.field("altitude"), alt)
    pq.write_table(table, path, row_group_size=3)
    cols, meta = read_columns(path, "telemetry")
    frame, _ = read_table(path, "telemetry")
    assert meta["schema"] == "telemetry/1"
    for c in frame.columns:
        np.testing.assert_array_equal(cols[c], frame[c].to_numpy(dtype=float))
    assert np.isnan(cols["altitude"][[1, 4]]).all()


def test_identify_reads_and_writes_without_pandas(tmp_path):
    import subprocess
    import sys
    path, out = tmp_path / "t.parquet", tmp_path / "o.parquet"
    write_table(path, _cols(7), "telemetry", "test", {}, [])
    code = ("import sys\nfrom rocketid_cli.tables import read_columns, write_table\n"
            f"cols, _ = read_columns({str(path)!r}, 'telemetry')\n"
            f"write_table({str(out)!r}, cols, 'telemetry', 'test', {{}}, [])\n"
            "assert 'pandas' not in sys.modules, 'pandas was imported'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
