"""Forty flights of the random family, every class, through the command line, on the ledger.

The flights come from `tests/flightgen.draw` at fixed seeds (the class is the seed's first
draw; the seeds below are the first of each class from 1000 on). Each runs as a user runs
it, with default settings (`testbed/family.py`: ingest on the vendor log with its map and
vehicle file, identify, reconstruct), and is held on the ledger (`tests/ledger.py`):

- its exit code (0 or 1: a refusal that starts to pass, or a pass that starts to refuse, is
  a change the ledger must be told of);
- on exit 0, its drag median and p95 error, the Cd(Mach) curve's error, the lift's RMS
  error where it has one, and the re-flown apogee's error, against the class's targets
  (testbed/family.py);
- the counts over the forty: right, wrong (the issue's target: none), and refused.

`benchmarks/accuracy_family.py` runs the same on any number of flights, with the textbook
baseline beside it; docs/accuracy.md holds its table for 100.
"""

from __future__ import annotations

import concurrent.futures
from collections import Counter

import pytest

from tests import ledger

from testbed import family, flightgen

SEEDS = {
    "subsonic": [1002, 1008, 1016, 1018, 1019, 1020, 1024, 1026, 1027, 1028],
    "transonic": [1001, 1003, 1007, 1021, 1025, 1033],
    "supersonic": [1000, 1006, 1012, 1013, 1014, 1017],
    "two-stage": [1015, 1088, 1094, 1095, 1107],
    "altitude-only": [1004, 1005, 1009, 1010, 1011, 1023, 1029, 1035],
    "guided": [1036, 1048, 1049, 1065, 1066],
}
ALL = [s for seeds in SEEDS.values() for s in seeds]
TARGETS = {"cl_rms": 6.0, "apogee": 1.0}  # the lift's RMS error (% of its RMS) and the re-flown apogee (%)
HOW = "tests/acceptance/test_family.py: the family flight through ingest, identify and reconstruct with default settings"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    def one(seed):
        flight = flightgen.draw(seed)
        run = family.run_rocketid(flight, tmp_path_factory.mktemp(f"family-{seed}"))
        return seed, flight, family.score_rocketid(flight, run)

    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:  # each run is its own processes
        return {seed: (flight, res) for seed, flight, res in pool.map(one, ALL)}


def test_the_seeds_are_of_their_class():
    for cls, seeds in SEEDS.items():
        for seed in seeds:
            assert flightgen.design(seed)[1] == cls, seed


@pytest.mark.parametrize("seed", ALL)
def test_a_family_flight_holds_its_ledger(results, seed):
    flight, res = results[seed]
    key = f"family/seed-{seed}"
    assert res["outcome"] != "crashed", f"seed {seed}: exit {res['exit']} at {res['stage']}: {res['message']}"
    ledger.check(f"{key}/exit", float(res["exit"]), 0.0, unit="count", how=HOW)
    if res["exit"] != 0:
        return
    ledger.check(f"{key}/wrong", float(res["outcome"] == "wrong"), 0.0, unit="count", how=HOW)
    target = family.TARGET[flight.cls]
    for figure in ("cd_median", "cd_p95", "curve"):
        assert res[figure] is not None, (seed, figure)
        ledger.check(f"{key}/{figure}", res[figure], target if figure != "cd_p95" else 2 * target, how=HOW)
    if res["cl_rms"] is not None:
        ledger.check(f"{key}/cl_rms", res["cl_rms"], TARGETS["cl_rms"], how=HOW)
    if res["apogee"] is not None:
        ledger.check(f"{key}/apogee", abs(res["apogee"]), TARGETS["apogee"], how=HOW)


def test_the_family_counts_hold_their_ledger(results):
    counts = Counter(res["outcome"] for _, res in results.values())
    n = len(results)
    ledger.check("family/40/right", float(counts["right"]), float(n), sense="min", unit="count", how=HOW)
    ledger.check("family/40/wrong", float(counts["wrong"]), 0.0, unit="count", how=HOW)
    refused = counts["refused-rightly"] + counts["refused-wrongly"]
    ledger.check("family/40/refused", float(refused), 0.05 * n, unit="count", how=HOW)
    ledger.check("family/40/refused-wrongly", float(counts["refused-wrongly"]), 0.0, unit="count", how=HOW)
    assert counts["crashed"] == 0, counts


def test_no_window_starts_in_a_burn_or_spans_a_staging(results):
    for seed, (flight, res) in results.items():
        if res["exit"] == 0:
            assert not res["window_in_burn"], (seed, res["window"], flight.facts["burns"])


def test_every_refusal_names_a_channel_or_a_time(results):
    # a refusal a user can act on says which channel or when
    import re

    names = ("accel_x", "accel_y", "pitch_rate", "altitude", "barometer", "accelerometer", "cl_alpha", "cm_alpha", "cm_q",
             "cd_alpha2", "drag")
    for seed, (_, res) in results.items():
        if res["exit"] == 1:
            text = " ".join(res["message"])
            assert any(n in text for n in names), (seed, text)  # which channel or coefficient
            assert re.search(r"\d+(\.\d+)? s\b", text), (seed, text)  # and when
