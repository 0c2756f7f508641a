"""``rocketid warm``: compile every numeric kernel into the cache ahead of the first run.

First the causal mode's short made-up stream (:func:`.causal.preload`: the filter's
kernels) and, at the same time where the cache is a folder, a child process flying a short
simulated flight (the simulator's): two cores at once. Then, in a temporary folder, that
flight and identify on it with the full model, the drag model and the altitude alone (every
model's and the elevator's kernels, most of them loaded from the cache by now). Nothing is
written outside the temporary folder, except the cache itself.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ..core import jit
from ..tables import read_table, write_table
from . import causal, identify, simulate
from ..vehicle import default_vehicle

COMMANDS = ("simulate", "identify")  # the commands whose kernels warm compiles (jit.mark_warm)
_SIMULATOR = "from rocketid_cli.stages import warm; warm.simulator()"


def simulator() -> None:
    """Compile (or load) the simulator's kernels: the short flight that :func:`warm` identifies."""
    with tempfile.TemporaryDirectory(prefix="rocketid-warm-") as d:
        simulate.run(Path(d) / "flight.parquet", default_vehicle(), [], seed=0)


def warm() -> None:
    child = None
    if jit.CACHE_DIR is not None:
        env = {**os.environ, "ROCKETID_CACHE_DIR": str(jit.CACHE_DIR.parent)}
        child = subprocess.Popen([sys.executable, "-c", _SIMULATOR], env=env, stdin=subprocess.DEVNULL,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        causal.preload()  # the causal mode's (rocketid live): the same filter, and what it calls from Python
    finally:
        if child is not None:
            child.wait()
    # Whatever the child did not put in the cache (had it failed), the chain below compiles here.
    with tempfile.TemporaryDirectory(prefix="rocketid-warm-") as d:
        tel = Path(d) / "flight.parquet"
        simulate.run(tel, default_vehicle(), [], seed=0)
        identify.identify(tel)
        frame, meta = read_table(tel, "telemetry")
        for name, keep in (("drag", ["time", "altitude", "accel_x"]), ("altimeter", ["time", "altitude"])):
            path = Path(d) / f"{name}.parquet"
            write_table(path, {c: frame[c].to_numpy() for c in keep}, "telemetry", "warm", {}, [],
                        {k: v for k, v in meta.items() if k in ("vehicle", "liftoff_time", "burnout_time")})
            identify.identify(path)
