"""The unscented Kalman filter as pure functions from (x, P) to (x, P) (paper eqs. 5-8).

Scaled sigma points (Merwe): with n states and lambda = alpha² (n + kappa) - n,

    chi_0 = x,  chi_i = x + [sqrt((n + lambda) P)]_i,  chi_{n+i} = x - [sqrt((n + lambda) P)]_i
    Wm_0 = lambda / (n + lambda),  Wc_0 = Wm_0 + 1 - alpha² + beta,  Wm_i = Wc_i = 1 / (2 (n + lambda))

where [.]_i is the i-th column of the lower Cholesky factor (the rows of filterpy's upper
factor: the same points in the same order). The time update propagates every sigma point
through ``fx`` in one call on an ``(2n+1, n)`` array; the measurement update solves with the innovation
covariance rather than inverting it. Between the two, the sigma points are redrawn from
the predicted (x̄, P̄), so that the update sees the process noise Q (filterpy 1.4.5 and
later do the same); on a linear model this is exactly the linear Kalman filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Weights:
    """Sigma-point weights and scaling for n states."""

    n: int
    lam: float
    wm: np.ndarray  # (2n+1,)
    wc: np.ndarray  # (2n+1,)


def weights(n: int, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0) -> Weights:
    """Return the scaled sigma-point weights for ``n`` states."""
    lam = alpha**2 * (n + kappa) - n
    c = 0.5 / (n + lam)
    wm = np.full(2 * n + 1, c)
    wc = np.full(2 * n + 1, c)
    wm[0] = lam / (n + lam)
    wc[0] = lam / (n + lam) + (1.0 - alpha**2 + beta)
    return Weights(n=n, lam=lam, wm=wm, wc=wc)


def symmetrise(P):
    """Return (P + Pᵀ)/2."""
    return 0.5 * (P + P.T)


def cholesky_repaired(P, repairs: list | None = None, where: str = ""):
    """Return the lower Cholesky factor of P, repairing P if it is not positive definite.

    Repairs, in order: symmetrise; add jitter growing from 1e-12 x trace; clip negative
    eigenvalues. Each repair is appended to ``repairs`` (with ``where``). Raises
    ``np.linalg.LinAlgError`` if P has a non-finite entry.
    """
    try:
        return np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        pass
    if not np.isfinite(P).all():
        raise np.linalg.LinAlgError(f"covariance has non-finite entries{where}")
    S = symmetrise(P)
    scale = max(float(np.trace(S)) / S.shape[0], 1e-300)
    for k in range(6):
        jitter = scale * 10.0 ** (-12 + 2 * k)
        try:
            L = np.linalg.cholesky(S + jitter * np.eye(S.shape[0]))
            if repairs is not None:
                repairs.append(f"jitter {jitter:.3g}{where}")
            return L
        except np.linalg.LinAlgError:
            continue
    vals, vecs = np.linalg.eigh(S)
    floor = scale * 1e-9
    fixed = (vecs * np.maximum(vals, floor)) @ vecs.T
    if repairs is not None:
        repairs.append(f"eigenvalues clipped at {floor:.3g}{where}")
    return np.linalg.cholesky(symmetrise(fixed))


def sigma_points(x, P, w: Weights, repairs=None, where=""):
    """Return the 2n+1 sigma points of (x, P), shape (2n+1, n)."""
    L = cholesky_repaired((w.n + w.lam) * P, repairs, where)
    return np.concatenate([x[None, :], x[None, :] + L.T, x[None, :] - L.T], axis=0)


def unscented_transform(sigmas, w: Weights, noise_cov=None):
    """Return (mean, covariance) of transformed sigma points (m-dimensional), plus noise."""
    mean = w.wm @ sigmas
    d = sigmas - mean
    cov = (d.T * w.wc) @ d
    if noise_cov is not None:
        cov = cov + noise_cov
    return mean, cov


def predict(x, P, fx, Q, w: Weights, repairs=None, where=""):
    """Time update: return (x̄, P̄). ``fx`` maps (2n+1, n) -> (2n+1, n)."""
    sigmas_f = fx(sigma_points(x, P, w, repairs, where))
    xp, Pp = unscented_transform(sigmas_f, w, Q)
    return xp, Pp


@dataclass
class Update:
    x: np.ndarray
    P: np.ndarray
    innovation: np.ndarray  # (m,) z - z̄
    S: np.ndarray  # (m, m) innovation covariance
    nis: float  # yᵀ S⁻¹ y


def update(xp, Pp, z, hx, R, w: Weights, repairs=None, where=""):
    """Measurement update of the prediction (xp, Pp), on sigma points redrawn from it.

    ``hx`` maps (2n+1, n) -> (2n+1, m); ``z`` is (m,); ``R`` is (m, m).
    """
    sigmas_f = sigma_points(xp, Pp, w, repairs, where)
    zs = hx(sigmas_f)
    zbar, S = unscented_transform(zs, w, R)
    Pxz = ((sigmas_f - xp).T * w.wc) @ (zs - zbar)
    y = z - zbar
    K = np.linalg.solve(S.T, Pxz.T).T  # K = Pxz S⁻¹ without forming S⁻¹
    x = xp + K @ y
    P = symmetrise(Pp - K @ S @ K.T)
    nis = float(y @ np.linalg.solve(S, y))
    return Update(x=x, P=P, innovation=y, S=S, nis=nis)
