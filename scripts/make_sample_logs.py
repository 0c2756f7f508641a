"""Write the sample logs in sample_logs/: simulated flights exported as a vendor-style CSV.

Each case is a folder with ``flight.csv`` (the log as a flight computer would write it:
``#`` header lines, quoted column names with units, milliseconds, feet, g, degrees, four
fin columns), ``map.toml`` (its column map), ``vehicle.toml`` and ``aero.csv`` (the
vehicle and its *predicted* coefficient table).

    python scripts/make_sample_logs.py
"""

from __future__ import annotations

import shutil
import sys
from importlib import resources
from pathlib import Path

import numpy as np

from rocketid_cli.stages.simulate import simulate
from rocketid_cli.vehicle import default_vehicle

FT = 0.3048
G0 = 9.80665
DEG = np.pi / 180.0
ROLL_TRIM_DEG = 0.3  # a common offset on all four fins: roll trim, which the pitch mixing cancels

CASES = {
    "paper-10hz": {"rate": 10.0, "seed": 1, "excitation": False, "truth_scale": None,
                   "about": "The paper's case: 10 Hz, closed-loop guidance, no excitation (alpha and the elevator move together)."},
    "excited-50hz": {"rate": 50.0, "seed": 2, "excitation": True, "truth_scale": None,
                     "about": "Elevator doublets every 1.5 s of the coast, logged at 50 Hz."},
    "truth-off-20hz": {"rate": 20.0, "seed": 3, "excitation": True, "truth_scale": {"cd": 1.08, "cl": 0.92},
                       "about": "The real rocket differs from its prediction: truth cd x 1.08, cl x 0.92 against aero.csv; 20 Hz, doublets."},
}

MAP = """# Column map for the RocketLogger CSV export (see the README, "Your own log", and docs/contract.md).
[columns.time]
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

[columns.mass]
name = "Mass (lb)"
unit = "lb"
"""

HEADER = ["Time (ms)", "Alt (ft)", "Vel (ft/s)", "Acc X (g)", "Acc Y (g)", "Gyro Pitch (deg/s)", "Pitch (deg)",
          "Fin1 (deg)", "Fin2 (deg)", "Fin3 (deg)", "Fin4 (deg)", "Mass (lb)"]


def vendor_rows(columns: dict) -> list[list[str]]:
    """Return the CSV rows (as text) of the vendor format for telemetry ``columns`` (SI)."""
    de = columns["elevator"] / DEG
    fins = [de + ROLL_TRIM_DEG, de + ROLL_TRIM_DEG, -de + ROLL_TRIM_DEG, -de + ROLL_TRIM_DEG]
    data = [np.round(columns["time"] * 1000.0), columns["altitude"] / FT, columns["velocity"] / FT,
            columns["accel_x"] / G0, columns["accel_y"] / G0, columns["pitch_rate"] / DEG, columns["pitch"] / DEG,
            *fins, columns["mass"] / 0.45359237]
    fmt = ["{:.0f}", "{:.2f}", "{:.2f}", "{:.5f}", "{:.5f}", "{:.4f}", "{:.4f}", "{:.4f}", "{:.4f}", "{:.4f}", "{:.4f}", "{:.3f}"]
    return [[f.format(v) for f, v in zip(fmt, row)] for row in zip(*data)]


def write_vendor_csv(columns: dict, path: Path, rate_hz: float, note: str = "") -> None:
    """Write ``columns`` as the RocketLogger vendor CSV at ``path``."""
    lines = [
        "# RocketLogger 2.3 flight export",
        "# serial 0042",
        f"# sample rate {rate_hz:g} Hz",
        "# units: ms, ft, ft/s, g, deg/s, deg, lb",
    ]
    if note:
        lines.append(f"# {note}")
    lines.append(",".join(f'"{h}"' for h in HEADER))
    lines += [",".join(r) for r in vendor_rows(columns)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(out_dir: Path) -> None:
    data = resources.files("rocketid_cli.data")
    vehicle = default_vehicle()
    for name, case in CASES.items():
        folder = out_dir / name
        folder.mkdir(parents=True, exist_ok=True)
        result = simulate(vehicle, seed=case["seed"], rate_hz=case["rate"], truth_scale=case["truth_scale"],
                          excitation=case["excitation"])
        write_vendor_csv(result.columns, folder / "flight.csv", case["rate"], case["about"])
        (folder / "map.toml").write_text(MAP, encoding="utf-8")
        toml = (data / "default_vehicle.toml").read_text(encoding="utf-8").replace('aero_table = "default_aero.csv"', 'aero_table = "aero.csv"')
        toml = toml.replace('name = "default"', f'name = "{name}"')
        (folder / "vehicle.toml").write_text(toml, encoding="utf-8")
        with resources.as_file(data / "default_aero.csv") as src:
            shutil.copyfile(src, folder / "aero.csv")
        print(f"wrote {folder}: {len(result.columns['time'])} rows at {case['rate']:g} Hz")
    readme = ["# Sample logs", "", "Simulated flights exported as a flight computer would write them, made by",
              "`python scripts/make_sample_logs.py`. Each folder holds `flight.csv`, its column map `map.toml`,",
              "and the vehicle (`vehicle.toml`, with its predicted table `aero.csv`).", "",
              "    rocketid ingest sample_logs/paper-10hz/flight.csv --map sample_logs/paper-10hz/map.toml \\",
              "        --vehicle sample_logs/paper-10hz/vehicle.toml -o telemetry.parquet", ""]
    for name, case in CASES.items():
        readme.append(f"- `{name}/`: {case['about']} Seed {case['seed']}.")
    (out_dir / "README.md").write_text("\n".join(readme) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "rocketid_cli" / "sample_logs")
