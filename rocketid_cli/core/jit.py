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
``$XDG_CACHE_HOME/rocketid/numba``, ``~/.cache/rocketid/numba``. If it cannot be written, or
not even entered (a read-only home or CI image, a system install, a home of another user's),
the kernels go to a folder of the system's temporary directory, and a cache already filled
there is copied over first. With no writable folder at all, they compile in memory for the run.
:data:`CACHE_NOTE` says which, for the shell to print once; :func:`is_warm` and
:func:`mark_warm` keep a marker, per command, of a cache that holds the kernels it uses.

``rocketid warm`` also builds a start-up module in the cache folder (:mod:`.aot`): the
kernels identify calls from Python, compiled ahead of time. Where it is there, numba is not
imported with the core, and a process runs those kernels from the module without importing
numba at all, which with its compiler's set-up is 0.35-0.5 s of a short command; any
other call sets numba up as above (:class:`Kernel`, :func:`use_jit`). ``ROCKETID_JIT=1``
or ``NUMBA_DISABLE_JIT=1`` leaves the module unused.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import shutil
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

_CORE = Path(__file__).resolve().parent
_WARM = "complete"  # marker files complete-<command>: the cache holds the kernels that command uses


def _numba_version() -> tuple[str, bytes]:
    """numba's version and its version file, read without importing numba (0.15 s)."""
    spec = importlib.util.find_spec("numba")
    text = (Path(spec.origin).parent / "_version.py").read_bytes() if spec and spec.origin else b""
    found = re.search(rb'"version": "([^"]+)"', text)
    return (found.group(1).decode() if found else "unknown"), text


NUMBA_VERSION, _NUMBA_STAMP = _numba_version()


def _digest() -> str:
    digest = hashlib.sha256(_NUMBA_STAMP)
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


def _private(path: Path) -> bool:
    """Whether the shared temporary directory's folder ``path`` is the user's alone: made here
    with mode 0700 where it is not there; refused where another user owns it or others can
    write to it, since the kernels and the start-up module in it are loaded and run."""
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        st = path.lstat()
    except OSError:
        return False
    import stat

    if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "getuid") and st.st_uid != os.getuid()):
        return False
    return not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _holds_files(path: Path) -> bool:
    """Whether ``path`` is a folder with something in it. False where it cannot be looked
    into: a home or cache folder the user cannot enter or read (another user's, mode 0500 or
    0000) makes even a look at it fail with "Permission denied"."""
    try:
        with os.scandir(path) as entries:
            return any(True for _ in entries)
    except OSError:
        return False


def _copy_into(source: Path, target: Path) -> None:
    """Copy what the cache folder ``source`` holds into the folder ``target``, the files'
    contents alone: shutil.copytree would give ``target`` the mode of ``source`` too, read-only
    where that is, so that no kernel compiled next could be saved in it, and the next run would
    find it unwritable and compile in memory. Raises the first OSError once the rest is copied."""
    failed = None
    with os.scandir(source) as entries:
        for entry in entries:
            try:
                if entry.is_dir(follow_symlinks=False):
                    (target / entry.name).mkdir(exist_ok=True)
                    _copy_into(Path(entry.path), target / entry.name)
                elif entry.is_file():
                    shutil.copyfile(entry.path, target / entry.name)
            except OSError as exc:
                failed = failed or exc
    if failed is not None:
        raise failed


def _choose() -> tuple[Path | None, str | None]:
    """Return (the cache folder, or None to compile in memory; a note for the user, or None).

    Every failure to use the wanted folder, whichever OSError it is (it cannot be made, written,
    entered or read), falls back to the temporary directory."""
    try:
        wanted = _base() / DIGEST
    except RuntimeError:  # no home folder to expand ~ in
        wanted = None
    if wanted is not None and _writable(wanted):
        return wanted, None
    where = "no home folder" if wanted is None else f"the kernel cache {wanted} cannot be written"
    try:
        temporary = tempfile.gettempdir()
    except OSError:  # FileNotFoundError: none of TMPDIR, /tmp, /var/tmp, /usr/tmp, the current folder is usable
        return None, f"{where}, nor a temporary directory: the kernels compile in memory for this run (about 20 s, in one process)"
    top = Path(temporary) / f"rocketid-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
    fallback = top / "numba" / DIGEST
    if not _private(top):
        return None, (f"{where}, and {top} is another user's or others can write to it (its modules would be loaded): "
                      "the kernels compile in memory for this run (about 20 s, in one process)")
    if not _writable(fallback):
        return None, f"{where}, nor {fallback}: the kernels compile in memory for this run (about 20 s, in one process)"
    if wanted is not None and _holds_files(wanted):
        try:
            _copy_into(wanted, fallback)
        except OSError as exc:
            return fallback, f"{where}, and copying it failed ({exc.strerror or exc}): compiling to {fallback}"
        return fallback, f"{where}: its kernels were copied to {fallback}, which is used instead"
    return fallback, f"{where}: compiling to {fallback} instead"


