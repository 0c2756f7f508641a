"""A log as read from disk: named columns, converted to numbers on demand, with file line numbers.

CSV: the delimiter is sniffed (``,`` ``;`` tab ``|``), leading ``#`` comment lines are
skipped (when the data starts right after them, the last comment line is the header, as in
AltOS exports), fields may be quoted ("Acc X (g)"), and a repeated column name gets a
``#2``, ``#3`` suffix (AltOS repeats ``altitude``: barometric, then GPS).
Empty cells and ``nan``/``NA``/``null`` are missing values.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import InputError

_MISSING = {"", "nan", "na", "n/a", "null", "none", "-nan"}


@dataclass
class RawLog:
    source: str
    header: list  # column names, made unique
    cells: dict  # name -> array of str (CSV) or numbers (Parquet)
    lines: np.ndarray  # file line number of each data row (1-based; Parquet: row number)
    kind: str  # "csv" or "parquet"
    comments: list = field(default_factory=list)
    _numeric: dict = field(default_factory=dict)

    @property
    def n_rows(self) -> int:
        return int(self.lines.shape[0])

    def numeric(self, name: str) -> np.ndarray:
        """Return column ``name`` as float64 (NaN where missing); refuse text in a numeric cell."""
        if name in self._numeric:
            return self._numeric[name]
        if name not in self.cells:
            close = [h for h in self.header if h.lower() == name.lower()]
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise InputError(f"mapped column not in the log{hint}; the log has: {_preview(self.header)}", file=self.source, column=name)
        raw = self.cells[name]
        values = None
        if raw.dtype.kind in "fiub":
            values = raw.astype(float)
        else:
            try:  # the fast path: every cell a number (float() takes spaces and "nan")
                values = raw.astype(float)
            except ValueError:
                values = None
        if values is None:
            stripped = pd.Series(raw, dtype=object).str.strip()
            values = pd.to_numeric(stripped, errors="coerce").to_numpy(dtype=float)
            bad = np.isnan(values) & ~stripped.str.lower().isin(_MISSING).to_numpy()
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise InputError(f"expected a number, got {stripped.iloc[k]!r}", file=self.source, row=int(self.lines[k]), column=name)
        self._numeric[name] = values
        return values


def _preview(names, n=12):
    shown = ", ".join(names[:n])
    return shown + (f", ... ({len(names)} columns)" if len(names) > n else "")


def _unique(names):
    seen, out = {}, []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return out


def _decode(data: bytes, source: str) -> str:
    if not data.strip():
        raise InputError("the file is empty; expected a CSV log with a header row", file=source)
    head = data[:65536]
    controls = sum(1 for b in head if b < 32 and b not in (9, 10, 13))
    if b"\x00" in head or controls > 0.01 * len(head):
        raise InputError("binary data, not a text CSV log (or a Parquet file); expected comma-separated text", file=source)
    for encoding in ("utf-8-sig", "cp1252"):
        try:
            return data.decode(encoding)
        except UnicodeDecodeError:
            continue
    raise InputError("not readable as text (neither UTF-8 nor Windows-1252)", file=source)


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return s.strip().lower() in _MISSING - {""}


def read_csv(path) -> RawLog:
    """Read a CSV log (see the module docstring)."""
    source = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise InputError(f"cannot read the log ({exc.strerror})", file=source) from None
    text = _decode(data, source)
    lines = text.splitlines()
    comments, i = [], 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        if lines[i].strip():
            comments.append((i + 1, lines[i].lstrip()[1:]))
        i += 1
    if i >= len(lines):
        raise InputError("no header row and no data; expected a header row of column names", file=source)
    sample = "\n".join(lines[i:i + 20])
    try:
        dialect = csv.Sniffer().sniff(sample, delimiters=",;\t|")
        delimiter = dialect.delimiter
    except csv.Error:
        delimiter = ","
    reader = lambda rows: csv.reader(rows, delimiter=delimiter, skipinitialspace=True)  # noqa: E731
    first = next(reader([lines[i]]))
    filled = [c for c in first if c.strip()]
    if sum(_is_number(c) for c in filled) >= 0.5 * len(filled):
        # Mostly numbers: data starts at once, and the header is the last comment line (AltOS).
        if comments and len(next(reader([comments[-1][1]]))) == len(first):
            header_line, header = comments[-1][0], next(reader([comments[-1][1]]))
            comments = comments[:-1]
            data_start = i
        else:
            raise InputError("no header row; expected column names on the first line that is not a # comment", file=source, row=i + 1)
    else:
        header_line, header, data_start = i + 1, first, i + 1
    header = _unique([h.strip() for h in header])
    body = [(k + 1, ln) for k, ln in enumerate(lines[data_start:], start=data_start) if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise InputError(f"a header row (line {header_line}) but no data rows", file=source)
    rows = list(reader([ln for _, ln in body]))
    width = len(header)
    for (line, _), row in zip(body, rows):
        if len(row) != width:
            if len(row) > width and not any(c.strip() for c in row[width:]):
                continue  # trailing empty fields
            raise InputError(f"expected {width} fields as in the header (line {header_line}), got {len(row)}", file=source, row=line)
    rows = [r[:width] if len(r) > width else r for r in rows]
    columns = list(zip(*rows))
    cells = {name: np.array(col, dtype=object) for name, col in zip(header, columns)}
    return RawLog(source=source, header=header, cells=cells, lines=np.array([ln for ln, _ in body]), kind="csv",
                  comments=[c for _, c in comments])


def read_parquet(path) -> RawLog:
    """Read a Parquet log; every column is kept, and rows are numbered from 1."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    source = str(path)
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(f"not a readable Parquet file ({str(exc).splitlines()[0][:100]})", file=source) from None
    if table.num_rows == 0:
        raise InputError("the Parquet file has no rows", file=source)
    header = _unique(table.column_names)
    cells = {}
    for name, col in zip(header, table.columns):
        arr = col.to_numpy(zero_copy_only=False)
        cells[name] = arr if arr.dtype.kind in "fiub" else np.array([str(x) if x is not None else "" for x in arr], dtype=object)
    return RawLog(source=source, header=header, cells=cells, lines=np.arange(1, table.num_rows + 1), kind="parquet")
