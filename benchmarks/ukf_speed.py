"""Time the project's UKF against filterpy's on the same flight, model, tuning and substeps.

    python benchmarks/ukf_speed.py [--steps N]

The 12-state full model (no bias states) with ten 10 ms RK4 substeps per 0.1 s step, on the
default simulated flight at 10 Hz. Prints steps/s for each filter, the ratio, and the
largest relative difference between their estimates.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from rocketid_cli.core import aero, filter as ukf_filter, idmodels
from rocketid_cli.stages import simulate
from rocketid_cli.tables import read_table
from rocketid_cli.vehicle import default_vehicle

CHANNELS = ["accel_x", "accel_y", "altitude", "velocity", "pitch_rate", "pitch"]


def setup(steps):
    v = default_vehicle()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "f.parquet"
        simulate.run(path, v, [], seed=3)
        frame, _ = read_table(path, "telemetry")
    frame = frame[frame["time"] >= 7.0].iloc[:steps]
    t = frame["time"].to_numpy()
    Z = np.column_stack([frame[c].to_numpy() for c in CHANNELS])
    layout = idmodels.Layout("full", aero.FULL, ())
    airframe = idmodels.Airframe(v.reference_area, v.reference_length, v.inertia, v.site_altitude)
    x0 = np.array([frame["altitude"].iloc[0], frame["velocity"].iloc[0], frame["pitch"].iloc[0], 0.0, frame["pitch_rate"].iloc[0],
                   12.0, 7.0, 0.4, 1.8, -1.5, -3.0, -10.0])
    P0 = np.diag(np.array([3, 1, 0.02, 0.03, 0.02, 3.6, 2.2, 0.12, 1.0, 0.5, 1.0, 3.0]) ** 2)
    Q = np.diag(np.array([0.1, 0.1, 0.002, 0.007, 0.05, 0.12, 0.07, 0.008, 0.018, 0.015, 0.03, 0.1]) ** 2)
    R = np.array([0.05, 0.05, 1.0, 0.3, 0.002, 0.002]) ** 2
    return layout, airframe, t, Z, frame["elevator"].to_numpy(), frame["mass"].to_numpy(), x0, P0, Q, R


def ours(layout, airframe, t, Z, de, mass, x0, P0, Q, R):
    settings = ukf_filter.FilterSettings(gate=0.0, divergence_nis=1e12)
    return ukf_filter.run(layout, airframe, t, Z, CHANNELS, de, mass, x0, P0, Q, R, settings).x


def reference(layout, airframe, t, Z, de, mass, x0, P0, Q, R):
    dt = float(t[1] - t[0])
    state = {"k": 0}
    points = MerweScaledSigmaPoints(12, alpha=1.0, beta=2.0, kappa=0.0)
    f = UnscentedKalmanFilter(
        12, len(CHANNELS), dt, points=points,
        fx=lambda x, dt: idmodels.propagate(layout, x[None], dt, 10, de[state["k"] - 1], mass[state["k"] - 1], airframe)[0],
        hx=lambda x: idmodels.measure(layout, x[None], CHANNELS, de[state["k"]], mass[state["k"]], airframe)[0],
    )
    f.x, f.P, f.Q, f.R = x0.copy(), P0.copy(), Q * dt, np.diag(R)
    out = np.empty((t.size, 12))
    for k in range(t.size):
        state["k"] = k
        if k:
            f.predict()
        else:
            f.sigmas_f = points.sigma_points(f.x, f.P)
        f.update(Z[k])
        out[k] = f.x
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    case = setup(args.steps)
    n = case[2].size
    t0 = time.perf_counter()
    x_ours = ours(*case)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    x_ref = reference(*case)
    t_ref = time.perf_counter() - t0
    diff = np.max(np.abs(x_ours - x_ref) / np.maximum(np.abs(x_ref), 1e-3))
    print(f"flight: default simulated flight, 10 Hz, {n} steps, 12 states, 10 RK4 substeps of 10 ms per step")
    print(f"rocketid UKF: {n / t_ours:8.1f} steps/s ({t_ours:.2f} s)")
    print(f"filterpy UKF: {n / t_ref:8.1f} steps/s ({t_ref:.2f} s)")
    print(f"ratio:        {t_ref / t_ours:8.1f} x")
    print(f"largest relative difference between the estimates: {diff:.2e}")


if __name__ == "__main__":
    main()
