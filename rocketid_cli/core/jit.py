"""numba, set up once for the numeric core.

``kernel(fn)`` compiles ``fn`` to machine code on its first call with a given set of
argument types, and caches the result on disk, so later runs load it instead of
compiling again. ``error_model="numpy"`` keeps numpy's arithmetic: a division by zero
gives inf or nan rather than raising, exactly as the same function does uncompiled.

The plain Python function stays available as ``kernel.py_func``; the physics modules
keep their array API as the plain function (numpy broadcasting over any shape) and give
the compiled kernels the same source, so there is one formula, never a twin.

The cache is keyed by content, not by place. Its folder is named by numba's version and a
digest of this package's core sources, and the kernels inside it are named by module and
line, so a fresh clone or another install of the same version reuses a user's cache. numba's
own locators key the cache by the source folder's path. A kernel carries the code of the
kernels it calls, which may live in other files, so the digest covers them all: any change
to the core compiles afresh instead of running stale code.

Where the cache folder is (first found): ``$ROCKETID_CACHE_DIR``, ``$NUMBA_CACHE_DIR``,
``$XDG_CACHE_HOME/rocketid/numba``, ``~/.cache/rocketid/numba``. If it cannot be written (a
read-only home or CI image, a system install), the kernels go to a folder of the system's
temporary directory, and a cache already filled there is copied over first. With no
writable folder at all, they compile in memory for the run. :data:`CACHE_NOTE` says which,
for the shell to print once; :func:`is_warm` and :func:`mark_warm` keep a marker, per
command, of a cache that holds the kernels it uses.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

import numba
from numba.core import caching

_CORE = Path(__file__).resolve().parent
_WARM = "complete"  # marker files complete-<command>: the cache holds the kernels that command uses


def _digest() -> str:
    digest = hashlib.sha256(numba.__version__.encode())
    for source in sorted(_CORE.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()[:16]


DIGEST = _digest()


def _base() -> Path:
    for var in ("ROCKETID_CACHE_DIR", "NUMBA_CACHE_DIR"):
        if os.environ.get(var):
            return Path(os.environ[var])
    if os.environ.get("XDG_CACHE_HOME"):
        return Path(os.environ["XDG_CACHE_HOME"]) / "rocketid" / "numba"
    return Path.home() / ".cache" / "rocketid" / "numba"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _choose() -> tuple[Path | None, str | None]:
    """Return (the cache folder, or None to compile in memory; a note for the user, or None)."""
    try:
        wanted = _base() / DIGEST
    except RuntimeError:  # no home folder to expand ~ in
        wanted = None
    if wanted is not None and _writable(wanted):
        return wanted, None
    fallback = Path(tempfile.gettempdir()) / f"rocketid-{os.getuid() if hasattr(os, 'getuid') else 'user'}" / "numba" / DIGEST
    where = "no home folder" if wanted is None else f"the kernel cache {wanted} cannot be written"
    if not _writable(fallback):
        return None, f"{where}, nor {fallback}: the kernels compile in memory for this run (about 20 s)"
    if wanted is not None and wanted.is_dir() and any(wanted.iterdir()):
        try:
            shutil.copytree(wanted, fallback, dirs_exist_ok=True)
        except OSError as exc:
            return fallback, f"{where}, and copying it failed ({exc.strerror}): compiling to {fallback}"
        return fallback, f"{where}: its kernels were copied to {fallback}, which is used instead"
    return fallback, f"{where}: compiling to {fallback} instead"


CACHE_DIR, CACHE_NOTE = _choose()

# LLVM's optimisation level 2 instead of numba's 3, unless NUMBA_OPT says: the kernels run as
# fast (identify on a 100 Hz log: 0.89 s against 0.88 s) and compile in two thirds of the time
# (rocketid warm into an empty cache: 84 s against 126 s; docs/speed.md).
if "NUMBA_OPT" not in os.environ:
    numba.config.OPT = numba.config._OptLevel(2) if hasattr(numba.config, "_OptLevel") else 2


class _ContentLocator(caching._CacheLocator):
    """numba's cache locator for the core's kernels: :data:`CACHE_DIR`, stamped with :data:`DIGEST`."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file  # numba's messages name it
        self._lineno = py_func.__code__.co_firstlineno

    def ensure_cache_path(self):
        CACHE_DIR.mkdir(parents=True, exist_ok=True)

    def get_cache_path(self):
        return str(CACHE_DIR)

    def get_source_stamp(self):
        return DIGEST

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if CACHE_DIR is None or Path(py_file).resolve().parent != _CORE:
            return None
        return cls(py_func, py_file)


_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in numba 0.61
if _ContentLocator not in _IMPL._locator_classes:
    _IMPL._locator_classes.insert(0, _ContentLocator)


def is_warm(what: str) -> bool:
    """Whether the kernels command ``what`` uses are in the cache (marked by :func:`mark_warm`)."""
    return CACHE_DIR is not None and (CACHE_DIR / f"{_WARM}-{what}").is_file()


def mark_warm(*what: str) -> None:
    """Mark the kernels of the commands ``what`` as in the cache (after a run that compiled them)."""
    if CACHE_DIR is None:
        return
    for name in what:
        try:
            (CACHE_DIR / f"{_WARM}-{name}").write_text(numba.__version__ + "\n")
        except OSError:
            pass


def kernel(fn=None, *, inline=False):
    """Return ``fn`` compiled by numba (cached where a folder can be written, numpy's error
    model, no Python objects)."""
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    return numba.njit(cache=CACHE_DIR is not None, error_model="numpy", inline="always" if inline else "never")(fn)


def _array_functions_without_blas() -> None:
    """Import numba's array functions (which its first compiled call imports anyway) with
    ``scipy.linalg`` hidden. Their module imports ``scipy.linalg.cython_blas`` only to learn
    whether ``np.dot`` and ``np.linalg`` can compile; no kernel here uses them (the filter's
    linear algebra is written out, :mod:`.ukf`), and importing scipy.linalg cost each command
    about 0.25 s. Later imports of scipy.linalg work as usual."""
    import sys

    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    sys.modules["scipy.linalg"] = None  # import scipy.linalg... raises ImportError
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        del sys.modules["scipy.linalg"]


_array_functions_without_blas()
