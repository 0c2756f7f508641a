"""Readers of flight logs: a generic CSV reader, Parquet, and vendor formats recognised without a map.

A vendor format is one small module with ``NAME``, ``detect(header) -> bool`` and
``column_map(header) -> ColumnMap`` (see :mod:`.altos`); adding one to ``FORMATS`` is the
whole of supporting a new logger.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from . import altos, eggtimer, stratologger
from .rawlog import RawLog, read_csv, read_parquet

FORMATS = (altos, stratologger, eggtimer)


def read_log(path) -> RawLog:
    """Read a log file (CSV or Parquet) into a :class:`RawLog` of named text/number columns."""
    path = Path(path)
    if not path.exists():
        raise InputError("log file not found", file=path)
    if path.is_dir():
        raise InputError("is a folder; expected a log file", file=path)
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic == b"PAR1" or path.suffix.lower() == ".parquet":
        return read_parquet(path)
    return read_csv(path)


def recognise(log: RawLog):
    """Return the vendor format module whose header this log has, or None."""
    for fmt in FORMATS:
        if fmt.detect(log.header):
            return fmt
    return None
