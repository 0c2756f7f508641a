"""Print rocketid live's per-step latency and its memory over a one-hour stream, on one core.

    python benchmarks/live_latency.py [--skip-hour]

Latency: the default vehicle's flight simulated at 10, 100 and 1000 Hz, its sensor lines (as
``simulate --stream`` writes them) fed to live's session in this process as fast as it takes
them, each line's latency timed from the moment it is handed over to the moment its NDJSON
line is written (to a null sink). With the lines handed over as fast as they are taken, a step's
latency is its cost, so the stream keeps up wherever the p99 is under the sample interval.
The filter steps only in the coast; the window's first step also makes the plan (the boost
fit), which the max shows.

Memory: a one-hour stream at 100 Hz (half an hour on the pad, the flight, then the descent's
readings to the hour), the process's resident memory printed every ten minutes of stream.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def _lines(columns):
    from rocketid_cli.stages.identify.read import READ

    names = ["time"] + [c for c in READ if c in columns]
    data = np.column_stack([np.asarray(columns[c], dtype=float) for c in names])
    return names, data


def _fmt(row):
    return ",".join("" if not np.isfinite(v) else repr(float(v)) for v in row)


def latency(rate):
    from rocketid_cli.stages import live, simulate
    from rocketid_cli.stages.identify.tuningfile import Tuning
    from rocketid_cli.vehicle import default_vehicle

    sim = simulate.simulate(default_vehicle(), seed=3, rate_hz=rate)
    names, data = _lines(sim.columns)
    text = [_fmt(r) for r in data]
    session = live.Session(default_vehicle(), Tuning(), None, emit=lambda line: None)
    session.feed(",".join(names), time.perf_counter())
    t0 = time.perf_counter()
    for line in text:
        session.feed(line, time.perf_counter())
    wall = time.perf_counter() - t0
    final, _ = session.close()
    lat = final["latency"]
    period_ms = 1e3 / rate
    print(f"| {rate:g} Hz | {lat['steps']} | {lat['p50_ms']:.3f} | {lat['p99_ms']:.3f} | {lat['max_ms']:.1f} | "
          f"{period_ms:g} | {'yes' if lat['p99_ms'] < period_ms else 'no'} | {len(text) / wall:.0f} |", flush=True)


def hour():
    from rocketid_cli.stages import live, simulate
    from rocketid_cli.stages.identify.tuningfile import Tuning
    from rocketid_cli.vehicle import default_vehicle

    rate = 100.0
    sim = simulate.simulate(default_vehicle(), seed=3, rate_hz=rate)
    names, flight = _lines(sim.columns)
    rng = np.random.default_rng(0)
    pad_row, last = flight[0].copy(), flight[-1].copy()
    session = live.Session(default_vehicle(), Tuning(), None, emit=lambda line: None)
    session.feed(",".join(names), time.perf_counter())
    pad_s, total_s = 1800.0, 3600.0
    n_pad = int(pad_s * rate)
    shift = pad_s - flight[0, 0]
    print("| stream time | phase | resident memory, MB |\n|---|---|---|")
    next_mark = 0.0
    t_stream = 0.0
    k = 0
    t0 = time.perf_counter()
    while t_stream < total_s:
        if k < n_pad:
            row = pad_row.copy()
            row[0] = k / rate
            row[1:] += rng.normal(0, 1e-3, row.size - 1)
        elif k - n_pad < flight.shape[0]:
            row = flight[k - n_pad].copy()
            row[0] += shift
        else:
            row = last.copy()
            row[0] = last[0] + shift + (k - n_pad - flight.shape[0] + 1) / rate
        t_stream = row[0]
        session.feed(_fmt(row), time.perf_counter())
        if t_stream >= next_mark:
            print(f"| {t_stream / 60:.0f} min | {session.online.phase} | {_rss_mb():.1f} |", flush=True)
            next_mark += 600.0
        k += 1
    print(f"| {t_stream / 60:.0f} min | {session.online.phase} | {_rss_mb():.1f} |")
    o = session.online
    print(f"({k} lines in {time.perf_counter() - t0:.0f} s; {o.steps} filter steps, window {o.start:.1f} s to {o.end_reason})")


def main(argv):
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    from rocketid_cli.stages.identify.causal import preload

    preload()
    print("| rate | steps | p50 ms | p99 ms | max ms | interval ms | keeps up (p99 under the interval) | lines/s |")
    print("|---|---|---|---|---|---|---|---|")
    for rate in (10.0, 100.0, 1000.0):
        latency(rate)
    if "--skip-hour" not in argv:
        print()
        hour()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
