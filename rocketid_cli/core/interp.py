"""Multilinear interpolation on a rectilinear grid, held at the edges.

scipy's RegularGridInterpolator does the same but costs ~100 µs a call, which the
simulator's inner loop (four calls per 5 ms step) cannot afford; this version gathers
the 2^d corners from the flattened value array directly.
"""

from __future__ import annotations

import itertools

import numpy as np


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
    sizes = [a.shape[0] for a in axes]
    strides = np.cumprod([1] + sizes[:0:-1])[::-1]
    flat = values.reshape(-1, values.shape[-1])
    base = 0
    lows, highs, steps = [], [], []
    for axis, x, n, stride in zip(axes, points, sizes, strides):
        if n == 1:
            continue
        xc = np.minimum(np.maximum(np.asarray(x, dtype=float), axis[0]), axis[-1])
        i = np.minimum(np.searchsorted(axis, xc, side="right") - 1, n - 2)
        w = (xc - axis[i]) / (axis[i + 1] - axis[i])
        base = base + i * stride
        lows.append(1.0 - w)
        highs.append(w)
        steps.append(stride)
    if not steps:
        shape = np.broadcast_shapes(*(np.shape(x) for x in points))
        return np.broadcast_to(flat[0], shape + flat.shape[-1:]).copy()
    out = 0.0
    for corner in itertools.product((0, 1), repeat=len(steps)):
        weight = 1.0
        offset = 0
        for c, lo, hi, step in zip(corner, lows, highs, steps):
            weight = weight * (hi if c else lo)
            offset += c * step
        out = out + np.asarray(weight)[..., None] * flat[base + offset]
    shape = np.broadcast_shapes(*(np.shape(x) for x in points))
    return np.broadcast_to(out, shape + flat.shape[-1:]).copy() if np.shape(out)[:-1] != shape else out
