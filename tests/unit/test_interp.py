import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.interpolate import RegularGridInterpolator

from rocketid_cli.core.interp import multilinear

AXES = (np.array([0.0, 0.3, 0.5, 1.0]), np.array([-0.2, 0.0, 0.1, 0.3]), np.array([-0.1, 0.2]))


def test_matches_scipy_inside_and_holds_at_edges():
    rng = np.random.default_rng(0)
    values = rng.random((4, 4, 2, 3))
    pts = (rng.uniform(-0.5, 1.5, 200), rng.uniform(-0.4, 0.5, 200), rng.uniform(-0.3, 0.4, 200))
    clipped = np.column_stack([np.clip(p, a[0], a[-1]) for p, a in zip(pts, AXES)])
    ref = np.stack([RegularGridInterpolator(AXES, values[..., k])(clipped) for k in range(3)], axis=-1)
    np.testing.assert_allclose(multilinear(AXES, values, pts), ref, rtol=0, atol=1e-14)


@settings(max_examples=50, deadline=None)  # the first example may load or compile the kernel
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_reproduces_a_linear_function_exactly(c0, c1, c2, c3):
    grid = np.meshgrid(*AXES, indexing="ij")
    values = (c0 + c1 * grid[0] + c2 * grid[1] + c3 * grid[2])[..., None]
    rng = np.random.default_rng(1)
    pts = [rng.uniform(a[0], a[-1], 20) for a in AXES]
    expected = c0 + c1 * pts[0] + c2 * pts[1] + c3 * pts[2]
    np.testing.assert_allclose(multilinear(AXES, values, pts)[..., 0], expected, atol=1e-12)


def test_single_point_axis_means_no_dependence():
    axes = (np.array([0.0, 1.0]), np.zeros(1), np.zeros(1))
    values = np.array([1.0, 3.0]).reshape(2, 1, 1, 1)
    out = multilinear(axes, values, (np.array([0.25, 0.5]), np.array([0.7, -3.0]), 0.0))
    np.testing.assert_allclose(out[:, 0], [1.5, 2.0])
