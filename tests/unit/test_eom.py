import numpy as np
import pytest

from rocketid_cli.core import aero, eom
from rocketid_cli.core.rk4 import rk4_integrate

G = 9.80665


def _ballistic(monkeypatch=None):
    zero = 0.0

    def f(t, x):
        return eom.rhs(x, zero, zero, zero, zero, 10.0, 1.0)

    v0, gamma0 = 120.0, np.radians(60.0)
    x0 = np.array([0.0, v0, gamma0, 0.0, 0.0])
    return f, x0, v0, gamma0


def _analytic(t, v0, gamma0):
    vx, vy = v0 * np.cos(gamma0), v0 * np.sin(gamma0) - G * t
    return v0 * np.sin(gamma0) * t - 0.5 * G * t**2, np.hypot(vx, vy), np.arctan2(vy, vx)


def test_no_drag_no_thrust_matches_the_flat_earth_ballistic_solution(monkeypatch):
    # With constant g and an infinite Earth radius the equations are the textbook ballistic
    # arc; RK4 at 10 ms should match it to well under a millimetre.
    monkeypatch.setattr(eom, "gravity_point", lambda h: np.full(np.shape(h), G))  # the plain (uncompiled) path
    monkeypatch.setattr(eom, "R_EARTH", 1e15)
    f, x0, v0, gamma0 = _ballistic()
    for t_end in (5.0, 10.0, 20.0):
        x = rk4_integrate(f, 0.0, x0, 0.01, int(round(t_end / 0.01)))
        h, v, gamma = _analytic(t_end, v0, gamma0)
        assert x[eom.H] == pytest.approx(h, abs=1e-6)
        assert x[eom.V] == pytest.approx(v, abs=1e-8)
        assert x[eom.PHI] - x[eom.ALPHA] == pytest.approx(gamma, abs=1e-9)
        assert x[eom.PHI] == gamma0  # no moment: the attitude does not change


def test_real_gravity_and_curvature_stay_close_to_the_ballistic_arc():
    # The altitude-dependent g and the V/r term move a 20 s, 500 m arc by under a metre.
    f, x0, v0, gamma0 = _ballistic()
    x = rk4_integrate(f, 0.0, x0, 0.01, 2000)
    h, v, _ = _analytic(20.0, v0, gamma0)
    assert abs(x[eom.H] - h) < 1.0, f"expected within 1 m of the flat-earth arc, got {x[eom.H] - h:.3f} m"
    assert x[eom.H] > h  # weaker gravity aloft carries it higher


def test_rhs_is_vectorised_over_sigma_points():
    rng = np.random.default_rng(2)
    x = np.column_stack([rng.uniform(0, 2000, 25), rng.uniform(50, 250, 25), rng.uniform(0, 1.4, 25),
                         rng.uniform(-0.1, 0.1, 25), rng.uniform(-0.2, 0.2, 25)])
    lift, drag, moment = rng.normal(size=(3, 25))
    batch = eom.rhs(x, lift, drag, moment, 0.0, 12.0, 2.5)
    single = np.array([eom.rhs(x[i], lift[i], drag[i], moment[i], 0.0, 12.0, 2.5) for i in range(25)])
    np.testing.assert_allclose(batch, single, rtol=1e-15)


def test_specific_force_resolves_lift_and_drag_into_body_axes():
    # At alpha = 0 the accelerometer sees -D/m along the nose and L/m across it.
    ax, ay = eom.specific_force(0.0, 30.0, 12.0, 0.0, 12.0)
    assert (ax, ay) == (pytest.approx(-1.0), pytest.approx(2.5))
    # At alpha = 90 deg the roles swap: lift along the nose, drag across it.
    ax, ay = eom.specific_force(np.pi / 2, 30.0, 12.0, 0.0, 12.0)
    assert (ax, ay) == (pytest.approx(2.5), pytest.approx(1.0))


def test_full_model_and_least_squares_fit_recover_linear_coefficients():
    rng = np.random.default_rng(3)
    n = 200
    alpha, de = rng.normal(0, 0.05, n), rng.normal(0, 0.03, n)
    omega, v = rng.normal(0, 0.2, n), rng.uniform(60, 200, n)
    p = np.array([10.0, 6.0, 0.4, 1.8, -1.3, -2.6, -8.0])
    cl, cd, cm = aero.full_coefficients(p, alpha, de, omega, v, 1.6)
    np.testing.assert_allclose(aero.fit_full_model(cl, cd, cm, alpha, de, omega, v, 1.6), p, rtol=1e-10)


def test_drag_fit_lets_cd0_follow_mach_and_keeps_the_alpha_term():
    # A coast: the speed falls, alpha grows with it, and C_d0 has a Mach trend. A constant C_d0
    # puts that trend on alpha²; the Mach polynomial keeps cd_alpha2 at its value.
    rng = np.random.default_rng(4)
    n = 400
    mach = np.linspace(0.5, 0.2, n)
    alpha = (0.5 - mach) * 0.2 + rng.normal(0, 0.01, n)
    cd0 = 0.39 + 0.1 * (mach - 0.4) ** 2 - 0.02 * (mach - 0.4)
    cd = cd0 + 1.8 * alpha**2
    zeros, v = np.zeros(n), np.full(n, 100.0)
    constant = aero.fit_full_model(zeros, cd, zeros, alpha, zeros, zeros, v, 1.6)
    tracked = aero.fit_full_model(zeros, cd, zeros, alpha, zeros, zeros, v, 1.6, mach=mach)
    assert abs(constant[3] / 1.8 - 1) > 0.2
    assert tracked[3] == pytest.approx(1.8, rel=1e-6)
    assert tracked[2] == pytest.approx(np.mean(cd0), rel=1e-9)
