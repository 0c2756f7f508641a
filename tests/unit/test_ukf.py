import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from hypothesis import given, settings, strategies as st

from rocketid_cli.core import ukf


@settings(max_examples=50, deadline=None)  # the first example may load or compile the kernels
@given(st.integers(1, 20), st.floats(1e-3, 1.0), st.floats(0.0, 3.0), st.floats(-2.0, 3.0))
def test_weights_sum_to_one(n, alpha, beta, kappa):
    if alpha**2 * (n + kappa) < 1e-6:
        return  # n + lambda near 0: no usable sigma points
    w = ukf.weights(n, alpha, beta, kappa)
    tol = 1e-12 * np.abs(w.wm).max() * (2 * n + 1)  # rounding of the large weights of a small alpha
    assert w.wm.sum() == pytest.approx(1.0, abs=tol)
    assert w.wc.sum() == pytest.approx(1.0 + 1.0 - alpha**2 + beta, abs=tol)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 6), st.integers(0, 10_000))
def test_unscented_transform_is_exact_for_linear_maps(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    P = A @ A.T + np.eye(n)
    x = rng.normal(size=n)
    F = rng.normal(size=(3, n))
    w = ukf.weights(n, 1.0, 2.0, 0.0)
    mean, cov = ukf.unscented_transform(ukf.sigma_points(x, P, w) @ F.T, w)
    np.testing.assert_allclose(mean, F @ x, atol=1e-10)
    np.testing.assert_allclose(cov, F @ P @ F.T, rtol=1e-9, atol=1e-10)


def _linear_system(n=4, m=2, seed=0):
    rng = np.random.default_rng(seed)
    F = np.eye(n) + 0.05 * rng.normal(size=(n, n))
    H = rng.normal(size=(m, n))
    Q = 0.01 * np.eye(n)
    R = 0.1 * np.eye(m)
    return F, H, Q, R, rng


def test_matches_a_linear_kalman_filter_on_a_linear_model():
    F, H, Q, R, rng = _linear_system()
    n = F.shape[0]
    w = ukf.weights(n, 1.0, 2.0, 0.0)
    x = np.zeros(n)
    P = np.eye(n)
    xk, Pk = x.copy(), P.copy()
    truth = rng.normal(size=n)
    for _ in range(50):
        truth = F @ truth + rng.multivariate_normal(np.zeros(n), Q)
        z = H @ truth + rng.multivariate_normal(np.zeros(2), R)
        xp, Pp = ukf.predict(x, P, lambda s: s @ F.T, Q, w)
        u = ukf.update(xp, Pp, z, lambda s: s @ H.T, R, w)
        x, P = u.x, u.P
        # The textbook linear Kalman filter.
        xk, Pk = F @ xk, F @ Pk @ F.T + Q
        S = H @ Pk @ H.T + R
        K = Pk @ H.T @ np.linalg.inv(S)
        xk, Pk = xk + K @ (z - H @ xk), (np.eye(n) - K @ H) @ Pk
        np.testing.assert_allclose(x, xk, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(P, Pk, rtol=1e-8, atol=1e-11)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000))
def test_covariance_stays_symmetric_positive_semidefinite(seed):
    F, H, Q, R, rng = _linear_system(seed=seed)
    n = F.shape[0]
    w = ukf.weights(n, 1.0, 2.0, 0.0)
    x, P = np.zeros(n), np.eye(n) * rng.uniform(0.1, 10)
    for _ in range(20):
        xp, Pp = ukf.predict(x, P, lambda s: np.tanh(s @ F.T), Q, w)
        u = ukf.update(xp, Pp, rng.normal(size=2), lambda s: (s @ H.T) ** 3 / 10 + s @ H.T, R, w)
        x, P = u.x, u.P
        assert np.array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > -1e-12


