"""``rocketid run`` over many simulated flights: wall time, CPU time and the cores it used.

    python benchmarks/run_batch.py [--flights 100] [--jobs N]

Simulates ``--flights`` default flights (seeds 0, 1, ...) in this process, then runs
``rocketid run 'DIR/*.parquet' --out-dir OUT`` as a new process (ingest is skipped for
rocketid telemetry; identify, reconstruct and both reports run for every flight) and
prints its wall time, the CPU time of it and its workers, and their ratio: the number of
cores kept busy on average.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--flights", type=int, default=100)
    ap.add_argument("--jobs", type=int)
    args = ap.parse_args()
    from rocketid_cli.stages import simulate
    from rocketid_cli.vehicle import default_vehicle

    with tempfile.TemporaryDirectory() as d:
        logs = Path(d) / "logs"
        t0 = time.perf_counter()
        for seed in range(args.flights):
            simulate.run(logs / f"flight-{seed:03d}.parquet", default_vehicle(), [], seed=seed)
        sim = time.perf_counter() - t0
        cmd = [sys.executable, "-m", "rocketid_cli", "run", str(logs / "*.parquet"), "--out-dir", str(Path(d) / "out"), "-q"]
        cmd += ["--jobs", str(args.jobs)] if args.jobs else []
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        reports = len(list((Path(d) / "out").glob("*/report.html")))
    print(f"simulated {args.flights} flights in {sim:.1f} s (in-process)")
    print(f"rocketid run over {args.flights} flights (exit {done.returncode}, {reports} reports): wall {wall:.1f} s, "
          f"CPU {cpu:.1f} s, {cpu / wall:.2f} cores busy on average of {os.cpu_count()}; {wall / args.flights:.2f} s a flight")
    if done.returncode:
        print(done.stderr.strip()[-2000:])
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
