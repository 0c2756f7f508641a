"""Multilinear interpolation on a rectilinear grid, held at the edges.

scipy's RegularGridInterpolator does the same but costs ~100 µs a call, which the
simulator's inner loop (four calls per 5 ms step) cannot afford; this version is a
compiled loop over the points that gathers the 2^d corners from the flattened values.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel


@kernel
def strides_of(sizes):
    """Row-major strides of a grid with axis lengths ``sizes``."""
    d = sizes.size
    strides = np.ones(d, dtype=np.int64)
    for j in range(d - 2, -1, -1):
        strides[j] = strides[j + 1] * sizes[j + 1]
    return strides


@kernel
def interpolate_point(grid, sizes, strides, flat, x, out):
    """Fill ``out`` (k,) with the values at the point ``x`` (d,). ``grid``: the axes end to
    end; ``sizes``: each axis's length; ``flat``: the values, (prod(sizes), k)."""
    d = sizes.size
    w = np.empty(d)  # the weight of the upper corner along each axis that varies
    steps = np.empty(d, dtype=np.int64)
    base = 0
    start = 0
    active = 0
    for j in range(d):
        n = sizes[j]
        if n > 1:  # an axis of length 1 adds no corner: no dependence on it
            xc = min(max(x[j], grid[start]), grid[start + n - 1])
            i = 0
            while i < n - 2 and grid[start + i + 1] <= xc:
                i += 1
            w[active] = (xc - grid[start + i]) / (grid[start + i + 1] - grid[start + i])
            steps[active] = strides[j]
            base += i * strides[j]
            active += 1
        start += n
    out[:] = 0.0
    for corner in range(1 << active):  # the first axis is the most significant bit
        weight = 1.0
        offset = 0
        for j in range(active):
            if (corner >> (active - 1 - j)) & 1:
                weight = weight * w[j]
                offset += steps[j]
            else:
                weight = weight * (1.0 - w[j])
        for c in range(out.size):
            out[c] += weight * flat[base + offset, c]


@kernel
def _interpolate(grid, sizes, flat, points):
    strides = strides_of(sizes)
    out = np.zeros((points.shape[0], flat.shape[1]))
    for p in range(points.shape[0]):
        interpolate_point(grid, sizes, strides, flat, points[p], out[p])
    return out


def grid_data(axes, values):
    """Return (grid, sizes, flat values) of a table for the compiled interpolation."""
    grid = np.ascontiguousarray(np.concatenate([np.asarray(a, dtype=float) for a in axes]))
    sizes = np.array([len(a) for a in axes], dtype=np.int64)
    return grid, sizes, np.ascontiguousarray(values.reshape(-1, values.shape[-1]), dtype=float)


def multilinear(axes, values, points):
    """Interpolate ``values`` on the grid ``axes`` at ``points``.

    Parameters
    ----------
    axes : sequence of 1-D increasing arrays, one per grid dimension (length 1 allowed:
        no dependence on that dimension).
    values : array, shape ``(len(axes[0]), ..., len(axes[d-1]), k)``.
    points : sequence of arrays, one per dimension, broadcastable to a common shape S.
        Points outside the grid are held at the edge.

    Returns
    -------
    array, shape ``S + (k,)``.
    """
    arrays = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in points))
    shape = arrays[0].shape
    stacked = np.ascontiguousarray(np.stack([a.reshape(-1) for a in arrays], axis=1))
    grid, sizes, flat = grid_data(axes, values)
    return _interpolate(grid, sizes, flat, stacked).reshape(shape + flat.shape[-1:])
