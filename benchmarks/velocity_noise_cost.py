"""What the velocity-noise search costs identify, in one process.

    python benchmarks/velocity_noise_cost.py

The default flight simulated at 10, 20, 50 and 100 Hz; `identify()` with the defaults (the
search's two more final passes) against `identify()` with `[process] velocity = 0.1` given (no
search), alternating, best of three each after a warm-up call.
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from adaptive_noise_cost import best_of  # noqa: E402
from velocity_noise import still_air_tuning  # noqa: E402

from rocketid_cli.stages import identify, simulate  # noqa: E402
from rocketid_cli.vehicle import default_vehicle  # noqa: E402


def main():
    with tempfile.TemporaryDirectory() as d:
        still = still_air_tuning(Path(d))
        print("| rate | window steps | with the search, s | without, s | ratio |")
        print("|---|---:|---:|---:|---:|")
        for rate in (10.0, 20.0, 50.0, 100.0):
            path = Path(d) / f"f{rate:g}.parquet"
            simulate.run(path, default_vehicle(), [], seed=3, rate_hz=rate)
            steps = identify.identify(path)[0].metadata["window"]["steps"]
            identify.identify(path, tuning_path=still)
            a = b = float("inf")
            for _ in range(3):
                a = min(a, best_of(1, lambda: identify.identify(path)))
                b = min(b, best_of(1, lambda: identify.identify(path, tuning_path=still)))
            print(f"| {rate:g} Hz | {steps} | {a:.3f} | {b:.3f} | {a / b:.2f} |", flush=True)


if __name__ == "__main__":
    main()
