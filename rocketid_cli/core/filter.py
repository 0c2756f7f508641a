"""The identification filter's loop: predict over each sample interval, update with what was logged.

Robustness beyond the paper: a missing reading skips that channel's update; a reading
whose normalised innovation |y_i| / sqrt(S_ii) alone exceeds the gate is rejected (and
counted) once the filter has run for ``gate_after`` seconds, and taken from the next sample
on while it stays out (a spike is one sample; readings that stay out are the vehicle, seen
first by one sensor, as a 100 Hz accelerometer sees the guidance switch before the gyro
does); ``gate_release`` > 0 keeps a channel out for that long instead. Several channels out
at once are taken at once where the elevator has just stepped (``manoeuvre``: the vehicle
answering a command), and are rejected as coincident spikes elsewhere. A sensor that fails
for good is taken again after one sample and left to the divergence watch. Covariance
repairs are recorded; a
non-finite state, or a normalised innovation squared (NIS / m) whose 2 s running mean stays
above ``divergence_nis`` for ``divergence_time`` seconds, stops the run as diverged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import idmodels, ukf
from .jit import kernel


@dataclass
class FilterSettings:
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    max_substep: float = 0.01  # s, RK4 substep of the process model
    gate: float = 5.0  # sigma, per-channel innovation gate
    gate_after: float = 5.0  # s of filtering before the gate is applied
    gate_release: float = 0.0  # s a channel stays out of the gate before it is taken again (0: from the next sample)
    divergence_nis: float = 25.0  # mean NIS per channel over 2 s that counts as diverged
    divergence_time: float = 2.0  # s it must last
    elevator_hold: str = "mean"  # the elevator held over an interval: "mean" of its two end samples, or "start"


HOLDS = ("mean", "start")


def held_elevator(elevator, hold: str = "mean"):
    """Return the elevator held over each interval from sample k to k+1 (K,; the last entry is
    the last sample). ``"start"`` holds the sample at the interval's start, which lags the
    surface by half an interval; ``"mean"`` holds the mean of the two end samples, which does
    not, and is still known when the filter predicts to the later one."""
    e = np.asarray(elevator, dtype=float)
    if hold == "start" or e.size < 2:
        return e.copy()
    if hold != "mean":
        raise ValueError(f"elevator_hold: expected one of {HOLDS}, got {hold!r}")
    out = e.copy()
    out[:-1] = 0.5 * (e[:-1] + e[1:])
    return out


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


# Why a compiled run stopped early.
_OK, _BROKE_DOWN, _NON_FINITE, _DIVERGED = 0, 1, 2, 3
_MAX_REPAIRS = 10000  # repairs recorded in full; more are counted


def run(layout, airframe, t, Z, channels, elevator, mass, x0, P0, Q_rate, R_diag, settings: FilterSettings, progress=None,
        keep_covariance=False, manoeuvre=None):
    """Filter the readings ``Z`` (K, m; NaN = missing) taken at times ``t`` (K,).

    ``elevator`` and ``mass`` are (K,); over the interval from sample k to k+1 the mass at its
    start is held and the elevator as ``settings.elevator_hold`` says (:func:`held_elevator`);
    the measurements at step k see the elevator at k. ``Q_rate`` (n, n) is the
    process noise per second (Q = Q_rate dt); ``R_diag`` (m,) the measurement variances.
    ``keep_covariance`` stores every posterior P for the smoother (K n² floats).
    ``manoeuvre`` (K,) marks the steps at which the vehicle was commanded to manoeuvre (the
    elevator moved beyond its noise): there several channels out of the gate at once are the
    vehicle and are taken; elsewhere they are coincident spikes and are rejected. None: nowhere.

    The loop is compiled (:func:`_run_steps`) and called in chunks of ``CHUNK`` steps so
    that ``progress(fraction, text)`` can report between them.
    """
    K, m = Z.shape
    n = layout.n
    w = ukf.weights(n, settings.alpha, settings.beta, settings.kappa)
    xs = np.full((K, n), np.nan)
    stds = np.full((K, n), np.nan)
    innov = np.full((K, m), np.nan)
    innov_std = np.full((K, m), np.nan)
    nis = np.full(K, np.nan)
    used = np.zeros(K, dtype=np.int64)
    rejected_count = np.zeros(m, dtype=np.int64)
    P_history = np.empty((K if keep_covariance else 0, n, n))
    repair_log = np.zeros((_MAX_REPAIRS, 3))  # (step, kind, amount)
    # carried between chunks: x, P, and [repairs made, window start, high_since, step reached]
    x, P = np.array(x0, dtype=float), np.array(P0, dtype=float)
    carry = np.array([0.0, 0.0, np.nan, 0.0])
    rejected_since = np.full(m, np.nan)
    state_index, bias_index, delay_index = idmodels._channel_indices(layout, channels)
    model = idmodels._args(layout, airframe)
    limits = np.array([settings.max_substep, settings.gate, settings.gate_after, settings.gate_release,
                       settings.divergence_nis, settings.divergence_time])
    t = np.ascontiguousarray(t, dtype=float)
    inputs = [np.ascontiguousarray(a, dtype=float) for a in (Z, elevator, held_elevator(elevator, settings.elevator_hold), mass)]
    inputs.append(np.zeros(K, dtype=np.bool_) if manoeuvre is None else np.ascontiguousarray(manoeuvre, dtype=np.bool_))
    noise = [np.ascontiguousarray(a, dtype=float) for a in (Q_rate, R_diag)]
    status, value, why = _OK, 0.0, ""
    for k0 in range(0, K, CHUNK):
        try:
            status, value = _run_steps(
                k0, min(K, k0 + CHUNK), t, *inputs, x, P, *noise, w.wm, w.wc, w.n + w.lam, limits, state_index, bias_index,
                delay_index, *model, xs, stds, innov, innov_std, nis, used, rejected_count, rejected_since, P_history, repair_log,
                carry)
        except np.linalg.LinAlgError as exc:  # the innovation covariance became singular
            status, why = _BROKE_DOWN, str(exc)
        if status != _OK:
            break
        if progress is not None:
            k = min(K, k0 + CHUNK) - 1
            progress((k + 1) / K, f"t = {t[k]:.1f} s")
    n_repairs = int(carry[0])
    repairs = [ukf.repair_message(int(kind), amount) + f" at t = {t[int(step)]:.3f} s"
               for step, kind, amount in repair_log[:min(n_repairs, _MAX_REPAIRS)]]
    if n_repairs > _MAX_REPAIRS:
        repairs.append(f"... and {n_repairs - _MAX_REPAIRS} more repairs")
    result = FilterResult(t, xs, stds, P, innov, innov_std, nis, used,
                          {c: int(rejected_count[j]) for j, c in enumerate(channels)}, repairs,
                          P_history=P_history if keep_covariance else None)
    k_stop = int(carry[3])
    if status == _BROKE_DOWN:
        result.diverged_at = float(t[k_stop])
        why = why or f"covariance has non-finite entries at t = {t[k_stop]:.3f} s"
        result.diverged_why = f"covariance broke down ({why})"
    elif status == _NON_FINITE:
        result.diverged_at, result.diverged_why = float(t[k_stop]), "the state became non-finite"
    elif status == _DIVERGED:
        result.diverged_at = float(carry[2])
        result.diverged_why = (f"the innovations stayed {value:.0f} times their expected size for "
                               f"{settings.divergence_time:g} s")
    return result


CHUNK = 200  # steps per compiled call between progress reports


@kernel
def _record_repair(repair_log, carry, step, kind, amount):
    if kind != ukf.REPAIR_NONE:
        i = int(carry[0])
        if i < repair_log.shape[0]:
            repair_log[i, 0], repair_log[i, 1], repair_log[i, 2] = step, kind, amount
        carry[0] += 1


@kernel
def _run_steps(k0, k1, t, Z, elevator, held, mass, manoeuvre, x, P, Q_rate, R_diag, wm, wc, c, limits, state_index, bias_index,
               delay_index, n_dyn, slots, drag_model, area, length, inertia, site,
               xs, stds, innov, innov_std, nis, used, rejected_count, rejected_since, P_history, repair_log, carry):
    """Run steps k0..k1-1 of the filter (see :func:`run`); ``x``, ``P``, ``carry`` and the
    outputs are updated in place. Return (status, value): _OK, or why it stopped (the step
    in carry[3]; for _DIVERGED the mean NIS, with its start in carry[2])."""
    max_substep, gate, gate_after, gate_release, divergence_nis, divergence_time = (
        limits[0], limits[1], limits[2], limits[3], limits[4], limits[5])
    m = Z.shape[1]
    keep = P_history.shape[0] > 0
    for k in range(k0, k1):
        carry[3] = k
        if k > 0:
            dt = t[k] - t[k - 1]
            n_sub = max(1, int(np.ceil(dt / max_substep - 1e-9)))
            L, kind, amount = ukf.cholesky_repair_k(c * P)
            _record_repair(repair_log, carry, k, kind, amount)
            if kind == ukf.REPAIR_FAILED:
                return _BROKE_DOWN, 1.0
            sig = idmodels.propagate_points(ukf.sigma_points_k(x, L), dt, n_sub, held[k - 1], mass[k - 1], n_dyn,
                                            slots, drag_model, area, length, inertia, site)
            xp, Pp = ukf.unscented_transform_k(sig, wm, wc, Q_rate * dt)
            x[:] = xp
            P[:, :] = Pp
        # the channels read at this step, and those out of the gate long enough to be taken again
        sel = np.empty(m, dtype=np.int64)
        n_sel = 0
        for j in range(m):
            if np.isfinite(Z[k, j]):
                sel[n_sel] = j
                n_sel += 1
        n_avail = n_sel
        avail = sel[:n_avail].copy()
        out_now = np.zeros(m, dtype=np.bool_)
        exempt = np.zeros(m, dtype=np.bool_)  # out since a previous sample, for gate_release: taken
        for j in range(m):
            exempt[j] = np.isfinite(rejected_since[j]) and t[k] - rejected_since[j] >= gate_release
        gating = gate if t[k] - t[0] >= gate_after else 0.0
        done = n_sel == 0
        while not done:
            idx = sel[:n_sel].copy()
            L, kind, amount = ukf.cholesky_repair_k(c * P)
            _record_repair(repair_log, carry, k, kind, amount)
            if kind == ukf.REPAIR_FAILED:
                return _BROKE_DOWN, 1.0
            sigmas = ukf.sigma_points_k(x, L)
            zs = idmodels.measure_points(sigmas, state_index[idx], bias_index[idx], delay_index[idx], elevator[k], mass[k],
                                         n_dyn, slots, drag_model, area, length, inertia, site)
            z = np.empty(n_sel)
            R = np.zeros((n_sel, n_sel))
            for a in range(n_sel):
                z[a] = Z[k, idx[a]]
                R[a, a] = R_diag[idx[a]]
            xu, Pu, y, S, q = ukf.update_k(x, P, sigmas, zs, z, R, wm, wc)
            n_out = 0
            if gating > 0.0:
                for a in range(n_sel):
                    out_now[idx[a]] = abs(y[a]) / np.sqrt(S[a, a]) > gating
                    if out_now[idx[a]] and not exempt[idx[a]]:
                        n_out += 1
            if n_out == 0 or (n_out > 1 and manoeuvre[k]):
                x[:] = xu
                P[:, :] = Pu
                for a in range(n_sel):
                    innov[k, idx[a]] = y[a]
                    innov_std[k, idx[a]] = np.sqrt(S[a, a])
                nis[k] = q / n_sel
                used[k] = n_sel
                done = True
            else:
                # one channel out, or several without a commanded manoeuvre: a spike, coincident
                # spikes or a dropout's edge. Update without them at this sample; one still out at
                # the next is taken from then on, for as long as it stays out. (Several out at a
                # manoeuvre are taken above: the first sample after the elevator steps is the one
                # that shows the lift's response to it before alpha's. Taking several out anywhere
                # let coincident spikes in two channels through: a faulty 10 Hz flight diverged.)
                keep_n = 0
                for a in range(n_sel):
                    if exempt[idx[a]] or not out_now[idx[a]]:
                        sel[keep_n] = idx[a]
                        keep_n += 1
                n_sel = keep_n
                done = n_sel == 0
        for a in range(n_avail):
            j = avail[a]
            taken = False
            for b in range(n_sel):
                taken = taken or sel[b] == j
            if taken:
                if not out_now[j]:  # back within the gate; one taken while still out stays exempt
                    rejected_since[j] = np.nan
            else:
                rejected_count[j] += 1
                if not np.isfinite(rejected_since[j]):
                    rejected_since[j] = t[k]
        finite = True
        for i in range(x.size):
            xs[k, i] = x[i]
            stds[k, i] = np.sqrt(max(P[i, i], 0.0))
            finite = finite and np.isfinite(x[i])
        if keep:
            P_history[k] = P
        if not finite or not np.isfinite(P).all():
            return _NON_FINITE, 0.0
        # divergence: the mean NIS over the last 2 s, held above its limit for divergence_time
        w0 = int(carry[1])
        while t[w0] < t[k] - 2.0:
            w0 += 1
        carry[1] = w0
        total, count = 0.0, 0
        for i in range(w0, k + 1):
            if np.isfinite(nis[i]):
                total += nis[i]
                count += 1
        mean_nis = total / count if count else 0.0
        if mean_nis > divergence_nis:
            if not np.isfinite(carry[2]):
                carry[2] = t[k]
            if t[k] - carry[2] >= divergence_time:
                return _DIVERGED, mean_nis
        else:
            carry[2] = np.nan
    return _OK, 0.0
