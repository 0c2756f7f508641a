"""What the adaptive measurement noise costs identify, paired in one process.

    python benchmarks/adaptive_noise_cost.py TELEMETRY.parquet [TELEMETRY.parquet ...]

For each telemetry file (from ``rocketid ingest`` or ``simulate``): one warm-up call of
``identify()``, then the best of three with the default settings and the best of three with
``[filter] adapt_time = 0`` (the paper's constant R). Prints both times and their ratio.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def best_of(n, fn):
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(paths):
    from rocketid_cli.stages import identify

    with tempfile.TemporaryDirectory() as d:
        constant = Path(d) / "constant.toml"
        constant.write_text("[filter]\nadapt_time = 0\n")
        for path in paths:
            identify.identify(path)
            adapt = best_of(3, lambda: identify.identify(path))
            fixed = best_of(3, lambda: identify.identify(path, tuning_path=constant))
            print(f"{path}: adaptive {adapt:.3f} s, constant R {fixed:.3f} s, ratio {adapt / fixed:.2f}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
