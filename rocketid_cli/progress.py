"""Progress for long work: a rich bar on a terminal, plain lines otherwise, nothing with --quiet."""

from __future__ import annotations

import sys
import time

from . import interrupt


class Progress:
    """Report the fraction done of one task; use as a context manager."""

    every = 2.0  # s of wall time between plain lines
    after = 1.0  # s of wall time before the first plain line: quick work (and early errors) print none

    def __init__(self, description: str, quiet: bool = False, stream=None):
        self.description = description
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self._bar = None
        self._task = None
        self._last_plain = -float("inf")

    def __enter__(self):
        self._start = time.monotonic()
        self._printed = False
        if not self.quiet and self.stream.isatty():
            from rich.progress import BarColumn, Progress as RichProgress, TextColumn, TimeElapsedColumn

            from rich.console import Console

            self._bar = RichProgress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                                     TimeElapsedColumn(), console=Console(file=self.stream), transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.description, total=1.0)
        return self

    def __call__(self, fraction: float, note: str = "") -> None:
        """Report ``fraction`` (0..1) done; ``note`` says where the work is (plain lines show it)."""
        interrupt.check()
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=fraction)
            return
        now = time.monotonic()
        if now - self._start >= self.after and now - self._last_plain >= self.every:
            self._last_plain = now
            self._printed = True
            print(f"{self.description}: {note or f'{100 * fraction:.0f}%'}", file=self.stream, flush=True)

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)
        elif self._printed and exc[0] is None:
            print(f"{self.description}: done", file=self.stream, flush=True)
        return False
