"""The start-up module's argument check (core/jit.py): a compiled export is called only with
exactly the types it was built for, as numba would type them; anything else goes to numba."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rocketid_cli.core.jit import flat_arguments


class Pair(NamedTuple):
    a: np.ndarray
    b: float


ARRAY = ["array", "<f8", 1, "C", False]
SPECS = [["int64"], ["float64"], ["boolean"], ARRAY, ["tuple", "Pair", [ARRAY, ["float64"]]]]


def test_arguments_that_fit_are_spread_into_the_named_tuples_fields():
    x = np.zeros(3)
    flat = flat_arguments(SPECS, (1, 2.0, True, x, Pair(x, 0.5)))
    assert flat is not None and len(flat) == 6 and flat[4] is x and flat[5] == 0.5
    assert flat_arguments(SPECS, (np.int64(1), np.float64(2.0), np.bool_(True), x, Pair(x, 0.5))) is not None


def test_anything_numba_would_type_otherwise_does_not_fit():
    x = np.zeros(6)
    good = [1, 2.0, True, x, Pair(x, 0.5)]
    for i, bad in [(0, 1.0), (0, True), (1, 1), (2, 1), (3, x[::2]), (3, x.astype(np.float32)), (3, x.reshape(2, 3)),
                   (3, x.astype(">f8")), (3, [0.0, 1.0]), (4, (x, 0.5)), (4, Pair(x[::2], 0.5)), (4, Pair(x, 1))]:
        args = list(good)
        args[i] = bad
        assert flat_arguments(SPECS, tuple(args)) is None, (i, bad)
    frozen = x.copy()
    frozen.flags.writeable = False
    assert flat_arguments(SPECS, (1, 2.0, True, frozen, Pair(x, 0.5))) is None
    assert flat_arguments(SPECS, (1, 2.0, True, x)) is None


def test_an_any_layout_array_takes_strided_arrays():
    x = np.zeros(6)
    assert flat_arguments([["array", "<f8", 1, "A", False]], (x[::2],)) is not None
