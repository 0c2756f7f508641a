"""What compiling the numeric kernels costs, and what LLVM's optimisation level buys.

    python benchmarks/compile_cost.py [--levels 3 2 1]

For each optimisation level, in fresh processes with an empty cache folder of their own:
`rocketid identify` on a simulated 10 Hz flight with nothing compiled (a user's first run
without `rocketid warm`, which compiles the filter loop's kernels in a second process), the
stage alone in one process into another empty folder (the same compile on one core), then `rocketid warm` into another empty folder (every kernel
compiled, plus the warm-up's own short runs), the same command again with the cache filled,
and `identify` on a simulated 100 Hz flight (the best of three calls in one process, after a
first call). Paired in one script, so the levels are compared under the same load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# identify's stage alone in one process: what a first `rocketid identify` took before it
# started a second process for the filter loop's kernels.
ALONE = "import sys; from rocketid_cli.stages import identify; identify.run(sys.argv[1], sys.argv[2])"

TIMING = """
import time
from rocketid_cli.stages import identify
identify.identify({path!r})
best = min((lambda t: (identify.identify({path!r}), time.perf_counter() - t)[1])(time.perf_counter()) for _ in range(3))
print(best)
"""


def _timed(cmd, env) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[3, 2, 1])
    args = ap.parse_args()
    cli = [sys.executable, "-m", "rocketid_cli"]
    with tempfile.TemporaryDirectory() as d:
        flight = Path(d) / "f100.parquet"
        subprocess.run(cli + ["simulate", "--seed", "3", "--rate", "100", "-o", str(flight), "-q"], check=True)
        flight10 = Path(d) / "f10.parquet"
        subprocess.run(cli + ["simulate", "--seed", "3", "-o", str(flight10), "-q"], check=True)
        print(f"{'NUMBA_OPT':>9}  {'identify, empty cache':>21}  {'one process':>11}  {'warm, empty cache':>17}  "
              f"{'warm, filled':>12}  {'identify 100 Hz (best of 3)':>27}")
        for level in args.levels:
            first = {**os.environ, "NUMBA_OPT": str(level), "ROCKETID_CACHE_DIR": str(Path(d) / f"first{level}")}
            cold_identify = _timed(cli + ["identify", str(flight10), "-o", str(Path(d) / "id.parquet"), "-q"], first)
            alone = {**first, "ROCKETID_CACHE_DIR": str(Path(d) / f"alone{level}")}
            cold_alone = _timed([sys.executable, "-c", ALONE, str(flight10), str(Path(d) / "id-alone.parquet")], alone)
            env = {**os.environ, "NUMBA_OPT": str(level), "ROCKETID_CACHE_DIR": str(Path(d) / f"cache{level}")}
            cold = _timed(cli + ["warm", "-q"], env)
            filled = _timed(cli + ["warm", "-q"], env)
            run = subprocess.run([sys.executable, "-c", TIMING.format(path=str(flight))], env=env, check=True,
                                 capture_output=True, text=True)
            print(f"{level:>9}  {cold_identify:>19.1f} s  {cold_alone:>9.1f} s  {cold:>15.1f} s  {filled:>10.1f} s  "
                  f"{float(run.stdout.split()[-1]):>25.2f} s")


if __name__ == "__main__":
    main()
