"""What reading the day's air costs identify, paired in one process.

    python benchmarks/day_air_cost.py

The default vehicle flown by ``simulate`` at 50 Hz (seed 3), once in the standard atmosphere
and once with ``site_temperature = 308.15`` (20 K warmer than standard at sea level); each
telemetry file identified once to warm up, then alternately five times. Prints the best time
of each and their ratio. The offset atmosphere costs the filter two Newton steps (two
logarithms) on every density it takes.
"""

from __future__ import annotations

import tempfile
import time
from importlib import resources
from pathlib import Path

from rocketid_cli.aero_table import parse_aero_table
from rocketid_cli.stages import identify
from rocketid_cli.stages import simulate as sim
from rocketid_cli.vehicle import parse_vehicle


def main():
    base = resources.files("rocketid_cli.data")
    text = (base / "default_vehicle.toml").read_text(encoding="utf-8")
    warm = text.replace("site_altitude = 0.0", "site_altitude = 0.0\nsite_temperature = 308.15", 1)
    assert "site_temperature" in warm
    with tempfile.TemporaryDirectory() as folder:
        paths = {}
        for label, vehicle_text in (("standard atmosphere", text), ("site_temperature 308.15 K", warm)):
            path = Path(folder) / f"{len(paths)}.parquet"
            vehicle = parse_vehicle(vehicle_text, "vehicle.toml", lambda name: parse_aero_table((base / name).read_text(), name))
            sim.run(path, vehicle, [], seed=3, rate_hz=50.0)
            identify.identify(path)
            paths[label] = path
        best = dict.fromkeys(paths, float("inf"))
        for _ in range(5):
            for label, path in paths.items():
                t0 = time.perf_counter()
                identify.identify(path)
                best[label] = min(best[label], time.perf_counter() - t0)
    for label, seconds in best.items():
        print(f"identify, {label:28s} {seconds:.3f} s")
    (a, b) = best.values()
    print(f"ratio {b / a:.2f}")


if __name__ == "__main__":
    main()
