"""The ledger of measured figures: every accuracy figure a test holds, at the value it measured.

A test that measures a figure against a target calls::

    from tests import ledger
    ledger.check("independent/20hz/cd_median", measured, 1.0, how="...")

and the figure is held at its value in ``tests/ledger.json``, not only at its target. This
replaces the strict xfails these figures were held by: a strict xfail on ``err <= target``
passed however much worse the figure got.

The file
--------
``tests/ledger.json`` is one JSON object, its keys sorted, one entry a line::

    "independent/20hz/cd_median": {"value": 2.73, "target": 1.0, "sense": "max", "unit": "%", "how": "..."},

- the key: ``<family>/<case>/<figure>`` (a stable name, not a test id);
- ``value``: the figure as last measured (rounded to 4 significant digits);
- ``target``: the number it should meet, ``[lo, hi]`` for a band, or ``null`` where there is
  none (the figure is then only held at its value);
- ``sense``: ``"max"`` (lower is better, the target an upper bound), ``"min"`` (higher is
  better, the target a lower bound) or ``"band"`` (the target ``[lo, hi]``; see below);
- ``unit``: ``"%"`` (a percentage), ``"ratio"`` (a dimensionless ratio or fraction),
  ``"sigma"`` (a multiple of a standard deviation), ``"s"`` (seconds) or ``"count"``; it
  chooses the absolute slack (``SLACK``);
- ``how``: which test measures it, and how.

Whether the target is met is not stored: it is the value against the target.

The check (the spec)
--------------------
The tolerance is ``rel`` (10 %) of the ledger's value plus an absolute slack by unit
(``SLACK``: 0.05 percentage points for ``%``, 0.01 for a ratio, 0.05 sigma, 2 ms, none for a
count). ``check`` fails

- where the measured figure is worse than the ledger's value by more than the tolerance;
- where the ledger records the target as missed: when the target is now met ("the target is
  met, update the ledger"), and when the figure improved by more than the tolerance
  ("improved from X to Y, update the ledger"), so that an improvement updates the ledger in
  the commit that makes it;
- where the ledger records the target as met: when it is now missed (an improvement of a met
  figure passes);
- where the key is not in the ledger (the message gives the entry to add), or its target,
  sense or unit are not the test's.

A ``"band"`` figure is held by its distance from the band's centre, ``|value - (lo + hi) / 2|``
(for a ratio to a team's curve in ``[0.8, 1.2]``, ``|ratio - 1|``): the target is met inside
the band, the tolerance is 10 % of the ledger's distance plus the slack, and a figure that
moved by more than the tolerance counts as improved where its distance shrank and as worse
otherwise (so a ratio that jumps across the centre is not taken as unchanged).

Updating the ledger
-------------------
For a change made on purpose, run the tests with ``ROCKETID_LEDGER=update`` in the
environment: each check that would fail writes the measured value (with the test's target,
sense, unit and how) into the ledger instead of failing. ``ROCKETID_LEDGER=record`` writes
every value checked, failing or not (to re-measure the whole ledger). The file stays sorted
and one entry a line, so the diff shows what moved; commit it with the change. The writes are
locked, so several pytest processes can update it at once. Unset (or anything else), the
ledger is only read.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import sys
from pathlib import Path

LEDGER_PATH = Path(__file__).with_name("ledger.json")
ENV = "ROCKETID_LEDGER"
REL = 0.10
SLACK = {"%": 0.05, "ratio": 0.01, "sigma": 0.05, "s": 0.002, "count": 0.0}
SENSES = ("max", "min", "band")
FIELDS = ("value", "target", "sense", "unit", "how")


class LedgerError(AssertionError):
    """A figure does not match its ledger entry."""


def _round(x: float) -> float:
    return float(f"{x:.4g}")


def _target(target):
    if target is None:
        return None
    if isinstance(target, (tuple, list)):
        lo, hi = (float(t) for t in target)
        return [lo, hi]
    return float(target)


def _met(x: float, target, sense: str) -> bool | None:
    if target is None:
        return None
    if sense == "max":
        return x <= target
    if sense == "min":
        return x >= target
    return target[0] <= x <= target[1]


def _badness(x: float, target, sense: str) -> float:
    """How bad ``x`` is, larger worse: x, -x, or the distance from the band's centre."""
    if sense == "max":
        return x
    if sense == "min":
        return -x
    return abs(x - (target[0] + target[1]) / 2)


def _tolerance(value: float, target, sense: str, rel: float, slack: float) -> float:
    base = abs(value - (target[0] + target[1]) / 2) if sense == "band" else abs(value)
    return rel * base + slack


def format_entry(key: str, entry: dict) -> str:
    """One ledger line (without its trailing comma)."""
    ordered = {f: entry[f] for f in FIELDS if f in entry}
    ordered.update({f: v for f, v in entry.items() if f not in FIELDS})
    return f"{json.dumps(key)}: {json.dumps(ordered, ensure_ascii=False)}"


def dumps(entries: dict) -> str:
    """The ledger's text: sorted by key, one entry a line."""
    lines = [format_entry(k, entries[k]) for k in sorted(entries)]
    return "{\n" + ",\n".join(f"  {line}" for line in lines) + "\n}\n"


