"""Coefficient models (paper eq. 4) and the parameter names of the contract.

    C_l = C_l^alpha alpha + C_l^de de                          (full)
    C_l = C_l^alpha* alpha,  C_l^alpha* = C_l^alpha - C_l^de/2  (lumped, paper eq. 11)
    C_d = C_d0 + C_d^alpha2 alpha²
    C_m = C_m^alpha alpha + C_m^de de + C_m^q omega L_ref / V

Parameter arrays have shape ``(..., n_params)`` in the order of the name tuples below.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

FULL = ("cl_alpha", "cl_delta_e", "cd0", "cd_alpha2", "cm_alpha", "cm_delta_e", "cm_q")
LUMPED = ("cl_alpha_star", "cd0", "cd_alpha2", "cm_alpha", "cm_delta_e", "cm_q")
DRAG = ("cd0",)
ALL_PARAMETERS = FULL + ("cl_alpha_star",)


def damped_moment(cm, cm_q, pitch_rate, velocity, reference_length):
    """Return C_m + C_m^q omega_z L_ref / V: a moment coefficient with its pitch damping."""
    return cm + cm_q * pitch_rate * reference_length / velocity


damped_moment_point = kernel(damped_moment)


def coefficients(cl_alpha, cl_delta_e, cd0, cd_alpha2, cm_alpha, cm_delta_e, cm_q, alpha, elevator, pitch_rate, velocity,
                 reference_length):
    """Return (cl, cd, cm) of eq. 4 (the full model; the lumped one is cl_delta_e = 0 with
    cl_alpha = cl_alpha*). Inputs broadcast; compiled as :data:`coefficients_point`."""
    cl = cl_alpha * alpha + cl_delta_e * elevator
    cd = cd0 + cd_alpha2 * alpha**2
    cm = damped_moment_point(cm_alpha * alpha + cm_delta_e * elevator, cm_q, pitch_rate, velocity, reference_length)
    return cl, cd, cm


coefficients_point = kernel(coefficients)


def full_coefficients(p, alpha, elevator, pitch_rate, velocity, reference_length):
    """Return (cl, cd, cm) of the full model for parameters ``p`` (..., 7)."""
    return coefficients(*(p[..., j] for j in range(7)), alpha, elevator, pitch_rate, velocity, reference_length)


def fit_full_model(cl, cd, cm, alpha, elevator, pitch_rate, velocity, reference_length, mach=None, mach_degree=3):
    """Least-squares fit of the full model's seven parameters to coefficient histories.

    This is the paper's reference value (§4.1: "the result of the least squares fitting
    of aerodynamic force according to equation (4)"). Returns an array of 7 in FULL order.

    With ``mach``, the drag fit lets C_d0 follow the Mach number, as the filter's random walk
    lets it: C_d = P(M) + C_d^alpha2 alpha², P a polynomial of ``mach_degree``, and the C_d0
    returned is the mean of P over the samples. C_d0 is the drag model's intercept, so with a
    constant C_d0 its Mach trend lands on the only other regressor, alpha², wherever alpha
    trends with the speed: on the simulated coasts that trend is ten times the alpha² term,
    and puts C_d^alpha2 at 3.1-3.7 against the table's 1.8. Lift and moment have no
    intercept: there a Mach-dependent slope only averages, and their fits stay constant.
    """
    wq = pitch_rate * reference_length / velocity
    lift = np.linalg.lstsq(np.column_stack([alpha, elevator]), cl, rcond=None)[0]
    if mach is None:
        drag = np.linalg.lstsq(np.column_stack([np.ones_like(alpha), alpha**2]), cd, rcond=None)[0]
    else:
        mach = np.asarray(mach, dtype=float)
        x = (mach - mach.mean()) / max(float(np.ptp(mach)), 1e-6)
        basis = np.column_stack([x**k for k in range(mach_degree + 1)])
        coef = np.linalg.lstsq(np.column_stack([basis, alpha**2]), cd, rcond=None)[0]
        drag = np.array([float(np.mean(basis @ coef[:-1])), coef[-1]])
    moment = np.linalg.lstsq(np.column_stack([alpha, elevator, wq]), cm, rcond=None)[0]
    return np.concatenate([lift, drag, moment])
