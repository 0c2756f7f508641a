"""One exception hierarchy; the command line catches :class:`RocketidError` once.

Every error carries where it happened (file, column, row, time) so that the message
names them: ``flight.csv: row 12, column 'Alt (ft)': expected a number, got 'abc'``.
"""

from __future__ import annotations


class RocketidError(Exception):
    """Base of every error rocketid reports to the user; ``exit_code`` is the CLI's status."""

    exit_code = 2

    def __init__(self, message: str, *, file=None, column=None, row=None, time=None):
        self.file = None if file is None else str(file)
        self.column = column
        self.row = row
        self.time = time
        self.detail = message
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.row is not None:
            where.append(f"row {self.row}")
        if self.column is not None:
            where.append(f"column '{self.column}'")
        if self.time is not None:
            where.append(f"t = {self.time:.3f} s")
        prefix = f"{self.file}: " if self.file else ""
        middle = (", ".join(where) + ": ") if where else ""
        return f"{prefix}{middle}{self.detail}"


class InputError(RocketidError):
    """A file the user gave is malformed, missing, or not what the command needs."""


class VehicleError(InputError):
    """The vehicle file or its coefficient table is malformed."""


class SchemaError(InputError):
    """A table does not follow its schema, or is of another schema or a newer version."""


class UsageError(RocketidError):
    """The options given do not make sense together."""


class WorkFailed(RocketidError):
    """The work could not be done as asked (the filter diverged, a requested check failed)."""

    exit_code = 1


def read_text(path, what: str, error=InputError) -> str:
    """Return the UTF-8 text of ``path``; raise ``error`` naming the file if it is missing or unreadable.

    ``what`` names the file's role in the message ("vehicle file", "column map").
    """
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise error(f"{what} not found", file=path) from None
    except IsADirectoryError:
        raise error(f"is a folder; expected the {what}", file=path) from None
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror or exc.__class__.__name__})", file=path) from None
    try:
        return decode_text(data)
    except UnicodeDecodeError:
        raise error(f"cannot read the {what}: not UTF-8 (or UTF-16 with its byte-order mark) text", file=path) from None


def decode_text(data: bytes) -> str:
    """Return ``data`` as text: UTF-16 where it starts with a UTF-16 byte-order mark, else UTF-8
    (a UTF-8 byte-order mark, as some editors on Windows write, is dropped)."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        return data.decode("utf-16")
    return data.decode("utf-8-sig")