class Ledger:
    """The ledger in one file (``LEDGER_PATH`` unless another is given, as the unit tests do)."""

    def __init__(self, path: str | os.PathLike = LEDGER_PATH):
        self.path = Path(path)
        self._entries: dict | None = None

    def entries(self) -> dict:
        if self._entries is None:
            self._entries = json.loads(self.path.read_text(encoding="utf-8")) if self.path.exists() else {}
        return self._entries

    def _write(self, key: str, entry: dict) -> None:
        """Set one entry, under a lock, re-reading the file so another process's writes stay."""
        self.path.touch(exist_ok=True)
        with open(self.path, "r+", encoding="utf-8") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                text = f.read()
                entries = json.loads(text) if text.strip() else {}
                entries[key] = entry
                f.seek(0)
                f.truncate()
                f.write(dumps(entries))
                f.flush()
                os.fsync(f.fileno())
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)
        self._entries = entries

    def check(self, key: str, measured: float, target: float | tuple | list | None, *, sense: str = "max",
              unit: str = "%", how: str | None = None, rel: float = REL, abs_slack: float | None = None,
              mode: str | None = None) -> None:
        """Hold ``measured`` at the ledger's value for ``key`` (see the module's docstring).

        ``mode`` is ``"update"``, ``"record"`` or None (read only); by default it is taken from
        the environment's ``ROCKETID_LEDGER``."""
        if sense not in SENSES:
            raise ValueError(f"sense must be one of {SENSES}, not {sense!r}")
        target = _target(target)
        if sense == "band" and not isinstance(target, list):
            raise ValueError("a band's target is (lo, hi)")
        if sense != "band" and isinstance(target, list):
            raise ValueError(f"a {sense!r} figure's target is one number")
        if abs_slack is None:
            if unit not in SLACK:
                raise ValueError(f"no slack for the unit {unit!r}: give abs_slack or one of {sorted(SLACK)}")
            abs_slack = SLACK[unit]
        mode = os.environ.get(ENV, "") if mode is None else mode
        measured = float(measured)
        if not math.isfinite(measured):
            raise LedgerError(f"{key}: the figure measured is {measured}")
        problem = self._problem(key, measured, target, sense, unit, rel, abs_slack)
        if mode == "record" or (mode == "update" and problem):
            old = self.entries().get(key, {})
            entry = {"value": _round(measured), "target": target, "sense": sense, "unit": unit,
                     "how": how if how is not None else old.get("how", "")}
            entry.update({k: v for k, v in old.items() if k not in entry})
            if entry != old:
                self._write(key, entry)
                print(f"ledger: {key}: {old.get('value')} -> {entry['value']} ({problem or 'recorded'})", file=sys.stderr)
            return
        if problem:
            raise LedgerError(problem)

    def _problem(self, key, measured, target, sense, unit, rel, slack) -> str | None:
        """The failure message, or None where the figure holds."""
        entry = self.entries().get(key)
        shown = f"{measured:.4g}{' %' if unit == '%' else ''}"
        if entry is None:
            line = format_entry(key, {"value": _round(measured), "target": target, "sense": sense, "unit": unit,
                                      "how": "..."})
            return (f"{key} is not in the ledger ({self.path.name}): measured {shown}; add\n  {line}\n"
                    f"or run with {ENV}=update")
        for field, ours in (("target", target), ("sense", sense), ("unit", unit)):
            theirs = _target(entry.get(field)) if field == "target" else entry.get(field)
            if theirs != ours:
                return (f"{key}: the test's {field} is {ours!r} and the ledger's {theirs!r}: update the ledger "
                        f"(measured {shown}; {ENV}=update writes it)")
        value = float(entry["value"])
        was_met, now_met = _met(value, target, sense), _met(measured, target, sense)
        tol = _tolerance(value, target, sense, rel, slack)
        bad_then, bad_now = _badness(value, target, sense), _badness(measured, target, sense)
        moved = abs(measured - value) > tol + 1e-12 if sense == "band" else abs(bad_now - bad_then) > tol + 1e-12
        worse = moved and bad_now >= bad_then if sense == "band" else bad_now > bad_then + tol + 1e-12
        improved = moved and not worse
        aim = f"target {target}" if sense == "band" else f"target {'≤' if sense == 'max' else '≥'} {target:g}"
        if was_met and not now_met:
            return f"{key}: the target is missed: measured {shown} ({aim}), the ledger has {value:g} (met)"
        if was_met is False and now_met:
            return (f"{key}: the target is met: measured {shown} ({aim}), the ledger has {value:g} (missed); "
                    f"update the ledger ({ENV}=update writes it)")
        if worse:
            return (f"{key}: worse than the ledger: measured {shown} against {value:g} "
                    f"(tolerance {tol:.3g}, {aim})")
        if improved and not was_met:
            return (f"{key}: improved from {value:g} to {measured:.4g}, beyond the tolerance {tol:.3g}; "
                    f"update the ledger ({ENV}=update writes it)")
        return None


_default = Ledger()


def check(key: str, measured: float, target: float | tuple | list | None, *, sense: str = "max", unit: str = "%",
          how: str | None = None, rel: float = REL, abs_slack: float | None = None) -> None:
    """``Ledger().check`` on ``tests/ledger.json``."""
    _default.check(key, measured, target, sense=sense, unit=unit, how=how, rel=rel, abs_slack=abs_slack)