CACHE_DIR, CACHE_NOTE = _choose()


def is_warm(what: str) -> bool:
    """Whether the kernels command ``what`` uses are in the cache (marked by :func:`mark_warm`)."""
    return CACHE_DIR is not None and (CACHE_DIR / f"{_WARM}-{what}").is_file()


def mark_warm(*what: str) -> None:
    """Mark the kernels of the commands ``what`` as in the cache (after a run that compiled them)."""
    if CACHE_DIR is None:
        return
    for name in what:
        try:
            (CACHE_DIR / f"{_WARM}-{name}").write_text(NUMBA_VERSION + "\n")
        except OSError:
            pass


# -- numba, set up on first need ---------------------------------------------------------

numba = None  # the module, once _setup() has run


def _setup() -> None:
    """Import numba and set it up for the core: LLVM's level 2, the content-keyed cache, and
    numba's array functions without scipy.linalg."""
    global numba
    if numba is not None:
        return
    import numba as nb
    from numba.core import caching

    # LLVM's optimisation level 2 instead of numba's 3, unless NUMBA_OPT says: the kernels run as
    # fast (identify at 100 Hz: 0.17 s at either) and compile sooner (a first identify 16.0 s
    # against 18.1 s, warm into an empty cache 24.6 s against 29.4 s: the NUMBA_OPT table in
    # docs/speed.md).
    if "NUMBA_OPT" not in os.environ:
        nb.config.OPT = nb.config._OptLevel(2) if hasattr(nb.config, "_OptLevel") else 2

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

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in numba 0.61
    if not any(c.__name__ == "_ContentLocator" for c in impl._locator_classes):
        impl._locator_classes.insert(0, _ContentLocator)
    _array_functions_without_blas()
    numba = nb


