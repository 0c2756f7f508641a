"""numba, set up once for the numeric core.

``kernel(fn)`` compiles ``fn`` to machine code on its first call with a given set of
argument types, and caches the result on disk, so later runs load it instead of
compiling again. ``error_model="numpy"`` keeps numpy's arithmetic: a division by zero
gives inf or nan rather than raising, exactly as the same function does uncompiled.

The plain Python function stays available as ``kernel.py_func``; the physics modules
keep their array API as the plain function (numpy broadcasting over any shape) and give
the compiled kernels the same source, so there is one formula, never a twin.

The cache lives in ``$NUMBA_CACHE_DIR`` (default ``~/.cache/rocketid/numba``), in a folder
named by a digest of this package's core sources. numba checks only a function's own
file before reusing its machine code, and a kernel carries the code of the kernels it
calls, which may live in other files; with the digest, any change to the core compiles
afresh instead of running stale code.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def _cache_dir() -> str:
    digest = hashlib.sha256()
    for source in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rocketid" / "numba"
    return str(Path(base) / digest.hexdigest()[:16])


numba.config.CACHE_DIR = _cache_dir()


def kernel(fn):
    """Return ``fn`` compiled by numba (cached, numpy's error model, no Python objects)."""
    return numba.njit(cache=True, error_model="numpy")(fn)
