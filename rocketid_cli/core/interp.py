"""Multilinear interpolation on a rectilinear grid, held at the edges.

scipy's RegularGridInterpolator does the same but costs ~100 µs a call, which the
simulator's inner loop (four calls per 5 ms step) cannot afford; this version is a
compiled loop over the points that gathers the 2^d corners from the flattened values.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel


@kernel
def _interpolate(grid, sizes, flat, points):
    """``grid``: the axes end to end; ``sizes``: each axis's length; ``flat``: values (prod(sizes), k);
    ``points``: (N, d). Returns (N, k)."""
    n_points, d = points.shape
    k = flat.shape[1]
    out = np.zeros((n_points, k))
    strides = np.ones(d, dtype=np.int64)
    for j in range(d - 2, -1, -1):
        strides[j] = strides[j + 1] * sizes[j + 1]
    w = np.empty(d)  # the weight of the upper corner along each axis that varies
    steps = np.empty(d, dtype=np.int64)
    for p in range(n_points):
        base = 0
        start = 0
        active = 0
        for j in range(d):
            n = sizes[j]
            if n > 1:  # an axis of length 1 adds no corner: no dependence on it
                x = min(max(points[p, j], grid[start]), grid[start + n - 1])
                i = 0
                while i < n - 2 and grid[start + i + 1] <= x:
                    i += 1
                w[active] = (x - grid[start + i]) / (grid[start + i + 1] - grid[start + i])
                steps[active] = strides[j]
                base += i * strides[j]
                active += 1
            start += n
        for corner in range(1 << active):  # the first axis is the most significant bit
            weight = 1.0
            offset = 0
            for j in range(active):
                if (corner >> (active - 1 - j)) & 1:
                    weight = weight * w[j]
                    offset += steps[j]
                else:
                    weight = weight * (1.0 - w[j])
            for c in range(k):
                out[p, c] += weight * flat[base + offset, c]
    return out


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
    grid = np.ascontiguousarray(np.concatenate([np.asarray(a, dtype=float) for a in axes]))
    sizes = np.array([len(a) for a in axes], dtype=np.int64)
    flat = np.ascontiguousarray(values.reshape(-1, values.shape[-1]), dtype=float)
    return _interpolate(grid, sizes, flat, stacked).reshape(shape + flat.shape[-1:])
