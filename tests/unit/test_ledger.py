"""The ledger's semantics (tests/ledger.py), on a ledger file of the test's own."""

import json

import pytest

from tests import ledger
from tests.ledger import Ledger, LedgerError


def _ledger(tmp_path, **entries):
    path = tmp_path / "ledger.json"
    path.write_text(ledger.dumps(entries))
    return Ledger(path)


def _entry(value, target, sense="max", unit="%"):
    return {"value": value, "target": target, "sense": sense, "unit": unit, "how": "a test"}


@pytest.fixture(autouse=True)
def _read_only(monkeypatch):
    monkeypatch.delenv(ledger.ENV, raising=False)


def test_a_missed_figure_within_the_tolerance_passes(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(5.0, 2.0)})
    # the tolerance is 10 % of 5.0 plus 0.05 percentage points: 0.55 either way
    for measured in (5.0, 5.5, 4.5, 5.54, 4.46):
        book.check("f/a", measured, 2.0)


def test_a_worse_figure_fails(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(5.0, 2.0)})
    with pytest.raises(LedgerError, match="worse than the ledger: measured 5.56 % against 5"):
        book.check("f/a", 5.56, 2.0)


def test_a_missed_figure_better_beyond_the_tolerance_fails(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(5.0, 2.0)})
    with pytest.raises(LedgerError, match="improved from 5 to 4.4, beyond the tolerance 0.55; update the ledger"):
        book.check("f/a", 4.4, 2.0)


def test_a_missed_target_newly_met_fails(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(2.1, 2.0)})
    # within the tolerance of the ledger's value, but across the target
    with pytest.raises(LedgerError, match="the target is met: measured 1.95 %.*update the ledger"):
        book.check("f/a", 1.95, 2.0)


def test_a_met_target_that_stays_met_passes_and_may_improve(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(1.5, 2.0)})
    book.check("f/a", 1.6, 2.0)
    book.check("f/a", 0.3, 2.0)  # an improvement of a met figure passes


def test_a_met_figure_worse_within_its_target_fails(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(1.0, 2.0)})
    with pytest.raises(LedgerError, match="worse than the ledger"):
        book.check("f/a", 1.2, 2.0)


def test_a_met_target_now_missed_fails(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(1.95, 2.0)})
    with pytest.raises(LedgerError, match="the target is missed: measured 2.05 %"):
        book.check("f/a", 2.05, 2.0)


def test_higher_is_better_for_min(tmp_path):
    book = _ledger(tmp_path, **{"f/n": _entry(0, 2, "min", "count")})
    book.check("f/n", 0, 2, sense="min", unit="count")
    with pytest.raises(LedgerError, match="improved from 0 to 1"):
        book.check("f/n", 1, 2, sense="min", unit="count")
    with pytest.raises(LedgerError, match="the target is met"):
        book.check("f/n", 2, 2, sense="min", unit="count")
    book = _ledger(tmp_path, **{"f/r": _entry(0.9, 0.5, "min", "ratio")})
    with pytest.raises(LedgerError, match="worse"):
        book.check("f/r", 0.79, 0.5, sense="min", unit="ratio")  # 0.9 - 0.09 - 0.01 = 0.80 is the limit
    book.check("f/r", 0.8, 0.5, sense="min", unit="ratio")


def test_a_band_is_held_by_the_distance_from_its_centre(tmp_path):
    band = (0.8, 1.2)
    book = _ledger(tmp_path, **{"r/a": _entry(0.5, [0.8, 1.2], "band", "ratio")})
    # distance 0.5; the tolerance 0.05 + 0.01
    book.check("r/a", 0.45, band, sense="band", unit="ratio")
    with pytest.raises(LedgerError, match="worse"):
        book.check("r/a", 0.43, band, sense="band", unit="ratio")
    with pytest.raises(LedgerError, match="improved from 0.5 to 0.6"):
        book.check("r/a", 0.6, band, sense="band", unit="ratio")
    with pytest.raises(LedgerError, match="worse"):
        book.check("r/a", 1.5, band, sense="band", unit="ratio")  # as far off, on the other side
    book = _ledger(tmp_path, **{"r/b": _entry(0.79, [0.8, 1.2], "band", "ratio")})
    with pytest.raises(LedgerError, match="the target is met"):
        book.check("r/b", 0.805, band, sense="band", unit="ratio")
    book = _ledger(tmp_path, **{"r/c": _entry(0.95, [0.8, 1.2], "band", "ratio")})
    book.check("r/c", 0.99, band, sense="band", unit="ratio")
    with pytest.raises(LedgerError, match="the target is missed"):
        book.check("r/c", 1.25, band, sense="band", unit="ratio")


def test_a_missing_key_fails_with_the_value_to_add(tmp_path):
    book = _ledger(tmp_path)
    with pytest.raises(LedgerError, match=r'(?s)f/new is not in the ledger .*measured 3.142 %.*"value": 3.142'):
        book.check("f/new", 3.14159, 2.0)


def test_a_changed_target_fails(tmp_path):
    book = _ledger(tmp_path, **{"f/a": _entry(5.0, 2.0)})
    with pytest.raises(LedgerError, match="the test's target is 3.0 and the ledger's 2.0"):
        book.check("f/a", 5.0, 3.0)


def test_update_mode_writes_what_would_fail_and_keeps_the_file_sorted(tmp_path, monkeypatch):
    book = _ledger(tmp_path, **{"z/kept": _entry(1.0, 2.0), "f/a": _entry(5.0, 2.0)})
    monkeypatch.setenv(ledger.ENV, "update")
    book.check("f/a", 4.0, 2.0, how="the new how")  # improved beyond the tolerance
    book.check("m/new", 0.123456, 1.0, unit="ratio", how="added")
    book.check("z/kept", 1.01, 2.0)  # within the tolerance: left as it is
    text = book.path.read_text()
    entries = json.loads(text)
    assert list(entries) == ["f/a", "m/new", "z/kept"]
    assert entries["f/a"] == {"value": 4.0, "target": 2.0, "sense": "max", "unit": "%", "how": "the new how"}
    assert entries["m/new"] == {"value": 0.1235, "target": 1.0, "sense": "max", "unit": "ratio", "how": "added"}
    assert entries["z/kept"]["value"] == 1.0
    assert text == ledger.dumps(entries) and text.count("\n") == 5  # one entry a line
    # read back, the ledger now holds the new values
    monkeypatch.delenv(ledger.ENV)
    fresh = Ledger(book.path)
    fresh.check("f/a", 4.0, 2.0)
    fresh.check("m/new", 0.1235, 1.0, unit="ratio")


def test_record_mode_writes_every_value(tmp_path, monkeypatch):
    book = _ledger(tmp_path, **{"f/a": _entry(5.0, 2.0)})
    monkeypatch.setenv(ledger.ENV, "record")
    book.check("f/a", 5.01, 2.0)
    assert json.loads(book.path.read_text())["f/a"]["value"] == 5.01
    assert json.loads(book.path.read_text())["f/a"]["how"] == "a test"  # kept where the test gives none


def test_the_repositorys_ledger_is_sorted_and_well_formed():
    text = ledger.LEDGER_PATH.read_text(encoding="utf-8")
    entries = json.loads(text)
    assert text == ledger.dumps(entries), "tests/ledger.json is not as ledger.dumps writes it (sorted, one entry a line)"
    for key, e in entries.items():
        assert set(e) == set(ledger.FIELDS), (key, e)
        assert e["sense"] in ledger.SENSES and e["unit"] in ledger.SLACK and e["how"], (key, e)
        assert isinstance(e["target"], list) == (e["sense"] == "band"), (key, e)
