"""rocketid live on the real logs: each log's CSV piped through `rocketid live` as it would
arrive from a ground station, with the map and vehicle of tests/real (none for the AltOS
exports, whose header live recognises) and default settings.

Each case asserts the outcome the offline tests hold the log to (test_real_flights.py): exit
0 and the loaded coast's median drag coefficient within ±20 % of the team's curve (or in
Jackpot's band), or the documented refusal. A figure not met is a strict xfail carrying the
value this test measured; docs/accuracy.md ("Causal") sets them beside the offline figures.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.real.test_real_flights import CASES, HERE, LOGS, loaded_drag

pytestmark = pytest.mark.skipif(not LOGS.is_dir(), reason="../shared/flight_logs is not here")

# name: the ratio to the team's curve (or the cd, for Jackpot) this test measured, where it
# misses; the offline figure beside it
MISSED = {
    "camoes": "0.75 (offline 0.70)",
    "genesis": "1.37 (offline 1.22): the log's own kinematics disagree with its stated mass and curve (docs/accuracy.md)",
    "halcyon": "0.47 (offline 0.49): near the offline figure (docs/accuracy.md)",
    "lince": "0.54 (offline 0.59): its altitude is disturbed through most of the coast (docs/accuracy.md)",
}


def _live(name, out):
    log, cmap, vehicle, _ = CASES[name]
    cmd = [sys.executable, "-m", "rocketid_cli", "live", "--vehicle", str(HERE / vehicle), "-o", str(out / "identification.parquet"),
           "--quiet"]
    if cmap:
        cmd += ["--map", str(HERE / cmap)]
    with open(LOGS / log, "rb") as stream:
        return subprocess.run(cmd, stdin=stream, capture_output=True, timeout=600)


def _case(name):
    marks = [pytest.mark.xfail(strict=True, reason=f"measured {MISSED[name]}")] if name in MISSED else []
    return pytest.param(name, marks=marks)


@pytest.mark.parametrize("name", [_case(n) for n in CASES if n not in ("jackpot", "ndrt")])
def test_live_drag_follows_the_teams_curve(tmp_path, name):
    done = _live(name, tmp_path)
    assert done.returncode == 0, done.stderr.decode()
    cd, team, mach = loaded_drag(tmp_path, name)
    assert abs(cd / team - 1) <= 0.20, f"median cd {cd:.3f} against the team's {team:.3f} ({cd / team:.2f})"


def test_live_jackpot_drag_is_in_the_air_brakes_band(tmp_path):
    done = _live("jackpot", tmp_path)
    assert done.returncode == 0, done.stderr.decode()
    cd, _, _ = loaded_drag(tmp_path, "jackpot")
    assert 0.38 <= cd <= 2.5, f"median cd {cd:.3f}"


def test_live_refuses_a_log_with_two_time_bases_in_one_line(tmp_path):
    # NDRT's export writes the accelerometer and the barometer on time columns of their own,
    # side by side: one line is not one reading, so live refuses it (ingest merges them)
    done = _live("ndrt", tmp_path)
    assert done.returncode == 2
    assert b"time base of its own" in done.stderr and done.stderr.count(b"\n") == 1