def _array_functions_without_blas() -> None:
    """Import numba's array functions (which its first compiled call imports anyway) with
    ``scipy.linalg`` hidden. Their module imports ``scipy.linalg.cython_blas`` only to learn
    whether ``np.dot`` and ``np.linalg`` can compile; no kernel here uses them (the filter's
    linear algebra is written out, :mod:`.ukf`), and importing scipy.linalg cost each command
    about 0.25 s. Later imports of scipy.linalg work as usual."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    sys.modules["scipy.linalg"] = None  # import scipy.linalg... raises ImportError
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        del sys.modules["scipy.linalg"]


def _njit(fn, inline):
    return numba.njit(cache=CACHE_DIR is not None, error_model="numpy", inline="always" if inline else "never")(fn)


# -- the start-up module: kernels compiled ahead of time -----------------------------------
#
# `rocketid warm` also builds, into the cache folder, an extension module holding the kernels
# that identify calls from Python, compiled ahead of time (:mod:`.aot`). Where it is there,
# ``kernel`` gives each kernel as a :class:`Kernel` that calls the module's machine code
# without importing numba at all (numba's import and its compiler's set-up are 0.35-0.5 s of
# a command). A call the module does not hold (another kernel, or other argument types) sets
# numba up, compiles or loads every kernel as before (:func:`use_jit`) and goes on there.

AOT_MODULE = "rocketid_aot"
_KERNELS: list = []  # every Kernel made, for use_jit
_JIT_ONLY = False  # use_jit has run: every kernel is numba's from then on
_SWITCH = threading.Lock()


def aot_paths(folder: Path) -> tuple[Path, Path]:
    """The start-up module's file and its manifest in the cache folder ``folder``, both named
    for this Python (its extension suffix), which may share the folder with another."""
    from importlib.machinery import EXTENSION_SUFFIXES

    library = folder / f"{AOT_MODULE}{EXTENSION_SUFFIXES[0]}"
    return library, library.with_suffix(".json")


def _load_aot():
    """Return the start-up module's exports, {kernel key: [(function, argument spec), ...]},
    from the cache folder, or None where there is none, or it cannot be loaded, or ROCKETID_JIT is set, or
    NUMBA_DISABLE_JIT (which runs the kernels as plain Python, for debugging)."""
    if CACHE_DIR is None or os.environ.get("ROCKETID_JIT") or os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return None
    library, manifest = aot_paths(CACHE_DIR)
    try:
        spec = json.loads(manifest.read_text())
        # built from these sources with this numba (the digest), against this numpy (its C API)
        if spec.get("digest") != DIGEST or spec.get("numpy") != np.__version__ or not library.is_file():
            return None
        from importlib.machinery import ExtensionFileLoader
        from importlib.util import module_from_spec, spec_from_file_location

        loader = ExtensionFileLoader(AOT_MODULE, str(library))
        module = module_from_spec(spec_from_file_location(AOT_MODULE, str(library), loader=loader))
        loader.exec_module(module)
        table = {}
        for export in spec["exports"]:
            table.setdefault(export["kernel"], []).append((getattr(module, export["name"]), export["args"]))
        return table
    except (OSError, ValueError, KeyError, ImportError, AttributeError):
        return None


_AOT = _load_aot()
AOT = _AOT is not None  # this process runs identify's kernels from the start-up module


def kernel_key(fn) -> str:
    return f"{fn.__module__}:{fn.__qualname__}"


def _fits(spec, value) -> bool:
    """Whether ``value`` is what the compiled export's argument ``spec`` takes, exactly as numba
    would type it: the export's wrapper checks nothing itself (a strided array given for a
    contiguous one would be read as contiguous)."""
    kind = spec[0]
    if kind == "array":
        _, dtype, ndim, layout, readonly = spec
        if not (type(value) is np.ndarray and value.dtype.str == dtype and value.ndim == ndim
                and value.flags.aligned and value.flags.writeable == (not readonly)):
            return False
        return layout == "A" or (value.flags.c_contiguous if layout == "C" else value.flags.f_contiguous)
    if kind == "float64":
        return type(value) is float or type(value) is np.float64
    if kind == "int64":
        return (type(value) is int and -2 ** 63 <= value < 2 ** 63) or type(value) is np.int64
    if kind == "boolean":
        return type(value) is bool or type(value) is np.bool_
    if kind == "tuple":
        _, name, fields = spec
        return (isinstance(value, tuple) and type(value).__name__ == name and len(value) == len(fields)
                and all(_fits(f, v) for f, v in zip(fields, value)))
    return False


def flat_arguments(specs, args):
    """The export's flat arguments for ``args`` (named tuples spread into their fields), or
    None if they are not exactly what the export was compiled for."""
    if len(specs) != len(args):
        return None
    flat = []
    for spec, value in zip(specs, args):
        if not _fits(spec, value):
            return None
        if spec[0] == "tuple":
            flat.extend(value)
        else:
            flat.append(value)
    return flat


class Kernel:
    """A kernel in a process that has the start-up module: its compiled export where the
    arguments fit one, else numba's dispatcher (:func:`use_jit`)."""

    def __init__(self, fn, inline):
        self.py_func, self._inline, self.dispatcher = fn, inline, None
        self.__name__, self.__qualname__, self.__module__ = fn.__name__, fn.__qualname__, fn.__module__
        self.__doc__ = fn.__doc__
        self._exports = _AOT.get(kernel_key(fn), []) if _AOT is not None else []

    def __call__(self, *args, **kwargs):
        if not kwargs:
            for function, specs in self._exports:
                flat = flat_arguments(specs, args)
                if flat is not None:
                    return function(*flat)
        if self.dispatcher is None:
            use_jit()
        return self.dispatcher(*args, **kwargs)

    def __repr__(self):
        return f"<rocketid kernel {kernel_key(self.py_func)}>"


def use_jit() -> None:
    """Set numba up and make every kernel a numba dispatcher: in each module of the package the
    Kernels are replaced by their dispatchers (numba resolves a kernel's callees through its
    module's globals), and a Kernel still held elsewhere calls its dispatcher."""
    global _JIT_ONLY
    with _SWITCH:  # a worker with several threads: one switch
        _setup()
        if _JIT_ONLY:
            return
        for k in _KERNELS:
            if k.dispatcher is None:
                k.dispatcher = _njit(k.py_func, k._inline)
        swap = {id(k): k.dispatcher for k in _KERNELS}
        for name, module in list(sys.modules.items()):
            if module is None or not (name == "rocketid_cli" or name.startswith("rocketid_cli.")):
                continue
            space = vars(module)
            for attr, value in list(space.items()):
                if type(value) is Kernel:
                    space[attr] = swap[id(value)]
        _JIT_ONLY = True


def kernel(fn=None, *, inline=False):
    """Return ``fn`` compiled by numba (cached where a folder can be written, numpy's error
    model, no Python objects): a numba dispatcher, or where the start-up module is loaded a
    :class:`Kernel` that calls its machine code."""
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    if _AOT is None or _JIT_ONLY:
        _setup()
        return _njit(fn, inline)
    k = Kernel(fn, inline)
    _KERNELS.append(k)
    return k
