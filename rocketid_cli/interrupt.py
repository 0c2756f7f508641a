"""Ctrl-C, honoured everywhere: also where Python would swallow the KeyboardInterrupt.

A KeyboardInterrupt raised inside a finalizer or a weak-reference callback (matplotlib has
them) is printed as "Exception ignored" and lost, and the command would go on to exit 0. The
handler here also records the request, and the places that commit work (the progress
callback, every atomic write, every all-or-nothing block, the command's end) check it, so an
interrupt is never lost. The console script installs :func:`exit_at_once` before it imports
anything heavy: before a command starts there is nothing to clean up.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

_requested = False
MESSAGE = "rocketid: interrupted; no output was written"


def _handler(signum, frame):
    global _requested
    _requested = True
    raise KeyboardInterrupt


def exit_at_once(signum=None, frame=None):
    """A SIGINT handler for the start-up: say so and exit 130, leaving nothing."""
    sys.stderr.write(MESSAGE + "\n")
    sys.stderr.flush()
    os._exit(130)


def _unraisable(info):
    """Python's hook for exceptions it cannot raise (in a finalizer, a ctypes callback such as
    numba's cache loader): a KeyboardInterrupt there is recorded, not printed as "Exception
    ignored" with a traceback; anything else goes to the default hook."""
    if info.exc_type is KeyboardInterrupt:
        return
    sys.__unraisablehook__(info)


def install():
    """Install the recording handler (main thread only); return the handler it replaced."""
    if threading.current_thread() is not threading.main_thread():
        return None
    sys.unraisablehook = _unraisable
    return signal.signal(signal.SIGINT, _handler)


def restore(previous) -> None:
    """Put back the handler :func:`install` replaced. In the console script (that handler is
    :func:`exit_at_once`) the command is over, its outputs written or refused: a Ctrl-C during
    the interpreter's teardown is then ignored, rather than killing a finished command."""
    if previous is None or threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN if previous is exit_at_once else previous)
    if previous is not exit_at_once:  # in-process use: Python's own hook again
        sys.unraisablehook = sys.__unraisablehook__


def clear() -> None:
    """Forget a Ctrl-C that was handled as a request (``rocketid live`` ends its stream on one)."""
    global _requested
    _requested = False


def requested() -> bool:
    return _requested


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C was pressed, even if its first raise was swallowed."""
    if _requested:
        raise KeyboardInterrupt
