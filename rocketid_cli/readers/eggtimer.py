"""Eggtimer Rocketry flight computers' (TRS, Quantum, Proton) flight-data download, recognised by its header.

The download is a CSV with ``T`` (ms since launch detection), ``Alt`` (feet above the pad,
the barometer's), ``Veloc`` (ft/s, the raw derivative), ``FAlt`` and ``FVeloc`` (the
computer's filtered altitude and velocity), and its event flags (``LDA``, ``N-O``,
``Drogue``, ``Main``...). The raw ``Alt`` is mapped: the filtered one lags.
"""

from __future__ import annotations

from ..colmap import ColumnMap, parse_map

NAME = "Eggtimer flight data"


def _names(header) -> list:
    return [h.strip() for h in header]


def detect(header) -> bool:
    """Return True for an Eggtimer header: ``T``, ``Alt`` and the filtered ``FAlt``."""
    return {"T", "Alt", "FAlt"} <= set(_names(header))


def column_maps(header) -> tuple[ColumnMap, dict]:
    names = dict(zip(_names(header), header))
    text = (f'[columns.time]\nname = "{names["T"]}"\nunit = "ms"\n\n'
            f'[columns.altitude]\nname = "{names["Alt"]}"\nunit = "ft"\n')
    return parse_map(text, "Eggtimer built-in map"), {}
