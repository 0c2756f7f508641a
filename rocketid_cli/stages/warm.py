"""``rocketid warm``: compile every numeric kernel into the cache ahead of the first run.

It runs the bundled sample's chain in a temporary folder: a short simulated flight (the
simulator's kernels), and identify on it with the full model, the drag model and the
altitude alone (the filter's kernels for every model, and the elevator's), then the causal
mode's short made-up stream (:func:`.causal.preload`). Nothing is
written outside the temporary folder, except the cache itself.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..tables import read_table, write_table
from . import causal, identify, simulate
from ..vehicle import default_vehicle

COMMANDS = ("simulate", "identify")  # the commands whose kernels warm compiles (jit.mark_warm)


def warm() -> None:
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
    causal.preload()  # the causal mode's (rocketid live): the same filter, and what it calls from Python
