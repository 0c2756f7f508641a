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

The algebra is written once, as compiled kernels (``*_k``): the identification filter's
compiled loop (:mod:`.filter`) calls them directly, and the functions below wrap them for
any Python ``fx`` and ``hx`` (the smoother, the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .jit import kernel

# Kinds of covariance repair reported by cholesky_repair_k.
REPAIR_NONE, REPAIR_JITTER, REPAIR_CLIP, REPAIR_FAILED = 0, 1, 2, -1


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


# --- compiled kernels ---------------------------------------------------------------------------

@kernel
def cholesky_k(A, L):
    """Fill ``L`` with the lower Cholesky factor of ``A`` (its lower triangle is read);
    return False, leaving ``L`` partly filled, if ``A`` is not positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:  # also catches nan
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel
def cholesky_repair_k(P):
    """Return (L, kind, amount): the lower Cholesky factor of P, repaired if need be.

    Repairs, in order: symmetrise; add jitter growing from 1e-12 x mean diagonal
    (kind REPAIR_JITTER, amount the jitter); clip the eigenvalues at 1e-9 x mean diagonal
    (REPAIR_CLIP, amount the floor). A non-finite P gives REPAIR_FAILED.
    """
    n = P.shape[0]
    L = np.zeros((n, n))
    if cholesky_k(P, L):
        return L, REPAIR_NONE, 0.0
    S = np.empty((n, n))
    trace = 0.0
    for i in range(n):
        for j in range(n):
            if not np.isfinite(P[i, j]):
                return L, REPAIR_FAILED, 0.0
            S[i, j] = 0.5 * (P[i, j] + P[j, i])
        trace += S[i, i]
    scale = max(trace / n, 1e-300)
    jittered = S.copy()
    for k in range(6):
        jitter = scale * 10.0 ** (-12 + 2 * k)
        for i in range(n):
            jittered[i, i] = S[i, i] + jitter
        if cholesky_k(jittered, L):
            return L, REPAIR_JITTER, jitter
    vals, vecs = symmetric_eigen_k(S)
    floor = scale * 1e-9
    fixed = np.zeros((n, n))
    for k in range(n):
        lam = max(vals[k], floor)
        for i in range(n):
            for j in range(i + 1):
                fixed[i, j] += lam * vecs[i, k] * vecs[j, k]
    if cholesky_k(fixed, L):  # its lower triangle, which is what is read
        return L, REPAIR_CLIP, floor
    return L, REPAIR_FAILED, 0.0


@kernel(inline=True)
def symmetric_eigen_k(S):
    """Return (eigenvalues, eigenvectors as columns) of the symmetric S by cyclic Jacobi
    rotations (Golub and Van Loan, section 8.5), swept until the off-diagonal part is below
    1e-15 of the matrix's norm. Written out rather than numba's ``np.linalg.eigh``, whose
    LAPACK wrapper cost seconds of compiling for a path the filter rarely takes."""
    n = S.shape[0]
    A = S.copy()
    V = np.zeros((n, n))
    total = 0.0
    for i in range(n):
        V[i, i] = 1.0
        for j in range(n):
            total += A[i, j] ** 2
    for _ in range(60):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += A[i, j] ** 2
        if not off > 1e-30 * total:  # also stops on nan
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if A[p, q] == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # A <- A J (columns p and q)
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):  # A <- Jᵀ A (rows p and q)
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    vals = np.empty(n)
    for i in range(n):
        vals[i] = A[i, i]
    return vals, V


@kernel
def sigma_points_k(x, L):
    """Return the 2n+1 sigma points (2n+1, n) from x and the factor L of (n + lambda) P."""
    n = x.size
    out = np.empty((2 * n + 1, n))
    for j in range(n):
        out[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            out[1 + i, j] = x[j] + L[j, i]
            out[1 + n + i, j] = x[j] - L[j, i]
    return out


@kernel(inline=True)
def weighted_mean_k(points, wm):
    """Return sum_i wm_i points_i."""
    n_points, m = points.shape
    mean = np.zeros(m)
    for i in range(n_points):
        for j in range(m):
            mean[j] += wm[i] * points[i, j]
    return mean


@kernel
def cross_covariance_k(a, a_mean, b, b_mean, wc):
    """Return sum_i wc_i (a_i - a_mean)(b_i - b_mean)ᵀ."""
    n_points, p = a.shape
    q = b.shape[1]
    da = np.empty(p)
    db = np.empty(q)
    out = np.zeros((p, q))
    for i in range(n_points):
        for r in range(p):
            da[r] = wc[i] * (a[i, r] - a_mean[r])
        for s in range(q):
            db[s] = b[i, s] - b_mean[s]
        for r in range(p):
            for s in range(q):
                out[r, s] += da[r] * db[s]
    return out


@kernel
def unscented_transform_k(points, wm, wc, noise):
    """Return (mean, covariance + noise) of transformed sigma points."""
    mean = weighted_mean_k(points, wm)
    return mean, cross_covariance_k(points, mean, points, mean, wc) + noise


@kernel
def solve_k(A, B):
    """Return A⁻¹ B for a square A (m, m) and B (m, r), by Gaussian elimination with partial
    pivoting (LAPACK's dgesv, unblocked: the innovation covariance is a few channels across).
    Raises ``np.linalg.LinAlgError`` if A is singular; a nan in A gives nans, as dgesv does.
    Written out rather than numba's ``np.linalg.solve``, whose LAPACK wrapper took a sixth of
    the filter's compile time."""
    m, r = B.shape
    LU = A.copy()
    X = B.copy()
    for c in range(m):
        p = c
        for i in range(c + 1, m):
            if abs(LU[i, c]) > abs(LU[p, c]):
                p = i
        if LU[p, c] == 0.0:
            raise np.linalg.LinAlgError("the innovation covariance is singular")
        if p != c:
            for j in range(m):
                LU[c, j], LU[p, j] = LU[p, j], LU[c, j]
            for j in range(r):
                X[c, j], X[p, j] = X[p, j], X[c, j]
        for i in range(c + 1, m):
            f = LU[i, c] / LU[c, c]
            for j in range(c + 1, m):
                LU[i, j] -= f * LU[c, j]
            for j in range(r):
                X[i, j] -= f * X[c, j]
    for c in range(m - 1, -1, -1):
        for j in range(r):
            s = X[c, j]
            for i in range(c + 1, m):
                s -= LU[c, i] * X[i, j]
            X[c, j] = s / LU[c, c]
    return X


@kernel
def update_k(xp, Pp, sigmas, zs, z, R, wm, wc):
    """Measurement update from sigma points ``sigmas`` drawn from (xp, Pp) and their
    predicted readings ``zs``: return (x, P, innovation y, its covariance S, yᵀ S⁻¹ y)."""
    zbar, C, Pxz = update_terms_k(xp, sigmas, zs, wm, wc)
    return update_with_k(xp, Pp, zbar, C, Pxz, z, R)


@kernel
def update_terms_k(xp, sigmas, zs, wm, wc):
    """What the measurement update takes from the sigma points, whatever the noise: the
    predicted reading's mean, its covariance without the noise, and the cross covariance
    (so that an update repeated with another R reuses them)."""
    zbar = weighted_mean_k(zs, wm)
    return zbar, cross_covariance_k(zs, zbar, zs, zbar, wc), cross_covariance_k(sigmas, xp, zs, zbar, wc)


@kernel
def update_with_k(xp, Pp, zbar, C, Pxz, z, R):
    """:func:`update_k` from :func:`update_terms_k`'s (zbar, C, Pxz) and the noise R."""
    S = C + R
    n, m = Pxz.shape
    y = np.empty(m)
    rhs = np.empty((m, n + 1))
    for a in range(m):
        y[a] = z[a] - zbar[a]
        for i in range(n):
            rhs[a, i] = Pxz[i, a]
        rhs[a, n] = y[a]
    sol = solve_k(S, rhs)  # S⁻¹ [Pxzᵀ | y] without forming S⁻¹; K = (S⁻¹ Pxzᵀ)ᵀ = sol[:, :n]ᵀ
    x = np.empty(n)
    KS = np.zeros((n, m))
    for i in range(n):
        s = 0.0
        for a in range(m):
            s += sol[a, i] * y[a]
            for b in range(m):
                KS[i, b] += sol[a, i] * S[a, b]
        x[i] = xp[i] + s
    P = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            s = 0.0
            for b in range(m):
                s += KS[i, b] * sol[b, j]
            P[i, j] = Pp[i, j] - s
    for i in range(n):
        for j in range(i):
            P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])
    q = 0.0
    for a in range(m):
        q += y[a] * sol[a, n]
    return x, P, y, S, q


