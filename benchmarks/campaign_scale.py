"""Time ``rocketid campaign``: the speed-up from 1 to 2 workers, and a 1000-run campaign.

    python benchmarks/campaign_scale.py [--runs 1000] [--small 40] [--spec FILE]

Runs the campaign file (default ``benchmarks/campaigns/rate_excitation.toml``) cut to
``--small`` runs (0: skip this part) on a local cluster with 1 and then 2 worker processes, and then with all
its ``--runs`` runs on one worker per core (into ``--out`` if given), each into a fresh
folder, as new processes.
Prints the wall times, the speed-up and the time per case.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPEC = Path(__file__).parent / "campaigns" / "rate_excitation.toml"


def _campaign(spec_text, folder, runs, workers, out=None):
    spec = Path(folder) / f"spec-{runs}-{workers}.toml"
    spec.write_text(re.sub(r"(?m)^runs = \d+", f"runs = {runs}", spec_text))
    out = out or Path(folder) / f"out-{runs}-{workers}"
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "rocketid_cli", "campaign", str(spec), "--out", str(out), "--workers",
                           str(workers)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode:
        raise SystemExit(done.stderr)
    return wall, done.stdout.strip().splitlines()[-1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--small", type=int, default=40)
    ap.add_argument("--spec", type=Path, default=SPEC)
    ap.add_argument("--out", type=Path, help="keep the big campaign's folder here (default: a temporary one)")
    args = ap.parse_args()
    text = args.spec.read_text()
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as d:
        if args.small:
            one, _ = _campaign(text, d, args.small, 1)
            two, _ = _campaign(text, d, args.small, 2)
            print(f"{args.small} runs: 1 worker {one:.1f} s, 2 workers {two:.1f} s, speed-up {one / two:.2f}x")
        if args.runs:
            wall, said = _campaign(text, d, args.runs, cores, args.out)
            print(f"{args.runs} runs on {cores} workers: {wall:.0f} s ({wall / 60:.1f} min), {wall / args.runs:.2f} s a case")
            print(f"  {said}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
