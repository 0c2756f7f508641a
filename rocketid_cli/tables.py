"""Reading and writing the contract's Parquet tables: schema, metadata, atomic write.

Each table's columns and units are declared in ``schemas/<table>.json`` (shipped in the
package). Each file carries key-value metadata under the key ``rocketid``: a JSON object
with ``schema`` (``"telemetry/1"``), ``created_by``, ``command``, ``settings``, ``inputs``
(path and SHA-256) and whatever the stage adds. Column units are also stored in each
Arrow field's metadata (``unit``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from . import __version__, interrupt
from .errors import InputError, SchemaError

METADATA_KEY = b"rocketid"


@dataclass(frozen=True)
class Column:
    name: str
    unit: str
    required: bool
    description: str


@dataclass(frozen=True)
class Schema:
    """One table's declared columns; ``patterns`` are prefixes such as ``innov_``."""

    name: str
    major: int
    minor: int
    columns: dict
    patterns: tuple = ()

    @property
    def tag(self) -> str:
        return f"{self.name}/{self.major}" if self.minor == 0 else f"{self.name}/{self.major}.{self.minor}"

    def column(self, name: str) -> Column | None:
        if name in self.columns:
            return self.columns[name]
        for prefix, col in self.patterns:
            if name.startswith(prefix):
                return col
        return None


def parse_tag(tag) -> tuple[str, int, int]:
    """Split ``"telemetry/1"`` or ``"telemetry/1.2"`` into (name, major, minor)."""
    if not isinstance(tag, str) or "/" not in tag:
        raise ValueError(tag)
    name, version = tag.split("/", 1)
    major, _, minor = version.partition(".")
    return name, int(major), int(minor or 0)


def load_schema(name: str) -> Schema:
    """Return the schema ``name`` shipped with the package."""
    data = json.loads(resources.files("rocketid_cli").joinpath("schemas", f"{name}.json").read_text(encoding="utf-8"))
    tname, major, minor = parse_tag(data["schema"])
    cols = {c["name"]: Column(c["name"], c["unit"], bool(c.get("required", False)), c.get("description", "")) for c in data["columns"]}
    patterns = tuple(
        (p["prefix"], Column(p["prefix"] + "*", p.get("unit", ""), False, p.get("description", ""))) for p in data.get("patterns", [])
    )
    return Schema(tname, major, minor, cols, patterns)


