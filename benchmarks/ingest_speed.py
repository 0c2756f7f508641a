"""Time `rocketid ingest` on a 100 Hz, 10-minute log: 60,000 rows x 15 columns.

    python benchmarks/ingest_speed.py

Prints the size of the log, the time of the ingest stage in-process, and the time of the
whole command (interpreter start-up included), each the best of three runs.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROWS, RATE = 60_000, 100.0
NAMES = ["Time (ms)", "Alt (ft)", "Vel (ft/s)", "Acc X (g)", "Acc Y (g)", "Acc Z (g)", "Gyro Pitch (deg/s)",
         "Gyro Yaw (deg/s)", "Gyro Roll (deg/s)", "Pitch (deg)", "Fin1 (deg)", "Fin2 (deg)", "Fin3 (deg)", "Fin4 (deg)", "Temp (C)"]
MAP = """[columns.time]
name = "Time (ms)"
unit = "ms"
[columns.altitude]
name = "Alt (ft)"
unit = "ft"
[columns.velocity]
name = "Vel (ft/s)"
unit = "ft/s"
[columns.accel_x]
name = "Acc X (g)"
unit = "g"
[columns.accel_y]
name = "Acc Y (g)"
unit = "g"
[columns.pitch_rate]
name = "Gyro Pitch (deg/s)"
unit = "deg/s"
[columns.pitch]
name = "Pitch (deg)"
unit = "deg"
[columns.elevator]
names = ["Fin1 (deg)", "Fin2 (deg)", "Fin3 (deg)", "Fin4 (deg)"]
weights = [0.25, 0.25, -0.25, -0.25]
unit = "deg"
"""


def make_log(folder: Path) -> Path:
    rng = np.random.default_rng(0)
    t = np.arange(ROWS) / RATE
    cols = [np.round(t * 1000)]
    alt = np.where(t < 10, 0, np.minimum((t - 10) * 300, 6000 - (t - 30) ** 2 * 0.5))
    cols += [alt / 0.3048 + rng.normal(0, 3, ROWS), 300 + rng.normal(0, 1, ROWS)]
    acc = np.where((t > 10) & (t < 15), 8.0, -0.3) + rng.normal(0, 0.01, ROWS)
    cols += [acc, rng.normal(0, 0.02, ROWS), rng.normal(0, 0.02, ROWS)]
    cols += [rng.normal(0, 0.5, ROWS) for _ in range(3)]
    cols += [60 + rng.normal(0, 0.2, ROWS)] + [rng.normal(0, 1, ROWS) for _ in range(4)] + [20 + rng.normal(0, 0.1, ROWS)]
    path = folder / "long.csv"
    with open(path, "w") as f:
        f.write("# benchmark log\n" + ",".join(f'"{n}"' for n in NAMES) + "\n")
        np.savetxt(f, np.column_stack(cols), delimiter=",", fmt="%.5f")
    (folder / "map.toml").write_text(MAP)
    return path


def best_of(n, fn):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    from rocketid_cli.stages.ingest import run

    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        log = make_log(folder)
        size = log.stat().st_size / 1e6
        stage = best_of(3, lambda: run(log, folder / "t.parquet", folder / "map.toml"))
        cmd = [sys.executable, "-m", "rocketid_cli", "ingest", str(log), "--map", str(folder / "map.toml"), "-o", str(folder / "c.parquet"), "-q"]
        whole = best_of(3, lambda: subprocess.run(cmd, check=True))
        print(f"log: {ROWS} rows x {len(NAMES)} columns at {RATE:g} Hz ({ROWS / RATE / 60:.0f} min), {size:.1f} MB CSV")
        print(f"ingest stage (in-process, best of 3): {stage:.2f} s")
        print(f"rocketid ingest command (with start-up, best of 3): {whole:.2f} s")


if __name__ == "__main__":
    main()
