"""The console script's entry: Ctrl-C is honoured from the first moment, before the imports."""

from __future__ import annotations


def main() -> None:
    import signal

    from .interrupt import exit_at_once

    signal.signal(signal.SIGINT, exit_at_once)
    from .cli import main as cli_main

    cli_main()