def sha256_file(path) -> str:
    """Return the hex SHA-256 of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def input_record(path) -> dict:
    """Return the metadata entry for an input file: its path and SHA-256."""
    return {"path": str(path), "sha256": sha256_file(path)}


def validate(columns: dict, schema: Schema, source: str) -> None:
    """Check column names, required columns and the time base against ``schema``."""
    for name in columns:
        if schema.column(name) is None:
            raise SchemaError(f"column not in schema {schema.tag}", file=source, column=name)
    for name, col in schema.columns.items():
        if col.required and name not in columns:
            raise SchemaError(f"required column missing (schema {schema.tag})", file=source, column=name)
    if "time" in columns:
        t = np.asarray(columns["time"], dtype=float)
        if not np.isfinite(t).all():
            row = int(np.flatnonzero(~np.isfinite(t))[0])
            raise SchemaError("time must be finite", file=source, column="time", row=row)
        if t.size > 1 and not (np.diff(t) > 0).all():
            row = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise SchemaError("time must be strictly increasing", file=source, column="time", row=row)


def write_table(path, columns: dict, schema_name: str, command: str, settings: dict, inputs: list, extra: dict | None = None):
    """Validate ``columns`` (name -> 1-D array) and write them atomically to ``path``.

    The file is written to a temporary file beside ``path`` and renamed into place, so an
    error never leaves a half-written file. Returns the metadata written.
    """
    schema = load_schema(schema_name)
    path = Path(path)
    validate(columns, schema, str(path))
    meta = {
        "schema": schema.tag,
        "created_by": f"rocketid {__version__}",
        "command": command,
        "settings": settings,
        "inputs": inputs,
    }
    meta.update(extra or {})
    fields, arrays = [], []
    for name, values in columns.items():
        col = schema.column(name)
        data = np.ascontiguousarray(values, dtype=np.float64)
        # from the buffer, not pa.array, which imports pandas (0.4-0.5 s of a command) to ask
        # whether this is a pandas object; NaN stays a NaN value, as pa.array leaves it
        arr = pa.Array.from_buffers(pa.float64(), data.size, [None, pa.py_buffer(data)])
        fields.append(pa.field(name, pa.float64(), metadata={"unit": col.unit}))
        arrays.append(arr)
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata={METADATA_KEY: json.dumps(meta, sort_keys=True, allow_nan=False)}))
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    return meta


def atomic_write(path, writer) -> None:
    """Call ``writer(tmp_path)`` then rename the temporary file onto ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output folder ({exc.strerror})", file=path.parent) from None
    if path.is_dir():
        raise InputError("is a folder; expected the path of a file to write", file=path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:  # named by the output, not by the hidden temporary file
        raise InputError(f"cannot write here ({exc.strerror})", file=path) from None
    os.close(fd)
    try:
        writer(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
        interrupt.check()  # an interrupt that something swallowed still stops the write
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_metadata(path) -> dict:
    """Return the ``rocketid`` metadata of a Parquet file, refusing files that are not ours."""
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", file=path)
    try:
        schema = pq.read_schema(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(f"not a Parquet file ({str(exc).splitlines()[0][:120]})", file=path) from None
    raw = (schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise SchemaError("no 'rocketid' metadata; expected a table written by rocketid", file=path)
    try:
        meta = json.loads(raw)
    except json.JSONDecodeError:
        raise SchemaError("the 'rocketid' metadata is not valid JSON", file=path) from None
    return meta


def read_table(path, schema_name: str):
    """Read a contract table, check its schema and version, and return (pandas frame, metadata)."""
    import pandas  # noqa: F401  (imported here: it costs a command 0.4 s, and identify reads without it)

    table, _, meta = _read_checked(path, schema_name)
    return table.to_pandas(), meta


def read_columns(path, schema_name: str) -> tuple[dict, dict]:
    """As :func:`read_table`, but return the columns as a dict of numpy arrays (name -> (K,)),
    without pandas."""
    _, columns, meta = _read_checked(path, schema_name)
    return columns, meta


_NUMPY_TYPES = {"double": np.float64, "float": np.float32, "int64": np.int64, "int32": np.int32, "int16": np.int16,
                "int8": np.int8, "uint64": np.uint64, "uint32": np.uint32, "uint16": np.uint16, "uint8": np.uint8}


def _column(chunked):
    """A numeric Arrow column as a numpy array read from its buffers, nulls as NaN (pyarrow's
    own to_numpy imports pandas, 0.4-0.5 s of a command); any other type through to_numpy."""
    kind = chunked.type
    dtype = _NUMPY_TYPES.get(str(kind))
    if dtype is None:
        return chunked.to_numpy()
    width = kind.bit_width // 8
    parts = []
    for arr in chunked.chunks:
        if len(arr) == 0:
            continue
        validity, data = arr.buffers()[:2]
        values = np.frombuffer(data, dtype=dtype, count=len(arr), offset=arr.offset * width)
        if arr.null_count:
            bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")[arr.offset:arr.offset + len(arr)]
            values = np.where(bits.astype(bool), values, np.nan)
        parts.append(values)
    if not parts:
        return np.empty(0, dtype=dtype)
    return np.concatenate(parts) if len(parts) > 1 else parts[0].copy()


def _read_checked(path, schema_name: str):
    """The Arrow table, its columns as numpy arrays and the metadata of a contract table whose
    schema, version and columns have been checked."""
    expected = load_schema(schema_name)
    meta = read_metadata(path)
    tag = meta.get("schema")
    try:
        name, major, _ = parse_tag(tag)
    except (ValueError, TypeError):
        raise SchemaError(f"metadata 'schema' is {tag!r}; expected '{expected.tag}'", file=path) from None
    if name != expected.name:
        raise SchemaError(f"this is {_article(name)} {name} table ({tag}); expected {_article(expected.name)} {expected.name} table "
                          f"({expected.tag})", file=path)
    if major > expected.major:
        raise SchemaError(
            f"schema {tag} is newer than this rocketid reads ({expected.tag}); upgrade rocketid", file=path
        )
    if major < expected.major:
        raise SchemaError(f"schema {tag} is older than this rocketid reads ({expected.tag}); recreate the file", file=path)
    try:
        table = pq.ParquetFile(path).read()  # (pq.read_table goes through pyarrow.dataset, which imports pandas)
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(f"cannot read the Parquet data ({str(exc).splitlines()[0][:120]})", file=path) from None
    columns = {c: _column(table.column(c)) for c in table.column_names}
    validate(columns, expected, str(path))
    return table, columns, meta


def _article(word: str) -> str:
    """Return the indefinite article for ``word``: "an identification", "a telemetry"."""
    return "an" if word[:1].lower() in "aeiou" else "a"


def refuse_overwrite(outputs, inputs) -> None:
    """Raise UsageError if any of ``outputs`` is the same file as any of ``inputs`` (the same
    path once resolved, or the same file by another name): no command overwrites its input.
    None entries are skipped."""
    from .errors import UsageError

    for out in outputs:
        if out is None:
            continue
        o = Path(out)
        for source in inputs:
            if source is None:
                continue
            i = Path(source)
            if o.resolve() == i.resolve() or (o.exists() and i.exists() and os.path.samefile(o, i)):
                raise UsageError(f"this output is also an input ({i}), which would be overwritten; choose another output path",
                                 file=o)


def check_made_from(path, meta: dict, sources: list) -> None:
    """Raise InputError unless the table at ``path`` (its metadata ``meta``) was made from each
    of ``sources`` (files): its recorded inputs must include a file with each one's SHA-256.
    A table that records no inputs is not checked."""
    recorded = meta.get("inputs") or []
    if not recorded:
        return
    digests = {r.get("sha256") for r in recorded if isinstance(r, dict)}
    for source in sources:
        if sha256_file(source) not in digests:
            names = ", ".join(str(r.get("path")) for r in recorded if isinstance(r, dict))
            raise InputError(f"was not made from {source} (it records its inputs as {names}, and none has that file's "
                             "SHA-256); give the tables of one flight", file=path)


@contextmanager
def all_or_nothing(paths, folders=()):
    """Write the files ``paths`` and the folders ``folders`` as one: a file path that is a
    folder, or a folder that cannot be written, is refused before anything is written; those
    that exist are set aside; and if the block raises or is interrupted, what it wrote is removed
    and they are put back. None entries are skipped."""
    from .errors import InputError

    files = [Path(p) for p in paths if p is not None]
    for p in files:
        if p.is_dir():
            raise InputError("is a folder; expected the path of a file to write", file=p)
    paths = files + [Path(p) for p in folders if p is not None]
    for p in paths:
        if p.parent.is_dir() and not os.access(p.parent, os.W_OK):
            raise InputError("cannot write here: the folder is not writable; nothing was written", file=p)
    holders, aside = {}, {}
    try:
        for p in paths:
            if p.exists():
                if p.parent not in holders:
                    holders[p.parent] = Path(tempfile.mkdtemp(dir=p.parent, prefix=".earlier-"))
                aside[p] = holders[p.parent] / p.name
                os.replace(p, aside[p])
        yield
        interrupt.check()  # an interrupt that something swallowed still undoes the block
    except BaseException:
        for p in paths:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            elif p.exists() or p.is_symlink():
                p.unlink()
        for p, kept in aside.items():
            os.replace(kept, p)
        raise
    finally:
        for holder in holders.values():
            shutil.rmtree(holder, ignore_errors=True)
