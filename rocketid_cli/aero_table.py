"""The predicted coefficient table (docs/contract.md, "Vehicle file"): a CSV on a mach x alpha x elevator grid.

Grid columns: ``mach`` (required) and optionally ``alpha`` and ``elevator`` (rad); a
missing grid column means no dependence. Value columns: any of ``cd``, ``cl``, ``cm``,
``cm_q``; a missing one is zero. The grid must be complete (every combination exactly
once). Values between grid points are interpolated linearly; outside the grid they are
held at the edge, and :meth:`AeroTable.range_warnings` says so.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .core.interp import grid_data, interpolate_point, multilinear, strides_of
from .errors import VehicleError, read_text

GRID_COLUMNS = ("mach", "alpha", "elevator")
VALUE_COLUMNS = ("cd", "cl", "cm", "cm_q")
_UNITS = {"mach": "", "alpha": " rad", "elevator": " rad"}


@dataclass(frozen=True, eq=False)
class AeroTable:
    """A validated coefficient table; ``values`` has shape (n_mach, n_alpha, n_elevator, 4)."""

    source: str
    axes: tuple  # three increasing arrays (length 1 where the table has no such column)
    values: np.ndarray  # last axis: cd, cl, cm, cm_q
    present: tuple  # grid columns present in the file
    text: str  # the CSV as read, for embedding in metadata

    def __call__(self, mach, alpha, elevator):
        """Return (..., 4) coefficients (cd, cl, cm, cm_q) at the given points."""
        return multilinear(self.axes, self.values, (mach, alpha, elevator))

    @cached_property
    def _grid(self):
        grid, sizes, flat = grid_data(self.axes, self.values)
        return grid, sizes, strides_of(sizes), flat

    def point(self, mach: float, alpha: float, elevator: float) -> np.ndarray:
        """Return (4,) coefficients (cd, cl, cm, cm_q) at one point: the same interpolation as
        calling the table, without re-flattening the grid for each call (an integrator's
        inner loop)."""
        grid, sizes, strides, flat = self._grid
        out = np.empty(flat.shape[1])
        interpolate_point(grid, sizes, strides, flat, np.array([mach, alpha, elevator], dtype=float), out)
        return out

    def range_warnings(self, mach, alpha, elevator) -> list[str]:
        """Return a warning for each grid column whose range the inputs leave."""
        out = []
        for name, axis, x in zip(GRID_COLUMNS, self.axes, (mach, alpha, elevator)):
            if name not in self.present or len(axis) < 2:
                continue
            x = np.asarray(x, dtype=float)
            x = x[np.isfinite(x)]
            if x.size == 0:
                continue
            lo, hi = float(x.min()), float(x.max())
            if lo < axis[0] or hi > axis[-1]:
                out.append(
                    f"{self.source}: {name} ranged {lo:.3g} to {hi:.3g}{_UNITS[name]}, outside the table's "
                    f"{axis[0]:.3g} to {axis[-1]:.3g}; coefficients were held at the edge"
                )
        return out


def load_aero_table(path) -> AeroTable:
    """Read and validate a coefficient table CSV from ``path``."""
    return parse_aero_table(read_text(path, "coefficient table", VehicleError), str(path))


def parse_aero_table(text: str, source: str) -> AeroTable:
    """Parse and validate coefficient-table CSV ``text``; ``source`` names it in messages."""
    rows = list(csv.reader(io.StringIO(text)))
    rows = [(i + 1, r) for i, r in enumerate(rows) if r and not (len(r) == 1 and not r[0].strip())]
    if not rows:
        raise VehicleError("the coefficient table is empty; expected a header row with 'mach' and value columns", file=source)
    header_line, header = rows[0]
    header = [h.strip() for h in header]
    for name in header:
        if name not in GRID_COLUMNS + VALUE_COLUMNS:
            raise VehicleError(
                f"unknown column in the coefficient table; expected grid columns {', '.join(GRID_COLUMNS)} "
                f"and value columns {', '.join(VALUE_COLUMNS)}",
                file=source, column=name, row=header_line,
            )
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise VehicleError("column appears twice in the header", file=source, column=dup, row=header_line)
    if "mach" not in header:
        raise VehicleError("the coefficient table needs a 'mach' grid column", file=source, row=header_line)
    if not any(v in header for v in VALUE_COLUMNS):
        raise VehicleError(f"the coefficient table has no value column; expected any of {', '.join(VALUE_COLUMNS)}", file=source, row=header_line)
    if len(rows) < 2:
        raise VehicleError("the coefficient table has a header but no rows", file=source)
    lines = np.array([line for line, _ in rows[1:]])
    numbers = None
    if all(len(r) == len(header) for _, r in rows[1:]):
        try:
            numbers = np.array([[float(cell) for cell in r] for _, r in rows[1:]])
        except ValueError:
            pass
    if numbers is None or not np.isfinite(numbers).all():  # find the first bad row or cell, for its message
        for line, r in rows[1:]:
            if len(r) != len(header):
                raise VehicleError(f"expected {len(header)} fields, got {len(r)}", file=source, row=line)
            for name, cell in zip(header, r):
                try:
                    v = float(cell)
                except ValueError:
                    raise VehicleError(f"expected a number, got {cell.strip()!r}", file=source, row=line, column=name) from None
                if not np.isfinite(v):
                    raise VehicleError(f"expected a finite number, got {cell.strip()!r}", file=source, row=line,
                                       column=name)
    col = {name: numbers[:, i] for i, name in enumerate(header)}
    n_rows = len(lines)
    present = tuple(g for g in GRID_COLUMNS if g in header)
    axes, index = [], []
    for g in GRID_COLUMNS:
        if g in col:
            axis, inv = np.unique(col[g], return_inverse=True)
        else:
            axis, inv = np.zeros(1), np.zeros(n_rows, dtype=int)
        axes.append(axis)
        index.append(inv.reshape(-1))
    if col["mach"].min() < 0:
        bad = int(np.argmin(col["mach"]))
        raise VehicleError("expected a Mach number >= 0", file=source, row=int(lines[bad]), column="mach")
    shape = tuple(len(a) for a in axes)
    flat = np.ravel_multi_index(tuple(index), shape)
    order = np.argsort(flat, kind="stable")  # rows of one grid point together, in the table's order
    again = np.flatnonzero(flat[order][1:] == flat[order][:-1]) + 1
    if again.size:
        k = int(order[again].min())  # the first row that repeats a grid point
        first = int(np.flatnonzero(flat == flat[k])[0])
        point = ", ".join(f"{g}={col[g][k]:g}" for g in present)
        raise VehicleError(f"grid point ({point}) appears again (first at row {lines[first]})", file=source,
                           row=int(lines[k]))
    seen = np.zeros(int(np.prod(shape)), dtype=bool)
    seen[flat] = True
    values = np.zeros((seen.size, len(VALUE_COLUMNS)))
    for j, name in enumerate(VALUE_COLUMNS):
        if name in col:
            values[flat, j] = col[name]
    values = values.reshape(shape + (len(VALUE_COLUMNS),))
    seen = seen.reshape(shape)
    if not seen.all():
        missing = np.argwhere(~seen)[0]
        point = ", ".join(f"{g}={axes[i][missing[i]]:g}" for i, g in enumerate(GRID_COLUMNS) if g in present)
        raise VehicleError(
            f"the grid is incomplete: no row for ({point}); expected every combination of the grid values "
            f"({' x '.join(str(len(a)) for a in axes)} rows)", file=source,
        )
    return AeroTable(source=source, axes=tuple(axes), values=values, present=present, text=text)
