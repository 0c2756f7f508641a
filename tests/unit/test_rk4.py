import numpy as np

from rocketid_cli.core.rk4 import rk4_integrate, rk4_step


def _oscillator(t, x):
    return np.stack([x[..., 1], -x[..., 0]], axis=-1)


def test_rk4_converges_at_fourth_order():
    # x'' = -x from (1, 0): exact x(t) = cos t. Halving the step cuts the error 16-fold.
    errors = []
    for n in (20, 40, 80, 160):
        x = rk4_integrate(_oscillator, 0.0, np.array([1.0, 0.0]), 2.0 / n, n)
        errors.append(abs(x[0] - np.cos(2.0)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.15), f"expected observed orders near 4, got {orders}"


def test_rk4_is_vectorised_over_leading_axes():
    x0 = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, -1.0]])
    batch = rk4_step(_oscillator, 0.0, x0, 0.1)
    single = np.array([rk4_step(_oscillator, 0.0, x, 0.1) for x in x0])
    np.testing.assert_array_equal(batch, single)
