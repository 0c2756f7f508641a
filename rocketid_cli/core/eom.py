"""The longitudinal equations of motion (paper eqs. 1-3, as corrected in docs/contract.md).

State ``x`` has shape ``(..., 5)`` with columns, in SI units,

    h      altitude above the launch site (m)
    V      airspeed (m/s)
    phi    pitch angle from the local horizontal, nose up positive (rad)
    alpha  angle of attack (rad)
    omega  pitch rate omega_z (rad/s)

and the flight-path angle is gamma = phi - alpha. With r = R_e + site + h,

    dh/dt     = V sin(gamma)
    dV/dt     = (T cos(alpha) - D)/m - g sin(gamma)
    dphi/dt   = omega
    dalpha/dt = omega - (L + T sin(alpha))/(m V) - (V/r - g/V) cos(gamma)
    domega/dt = M_z / I_z

with D = q S C_d, L = q S C_l, M_z = q S L_ref C_m and q = rho V² / 2. The thrust T
acts along the body axis (zero in unpowered flight). The accelerometers read the
specific force (gravity excluded) in body axes:

    a_x = (T + L sin(alpha) - D cos(alpha)) / m
    a_y = (L cos(alpha) + D sin(alpha)) / m
"""

from __future__ import annotations

import numpy as np

from .atmosphere import air
from .earth import R_EARTH, gravity_point
from .jit import kernel

H, V, PHI, ALPHA, OMEGA = range(5)
MIN_SPEED = 1.0  # m/s: a speed below this is held here in the equations (no division by ~0)


def dynamic_pressure(altitude, velocity, site_altitude=0.0, dtemp=0.0):
    """Return q = rho(h) V² / 2 (Pa) for altitude above the site (m) and airspeed (m/s), in air
    ``dtemp`` K warmer than the standard atmosphere."""
    return 0.5 * air(altitude, site_altitude, dtemp)[2] * np.asarray(velocity) ** 2


def air_data(altitude, velocity, site_altitude=0.0, dtemp=0.0):
    """Return (dynamic pressure Pa, Mach number) in one atmosphere evaluation."""
    _, _, rho, sound = air(altitude, site_altitude, dtemp)
    v = np.asarray(velocity)
    return 0.5 * rho * v**2, v / sound


def loads(q, cl, cd, cm, reference_area, reference_length):
    """Return (lift N, drag N, pitching moment N m) from coefficients (paper eq. 2)."""
    qs = q * reference_area
    return qs * cl, qs * cd, qs * reference_length * cm


def derivatives(h, v, phi, alpha, omega, tangential, normal, moment, mass, inertia, site_altitude):
    """Return (dh, dV, dphi, dalpha, domega)/dt (module docstring); inputs broadcast.

    ``tangential`` = T cos(alpha) - D is the force along the velocity and ``normal`` =
    L + T sin(alpha) the force across it (N), so that unpowered flight, the filter's case,
    costs no trigonometry of alpha. Compiled as :data:`derivatives_point` for the kernels.
    """
    gamma = phi - alpha
    g = gravity_point(h + site_altitude)
    r = R_EARTH + site_altitude + h
    sin_g, cos_g = np.sin(gamma), np.cos(gamma)
    dh = v * sin_g
    dv = tangential / mass - g * sin_g
    dalpha = omega - normal / (mass * v) - (v / r - g / v) * cos_g
    domega = moment / inertia
    return dh, dv, omega, dalpha, domega


derivatives_point = kernel(derivatives)


def point_mass(h, v, gamma, lift, drag, mass, site_altitude):
    """Return (dh, dV, dgamma)/dt of a point mass with lift and drag and no thrust:

        dh/dt = V sin(gamma),  dV/dt = -D/m - g sin(gamma),  dgamma/dt = L/(m V) - (g/V - V/r) cos(gamma)

    (the drag model's equations with L = 0, and reconstruct's attitude mode). Compiled as
    :data:`point_mass_point`.
    """
    g = gravity_point(h + site_altitude)
    r = R_EARTH + site_altitude + h
    return v * np.sin(gamma), -drag / mass - g * np.sin(gamma), lift / (mass * v) - (g / v - v / r) * np.cos(gamma)


point_mass_point = kernel(point_mass)


def rhs(x, lift, drag, moment, thrust, mass, inertia, site_altitude=0.0):
    """Return dx/dt, shape like ``x`` (..., 5), for the given loads (module docstring)."""
    alpha = x[..., ALPHA]
    d = derivatives(x[..., H], x[..., V], x[..., PHI], alpha, x[..., OMEGA], thrust * np.cos(alpha) - drag,
                    lift + thrust * np.sin(alpha), moment, mass, inertia, site_altitude)
    return np.stack(np.broadcast_arrays(*d), axis=-1)


def specific_force(alpha, lift, drag, thrust, mass):
    """Return the body-axis specific force (a_x, a_y) in m/s² (paper eq. 3, plus thrust)."""
    sin_a, cos_a = np.sin(alpha), np.cos(alpha)
    ax = (thrust + lift * sin_a - drag * cos_a) / mass
    ay = (lift * cos_a + drag * sin_a) / mass
    return ax, ay


specific_force_point = kernel(specific_force)
