"""A few hundred cases of benchmarks/fuzz_ingest.py: mutated logs, maps and vehicle files through
`rocketid ingest`. Each must end in exit 0, or exit 2 with one line that names the problem and no
output left behind; nothing else (a traceback, another status, a changed input) is allowed."""

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "fuzz_ingest.py"


@pytest.mark.parametrize("seed", [11, 12])
def test_mutated_inputs_never_crash_ingest(seed):
    spec = importlib.util.spec_from_file_location("fuzz_ingest", _PATH)
    fuzz = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fuzz)
    out = fuzz.fuzz(150, seed)
    counts, defects = out["counts"], out["defects"]
    assert counts["ok"] + counts["refused"] + counts["defect"] == 150
    assert counts["ok"] > 0 and counts["refused"] > 0, counts  # both outcomes are exercised
    assert not defects, f"{len(defects)} defects, the first: case {defects[0][0]} ({defects[0][1]}): {defects[0][2]}"