def test_cholesky_repair_is_recorded():
    P = np.array([[1.0, 1.0], [1.0, 1.0 - 1e-14]])  # singular to rounding
    repairs = []
    L = ukf.cholesky_repaired(P, repairs, " at t = 3.0 s")
    assert np.allclose(L @ L.T, P, atol=1e-6)
    assert repairs and repairs[0].endswith(" at t = 3.0 s")


def test_matches_filterpy_on_a_nonlinear_model():
    # A pendulum-like model, with filterpy's UKF on the same sigma points and tuning.
    n, dt = 3, 0.1

    def fx_batch(s):
        return np.stack([s[:, 0] + dt * s[:, 1], s[:, 1] - dt * s[:, 2] * np.sin(s[:, 0]), s[:, 2]], axis=1)

    def hx_batch(s):
        return np.stack([np.sin(s[:, 0]), s[:, 1] ** 2], axis=1)

    Q = np.diag([1e-4, 1e-3, 1e-5])
    R = np.diag([0.01, 0.05])
    alpha, beta, kappa = 0.5, 2.0, 1.0
    points = MerweScaledSigmaPoints(n, alpha=alpha, beta=beta, kappa=kappa)
    ref = UnscentedKalmanFilter(n, 2, dt, hx=lambda x: hx_batch(x[None])[0], fx=lambda x, dt: fx_batch(x[None])[0], points=points)
    x0, P0 = np.array([0.3, 0.0, 9.0]), np.diag([0.1, 0.1, 4.0])
    ref.x, ref.P, ref.Q, ref.R = x0.copy(), P0.copy(), Q, R
    w = ukf.weights(n, alpha, beta, kappa)
    x, P = x0.copy(), P0.copy()
    rng = np.random.default_rng(1)
    for k in range(100):
        z = np.array([np.sin(0.3 * np.cos(k * dt * 3)), 0.1]) + rng.normal(0, 0.05, 2)
        ref.predict()
        ref.update(z)
        xp, Pp = ukf.predict(x, P, fx_batch, Q, w)
        u = ukf.update(xp, Pp, z, hx_batch, R, w)
        x, P = u.x, u.P
        np.testing.assert_allclose(x, ref.x, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(P, ref.P, rtol=1e-8, atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 8), st.integers(1, 9), st.integers(0, 10_000))
def test_solve_matches_lapack(m, r, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, m)) + 0.1 * np.eye(m)
    A[0, 0] = 0.0  # a zero on the diagonal needs the row exchange
    B = rng.normal(size=(m, r))
    if abs(np.linalg.det(A)) < 1e-6:
        return
    expected = np.linalg.solve(A, B)
    scale = np.linalg.cond(A) * 1e-14 * max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(ukf.solve_k(A, B), expected, atol=scale)


def test_solve_refuses_a_singular_matrix_and_carries_a_nan():
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        ukf.solve_k(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones((2, 1)))
    assert np.isnan(ukf.solve_k(np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones((2, 1)))).any()


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 15), st.integers(0, 10_000))
def test_symmetric_eigen_matches_lapack(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    S = A + A.T
    vals, vecs = ukf.symmetric_eigen_k(S)
    np.testing.assert_allclose(np.sort(vals), np.linalg.eigvalsh(S), atol=1e-12 * np.abs(S).max() * n)
    np.testing.assert_allclose(vecs @ np.diag(vals) @ vecs.T, S, atol=1e-12 * np.abs(S).max() * n)
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(n), atol=1e-12 * n)


def test_an_indefinite_covariance_is_clipped():
    P = np.diag([1.0, -0.5, 2.0])
    P[0, 2] = P[2, 0] = 0.3
    L, kind, floor = ukf.cholesky_repair_k(P)
    assert kind == ukf.REPAIR_CLIP
    vals, vecs = np.linalg.eigh(P)
    expected = (vecs * np.maximum(vals, floor)) @ vecs.T
    np.testing.assert_allclose(L @ L.T, expected, atol=1e-12)