# --- the Python API ---------------------------------------------------------------------------

def repair_message(kind: int, amount: float) -> str:
    return f"jitter {amount:.3g}" if kind == REPAIR_JITTER else f"eigenvalues clipped at {amount:.3g}"


def cholesky_repaired(P, repairs: list | None = None, where: str = ""):
    """Return the lower Cholesky factor of P, repairing P if it is not positive definite
    (see :func:`cholesky_repair_k`). Each repair is appended to ``repairs`` (with
    ``where``). Raises ``np.linalg.LinAlgError`` if P has a non-finite entry."""
    L, kind, amount = cholesky_repair_k(np.ascontiguousarray(P, dtype=float))
    if kind == REPAIR_FAILED:
        raise np.linalg.LinAlgError(f"covariance has non-finite entries{where}")
    if kind != REPAIR_NONE and repairs is not None:
        repairs.append(repair_message(kind, amount) + where)
    return L


def sigma_points(x, P, w: Weights, repairs=None, where=""):
    """Return the 2n+1 sigma points of (x, P), shape (2n+1, n)."""
    return sigma_points_k(np.asarray(x, dtype=float), cholesky_repaired((w.n + w.lam) * P, repairs, where))


def unscented_transform(sigmas, w: Weights, noise_cov=None):
    """Return (mean, covariance) of transformed sigma points (m-dimensional), plus noise."""
    sigmas = np.ascontiguousarray(sigmas, dtype=float)
    noise = np.zeros((sigmas.shape[1],) * 2) if noise_cov is None else np.ascontiguousarray(noise_cov, dtype=float)
    return unscented_transform_k(sigmas, w.wm, w.wc, noise)


def predict(x, P, fx, Q, w: Weights, repairs=None, where=""):
    """Time update: return (x̄, P̄). ``fx`` maps (2n+1, n) -> (2n+1, n)."""
    return unscented_transform(fx(sigma_points(x, P, w, repairs, where)), w, Q)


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
    sigmas = sigma_points(xp, Pp, w, repairs, where)
    zs = np.ascontiguousarray(hx(sigmas), dtype=float)
    x, P, y, S, nis = update_k(np.asarray(xp, dtype=float), np.ascontiguousarray(Pp, dtype=float), sigmas, zs,
                               np.asarray(z, dtype=float), np.ascontiguousarray(R, dtype=float), w.wm, w.wc)
    return Update(x=x, P=P, innovation=y, S=S, nis=nis)
