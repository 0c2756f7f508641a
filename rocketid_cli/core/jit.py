"""numba, set up once for the numeric core.

``kernel(fn)`` compiles ``fn`` to machine code on its first call with a given set of
argument types, and caches the result on disk (next to the source, or in numba's user
cache when that is not writable), so later runs load it instead of compiling again.
``error_model="numpy"`` keeps numpy's arithmetic: a division by zero gives inf or nan
rather than raising, exactly as the same function does when called uncompiled.

The plain Python function stays available as ``kernel.py_func``; the physics modules
keep their array API as the plain function (numpy broadcasting over any shape) and
give the compiled kernels the same source, so there is one formula, never a twin.
"""

from __future__ import annotations

import numba


def kernel(fn):
    """Return ``fn`` compiled by numba (cached, numpy's error model, no Python objects)."""
    return numba.njit(cache=True, error_model="numpy")(fn)
