"""``rocketid live``'s view on a terminal: the estimates with their sigma as they converge (rich)."""

from __future__ import annotations

import time


class LiveView:
    """A rich table redrawn at most REFRESH times a second; use as a context manager."""

    REFRESH = 4.0

    def __init__(self, stream):
        from rich.console import Console

        self.console = Console(file=stream)
        self.last = None
        self.events = []
        self._drawn = 0.0
        self._live = None

    def __enter__(self):
        from rich.live import Live

        self._live = Live(self._render(), console=self.console, refresh_per_second=self.REFRESH, transient=False)
        self._live.__enter__()
        return self

    def __exit__(self, *exc):
        self._live.update(self._render())
        self._live.__exit__(*exc)

    def __call__(self, rec: dict) -> None:
        if rec.get("kind") == "event":
            self.events = (self.events + [f"{rec['time']:8.2f} s  {rec['event']}"])[-6:]
        else:
            self.last = rec
        now = time.monotonic()
        if now - self._drawn >= 1.0 / self.REFRESH:
            self._drawn = now
            self._live.update(self._render())

    def _render(self):
        from rich.console import Group
        from rich.table import Table

        rec = self.last
        head = Table.grid(padding=(0, 2))
        if rec is None:
            head.add_row("rocketid live", "waiting for the window (pad and boost)")
        else:
            nis = rec.get("nis")
            head.add_row("rocketid live", f"t = {rec['time']:.2f} s", f"phase {rec['phase']}", f"model {rec.get('model', '-')}",
                         f"Mach {rec.get('mach', float('nan')):.2f}", f"cd {rec.get('cd', float('nan')):.4f}",
                         f"cl {rec.get('cl', float('nan')):.4f}", "NIS " + ("-" if nis is None else f"{nis:.2f}"),
                         "channels " + ",".join(rec.get("channels", [])))
        table = Table(show_header=True, header_style="bold", box=None)
        for col in ("parameter", "value", "sigma", "relative"):
            table.add_column(col, justify="right" if col != "parameter" else "left")
        if rec is not None:
            for name, (v, s) in rec.get("parameters", {}).items():
                rel = f"{100 * s / abs(v):.1f} %" if v else "-"
                table.add_row(name, f"{v:.5g}", f"{s:.3g}", rel)
        return Group(head, table, *self.events)
