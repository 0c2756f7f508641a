"""The console script's entry: Ctrl-C is honoured from the first moment, before the imports,
and the process leaves without the interpreter's teardown."""

from __future__ import annotations

import os
import sys


# The garbage collector's first generation is collected after this many net allocations
# (Python's default is 700). Importing numba, numpy, pyarrow and rich allocates millions of
# objects, and each collection walks the young ones: 0.15-0.3 s of a short command. Collections
# still run, so a long batch's memory stays bounded.
GC_ALLOCATIONS = 100_000


def main() -> None:
    import gc
    import signal

    gc.set_threshold(GC_ALLOCATIONS, 50, 100)
    from .interrupt import exit_at_once

    signal.signal(signal.SIGINT, exit_at_once)
    from .cli import main as cli_main

    try:
        cli_main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    leave(code)


def leave(code) -> None:
    """Exit with ``code`` (SystemExit's: None, an int or a message) at once. Every file a
    command writes is closed (and renamed into place) before it returns, so what the
    interpreter's teardown would do is free memory and walk the garbage collector over
    numba's and numpy's module graphs: 0.5-0.8 s of a short command."""
    if code is None:
        code = 0
    elif not isinstance(code, int):
        sys.stderr.write(f"{code}\n")
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
