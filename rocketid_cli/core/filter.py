"""The identification filter's loop: predict over each sample interval, update with what was logged.

Robustness beyond the paper: a missing reading skips that channel's update; a reading
whose normalised innovation |y_i| / sqrt(S_ii) alone exceeds the gate is rejected (and
counted) once the filter has run for ``gate_after`` seconds, while several channels out of
the gate together are taken (a manoeuvre, not a spike), as is a channel out of the gate for
longer than ``gate_release``; covariance repairs are recorded; a
non-finite state, or a normalised innovation squared (NIS / m) whose 2 s running mean stays
above ``divergence_nis`` for ``divergence_time`` seconds, stops the run as diverged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import idmodels, ukf


@dataclass
class FilterSettings:
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    max_substep: float = 0.01  # s, RK4 substep of the process model
    gate: float = 5.0  # sigma, per-channel innovation gate
    gate_after: float = 5.0  # s of filtering before the gate is applied
    gate_release: float = 1.0  # s: a channel rejected this long without a break is taken again (a model error, not a spike)
    divergence_nis: float = 25.0  # mean NIS per channel over 2 s that counts as diverged
    divergence_time: float = 2.0  # s it must last


@dataclass
class FilterResult:
    time: np.ndarray
    x: np.ndarray  # (K, n) posterior states
    std: np.ndarray  # (K, n) posterior one-sigma
    P_final: np.ndarray
    innovations: np.ndarray  # (K, m), NaN where no update
    innovation_std: np.ndarray  # (K, m) sqrt(S_ii), NaN where no update
    nis: np.ndarray  # (K,), NaN where no update
    n_updates: np.ndarray  # (K,) channels used
    rejected: dict  # channel -> count
    repairs: list = field(default_factory=list)
    diverged_at: float | None = None
    diverged_why: str = ""
    P_history: np.ndarray | None = None  # (K, n, n) posterior covariances, kept for the smoother


def run(layout, airframe, t, Z, channels, elevator, mass, x0, P0, Q_rate, R_diag, settings: FilterSettings, progress=None,
        keep_covariance=False):
    """Filter the readings ``Z`` (K, m; NaN = missing) taken at times ``t`` (K,).

    ``elevator`` and ``mass`` are (K,) and held over each interval; ``Q_rate`` (n, n) is the
    process noise per second (Q = Q_rate dt); ``R_diag`` (m,) the measurement variances.
    ``keep_covariance`` stores every posterior P for the smoother (K n² floats).
    """
    K, m = Z.shape
    n = layout.n
    w = ukf.weights(n, settings.alpha, settings.beta, settings.kappa)
    xs = np.full((K, n), np.nan)
    stds = np.full((K, n), np.nan)
    innov = np.full((K, m), np.nan)
    innov_std = np.full((K, m), np.nan)
    nis = np.full(K, np.nan)
    used = np.zeros(K, dtype=int)
    rejected = {c: 0 for c in channels}
    rejected_since = [None] * m
    repairs: list = []
    x, P = x0.astype(float).copy(), P0.astype(float).copy()
    window = []
    high_since = None
    result = FilterResult(t, xs, stds, P, innov, innov_std, nis, used, rejected, repairs)
    if keep_covariance:
        result.P_history = np.empty((K, n, n))
    for k in range(K):
        where = f" at t = {t[k]:.3f} s"
        if k > 0:
            dt = t[k] - t[k - 1]
            n_sub = max(1, int(np.ceil(dt / settings.max_substep - 1e-9)))
            fx = lambda X, dt=dt, n_sub=n_sub, de=elevator[k - 1], ms=mass[k - 1]: idmodels.propagate(  # noqa: E731
                layout, X, dt, n_sub, de, ms, airframe)
            try:
                x, P = ukf.predict(x, P, fx, Q_rate * dt, w, repairs, where)
            except np.linalg.LinAlgError as exc:
                result.diverged_at, result.diverged_why = float(t[k]), f"covariance broke down ({exc})"
                break
        avail = np.flatnonzero(np.isfinite(Z[k]))
        if avail.size:
            gating = t[k] - t[0] >= settings.gate_after
            exempt = [j for j in avail if rejected_since[j] is not None and t[k] - rejected_since[j] >= settings.gate_release]
            x, P, y, S, sel = _gated_update(layout, airframe, x, P, Z[k], avail, channels, elevator[k], mass[k], R_diag, w,
                                            repairs, where, gating * settings.gate, exempt)
            for j in avail:
                if j in sel:
                    rejected_since[j] = None
                else:
                    rejected[channels[j]] += 1
                    rejected_since[j] = t[k] if rejected_since[j] is None else rejected_since[j]
            if sel.size:
                innov[k, sel] = y
                innov_std[k, sel] = np.sqrt(np.diag(S))
                nis[k] = float(y @ np.linalg.solve(S, y)) / sel.size
                used[k] = sel.size
        xs[k] = x
        stds[k] = np.sqrt(np.maximum(np.diag(P), 0.0))
        if keep_covariance:
            result.P_history[k] = P
        if not np.isfinite(x).all() or not np.isfinite(P).all():
            result.diverged_at, result.diverged_why = float(t[k]), "the state became non-finite"
            break
        window.append((t[k], nis[k]))
        while window and window[0][0] < t[k] - 2.0:
            window.pop(0)
        mean_nis = np.nanmean([v for _, v in window]) if any(np.isfinite(v) for _, v in window) else 0.0
        if mean_nis > settings.divergence_nis:
            high_since = t[k] if high_since is None else high_since
            if t[k] - high_since >= settings.divergence_time:
                result.diverged_at = float(high_since)
                result.diverged_why = f"the innovations stayed {mean_nis:.0f} times their expected size for {settings.divergence_time:g} s"
                break
        else:
            high_since = None
        if progress is not None and k % 200 == 0:
            progress(k / K, f"t = {t[k]:.1f} s")
    result.P_final = P
    return result


def _gated_update(layout, airframe, x, P, z, avail, channels, elevator, mass, R_diag, w, repairs, where, gate, exempt=()):
    """Update with the available channels, rejecting those whose innovation exceeds the gate
    (except the ``exempt`` ones)."""
    sel = avail
    while True:
        names = [channels[j] for j in sel]
        hx = lambda X, names=names: idmodels.measure(layout, X, names, elevator, mass, airframe)  # noqa: E731
        u = ukf.update(x, P, z[sel], hx, np.diag(R_diag[sel]), w, repairs, where)
        if not gate:
            return u.x, u.P, u.innovation, u.S, sel
        ratio = np.where(np.isin(sel, exempt), 0.0, np.abs(u.innovation) / np.sqrt(np.diag(u.S)))
        if (ratio > gate).sum() != 1:
            # None out of the gate, or several at once: several sensors jumping together is the
            # vehicle manoeuvring beyond the model (a guidance switch), not a spike. Take them all.
            return u.x, u.P, u.innovation, u.S, sel
        sel = sel[ratio <= gate]  # one channel alone out of the gate: a spike or a dropout's edge
        if sel.size == 0:
            return x, P, np.zeros(0), np.zeros((0, 0)), sel

