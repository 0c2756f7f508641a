"""The real logs through `rocketid run`, as a Markdown table.

    python benchmarks/real_logs.py [--causal]

Runs each log in ../shared/flight_logs (where present) with tests/real's map and vehicle and
default settings (with `--causal`, online identification), and prints the median drag
coefficient over the loaded coast with its ratio to the team's curve, or the exit status and
the tool's last line. The benchmarks comparing settings print the same rows, a cell per
variant of `run`'s arguments (`print_rows`)."""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def print_rows(variants) -> None:
    """Print a Markdown row per real log, a cell per variant (a tuple of `run`'s extra arguments)."""
    from testbed.realcases import CASES, LOGS, loaded_drag, run_case

    if not LOGS.is_dir():
        print(f"({LOGS} is not here: the real logs are skipped)")
        return
    for name in CASES:
        cells = []
        for extra in variants:
            with tempfile.TemporaryDirectory() as d:
                out = Path(d) / "out"
                done = run_case(name, out, tuple(extra))
                if done.returncode:
                    last = (done.stderr.strip().splitlines() or [""])[-1]
                    last = re.sub(r"^rocketid: \S+\.parquet: ", "", last)  # the temporary file's name says nothing
                    cells.append(f"exit {done.returncode}: {last[:160]}")
                    continue
                cd, team, _ = loaded_drag(out, name)
                cells.append(f"{cd:.3f}" + (f" ({cd / team:.2f})" if team else ""))
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--causal", action="store_true", help="identify online (run --causal)")
    args = ap.parse_args()
    variant = ("--causal",) if args.causal else ()
    print("| log | loaded-coast cd (ratio to the team's curve), or the exit and last line |")
    print("|---|---|")
    print_rows([variant])


if __name__ == "__main__":
    main()
