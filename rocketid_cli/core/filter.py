"""The identification filter's loop: predict over each sample interval, update with what was logged.

Robustness beyond the paper: a missing reading skips that channel's update; a reading
whose normalised innovation |y_i| / sqrt(S_ii) alone exceeds the gate is rejected (and
counted) once the filter has run for ``gate_after`` seconds, and taken from the next sample
on while it stays out (a spike is one sample; readings that stay out are the vehicle, seen
first by one sensor, as a 100 Hz accelerometer sees the guidance switch before the gyro
does); ``gate_release`` > 0 keeps a channel out for that long instead. A reading taken while
it stays out, but more than FAULT_WEIGHT gates out, is weighed down to FAULT_WEIGHT gates (its
variance raised), so a fault that lasts several samples moves the state by a bounded step
each and barely teaches the adaptive noise. Several channels out
at once are taken at once where the elevator has just stepped (``manoeuvre``: the vehicle
answering a command), and are rejected as coincident spikes elsewhere. A sensor that fails
for good is taken again after one sample and left to the divergence watch. While the
predicted Mach number is in the barometer's transonic stretch (``transonic_low`` to
``transonic_high``), the altitude is weighed down as a reading out of the gate is, by
``transonic_sigma``. Covariance
repairs are recorded; a
non-finite state, or a normalised innovation squared (NIS / m) whose running mean over
``nis_window`` seconds stays above ``divergence_nis`` for ``divergence_time`` seconds, stops the
run as diverged.

A step is the paper's equations 6-8 as three compiled functions: :func:`predict_k` (eq. 6,
the time update over the interval), :func:`gated_update_k` (eqs. 7-8, the measurement update
with the gate) and :func:`divergence_watch_k`. :func:`_run_steps` calls them in turn; the
settings reach them as one record (:class:`LoopConfig`), the readings, the model and the
outputs as records of arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from . import idmodels, ukf
from .adaptive import adapted_update, noise_var
from .atmosphere import air_point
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
    divergence_nis: float = 25.0  # mean NIS per channel over nis_window that counts as diverged
    divergence_time: float = 2.0  # s it must last
    nis_window: float = 2.0  # s over which the divergence watch averages the NIS
    # Adaptive measurement noise (variational Bayes, Särkkä and Nummenmaa 2009, one
    # inverse-gamma variance per channel): the noise forgets its past with this time constant
    # (s; 0 keeps R constant, as the paper does), is never taken under the given R, and is
    # refined this many times per update.
    adapt_time: float = 10.0
    adapt_iterations: float = 3.0
    # How the noise adapts: "vb" (above), or "matching", Mehra's innovation-based covariance
    # matching (R = the innovations' mean square less the predicted readings' spread, over the
    # same forgetting time), kept for comparison: docs/method.md has both figures.
    adapt_method: str = "vb"
    drop_time: float = 2.0  # s a channel's adapted noise may stay above its ceiling before it is dropped
    elevator_hold: str = "mean"  # the elevator held over an interval: "mean" of its two end samples, or "start"
    # The barometer's transonic stretch: while the predicted Mach number is in [low, high] the
    # altitude's variance is raised by transonic_sigma² (m²; shocks over the static port), and
    # its readings neither meet the gate nor teach the adapted noise more than one at the gate
    # would; high = 0 takes it as it is throughout. The stretch has no upper end by default: past
    # Mach 1 the port sits behind the nose's shock, and its error is larger, not smaller.
    transonic_low: float = 0.8
    transonic_high: float = 100.0
    transonic_sigma: float = 200.0


HOLDS = ("mean", "start")
ADAPT_METHODS = ("vb", "matching")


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
    rejected: dict  # channel -> count
    repairs: list = field(default_factory=list)
    diverged_at: float | None = None
    diverged_why: str = ""
    P_history: np.ndarray | None = None  # (K, n, n) posterior covariances, kept for the smoother
    noise_std: np.ndarray | None = None  # (K, m) the adapted measurement noise, one sigma, after each step
    dropped: dict = field(default_factory=dict)  # channel -> time (s) from which it was dropped
    transonic: np.ndarray | None = None  # (K,) bool, the altitude weighed down as transonic at that step


# --- the records the compiled loop reads ------------------------------------------------------

class LoopConfig(NamedTuple):
    """The loop's settings (FilterSettings, as numbers) and the sigma points' spread."""

    spread: float  # n + lambda: the sigma points are x ± the columns of sqrt(spread P)
    max_substep: float  # s
    gate: float  # sigma
    gate_after: float  # s
    gate_release: float  # s
    divergence_nis: float
    divergence_time: float  # s
    nis_window: float  # s
    adapt_time: float  # s, 0: constant R
    adapt_iterations: int
    drop_time: float  # s
    adapt_matching: bool  # covariance matching instead of variational Bayes
    transonic_low: float  # Mach: the altitude is weighed down from here
    transonic_high: float  # to here (0: never)
    transonic_var: float  # m², added to its variance there


class Readings(NamedTuple):
    """The inputs at each step k (K rows)."""

    t: np.ndarray  # (K,) s
    Z: np.ndarray  # (K, m) readings, NaN = missing
    elevator: np.ndarray  # (K,) rad, as the measurements see it
    held: np.ndarray  # (K,) rad, as the interval from k to k+1 holds it
    mass: np.ndarray  # (K,) kg
    manoeuvre: np.ndarray  # (K,) bool, the elevator was commanded to move


class Noise(NamedTuple):
    """Process noise per second, measurement variances and the sigma-point weights."""

    Q_rate: np.ndarray  # (n, n)
    R_diag: np.ndarray  # (m,) the given variances: the adapted noise's floor
    R_ceiling: np.ndarray  # (m,) variances above which a channel's readings are not readings
    wm: np.ndarray  # (2n+1,)
    wc: np.ndarray  # (2n+1,)


class Outputs(NamedTuple):
    """What each step writes (K rows), and the repairs."""

    x: np.ndarray  # (K, n)
    std: np.ndarray  # (K, n)
    innov: np.ndarray  # (K, m)
    innov_std: np.ndarray  # (K, m)
    nis: np.ndarray  # (K,)
    rejected: np.ndarray  # (m,) readings rejected by the gate, per channel
    P_history: np.ndarray  # (K, n, n), or (0, n, n) when not kept
    repair_log: np.ndarray  # (_MAX_REPAIRS, 3): step, kind, amount
    noise_std: np.ndarray  # (K, m) adapted measurement noise, one sigma
    transonic: np.ndarray  # (K,) bool, the altitude weighed down as transonic


class Carry(NamedTuple):
    """The loop's state between chunks of steps (updated in place)."""

    x: np.ndarray  # (n,)
    P: np.ndarray  # (n, n)
    rejected_since: np.ndarray  # (m,) time each channel left the gate, NaN while in it
    counters: np.ndarray  # [repairs made, NIS window's first step, time the NIS went high (NaN), step reached]
    vb_alpha: np.ndarray  # (m,) the adapted noise's inverse-gamma shape
    vb_beta: np.ndarray  # (m,) and scale: the variance is beta / alpha
    ceiling_since: np.ndarray  # (m,) time the adapted noise went over its ceiling, NaN while under
    dropped_at: np.ndarray  # (m,) time from which a channel is dropped, NaN while in use


# Why a compiled run stopped early.
_OK, _BROKE_DOWN, _NON_FINITE, _DIVERGED, _NO_CHANNELS = 0, 1, 2, 3, 4
_MAX_REPAIRS = 10000  # repairs recorded in full; more are counted
_REPAIRS, _NIS_START, _HIGH_SINCE, _STEP = 0, 1, 2, 3  # Carry.counters


def run(layout, airframe, t, Z, channels, elevator, mass, x0, P0, Q_rate, R_diag, settings: FilterSettings, progress=None,
        keep_covariance=False, manoeuvre=None, R_ceiling=None):
    """Filter the readings ``Z`` (K, m; NaN = missing) taken at times ``t`` (K,).

    ``elevator`` and ``mass`` are (K,); over the interval from sample k to k+1 the mass at its
    start is held and the elevator as ``settings.elevator_hold`` says (:func:`held_elevator`);
    the measurements at step k see the elevator at k. ``Q_rate`` (n, n) is the
    process noise per second (Q = Q_rate dt); ``R_diag`` (m,) the measurement variances.
    ``keep_covariance`` stores every posterior P for the smoother (K n² floats).
    ``R_ceiling`` (m,): a channel whose adapted noise stays above it for
    ``settings.drop_time`` is dropped from then on (None: never).
    ``manoeuvre`` (K,) marks the steps at which the vehicle was commanded to manoeuvre (the
    elevator moved beyond its noise): there several channels out of the gate at once are the
    vehicle and are taken; elsewhere they are coincident spikes and are rejected. None: nowhere.

    The loop is compiled (:func:`_run_steps`) and called in chunks of ``CHUNK`` steps so
    that ``progress(fraction, text)`` can report between them.
    """
    K, m = Z.shape
    t = np.ascontiguousarray(t, dtype=float)
    f64 = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    readings = Readings(t, f64(Z), f64(elevator), f64(held_elevator(elevator, settings.elevator_hold)), f64(mass),
                        np.zeros(K, dtype=np.bool_) if manoeuvre is None else np.ascontiguousarray(manoeuvre, dtype=np.bool_))
    cfg, noise, carry, model, reads = setup(layout, airframe, channels, x0, P0, Q_rate, R_diag, settings, R_ceiling)
    out = outputs(K, layout.n, m, keep_covariance)
    status, value, why = _OK, 0.0, ""
    for k0 in range(0, K, CHUNK):
        try:
            status, value = _run_steps(k0, min(K, k0 + CHUNK), readings, reads, model, noise, cfg, carry, out)
        except np.linalg.LinAlgError as exc:  # the innovation covariance became singular
            status, why = _BROKE_DOWN, str(exc)
        if status != _OK:
            break
        if progress is not None:
            k = min(K, k0 + CHUNK) - 1
            progress((k + 1) / K, f"t = {t[k]:.1f} s")
    return finish(status, value, why, t, out, carry, channels, settings, keep_covariance)


def setup(layout, airframe, channels, x0, P0, Q_rate, R_diag, settings, R_ceiling=None, R_start=None):
    """Return the compiled loop's records but the readings and outputs: (LoopConfig, Noise,
    Carry, the model's record, the channels' record), as :func:`run` takes its arguments.
    ``R_start`` (m,): the variances the adapted noise starts from (default: R_diag, its floor)."""
    m = len(channels)
    n = layout.n
    w = ukf.weights(n, settings.alpha, settings.beta, settings.kappa)
    if settings.adapt_method not in ADAPT_METHODS:
        raise ValueError(f"adapt_method: expected one of {ADAPT_METHODS}, got {settings.adapt_method!r}")
    cfg = LoopConfig(float(w.n + w.lam), float(settings.max_substep), float(settings.gate), float(settings.gate_after),
                     float(settings.gate_release), float(settings.divergence_nis), float(settings.divergence_time),
                     float(settings.nis_window), float(settings.adapt_time), int(settings.adapt_iterations),
                     float(settings.drop_time), settings.adapt_method == "matching", float(settings.transonic_low),
                     float(settings.transonic_high), float(settings.transonic_sigma) ** 2)
    f64 = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    ceiling = np.full(m, np.inf) if R_ceiling is None else f64(R_ceiling)
    noise = Noise(f64(Q_rate), f64(R_diag), ceiling, w.wm, w.wc)
    # The adapted noise starts at the given R with the weight of two readings (alpha = 1, as
    # Särkkä and Nummenmaa start it): the first innovations, where the model's error shows
    # most, move it at once; it then settles to a forgetting time's worth of readings.
    a0 = 1.0
    start = f64(R_diag) if R_start is None else np.maximum(f64(R_start), f64(R_diag))
    carry = Carry(np.array(x0, dtype=float), np.array(P0, dtype=float), np.full(m, np.nan), np.array([0.0, 0.0, np.nan, 0.0]),
                  np.full(m, a0), a0 * start, np.full(m, np.nan), np.full(m, np.nan))
    return cfg, noise, carry, idmodels.model_record(layout, airframe), idmodels.channel_record(layout, channels)


def outputs(K, n, m, keep_covariance=False) -> Outputs:
    """Empty outputs for K steps of n states and m channels."""
    return Outputs(np.full((K, n), np.nan), np.full((K, n), np.nan), np.full((K, m), np.nan), np.full((K, m), np.nan),
                   np.full(K, np.nan), np.zeros(m, dtype=np.int64), np.empty((K if keep_covariance else 0, n, n)),
                   np.zeros((_MAX_REPAIRS, 3)), np.full((K, m), np.nan), np.zeros(K, dtype=np.bool_))


def finish(status, value, why, t, out, carry, channels, settings, keep_covariance=False) -> FilterResult:
    """The FilterResult of a loop over the times ``t`` that stopped with ``status`` (and the
    compiled loop's ``value``, or the ``why`` of a breakdown), from its outputs and carry."""
    n_repairs = int(carry.counters[_REPAIRS])
    repairs = [ukf.repair_message(int(kind), amount) + f" at t = {t[int(step)]:.3f} s"
               for step, kind, amount in out.repair_log[:min(n_repairs, _MAX_REPAIRS)]]
    if n_repairs > _MAX_REPAIRS:
        repairs.append(f"... and {n_repairs - _MAX_REPAIRS} more repairs")
    result = FilterResult(t, out.x, out.std, carry.P, out.innov, out.innov_std, out.nis,
                          {c: int(out.rejected[j]) for j, c in enumerate(channels)}, repairs,
                          P_history=out.P_history if keep_covariance else None, noise_std=out.noise_std,
                          dropped={c: float(carry.dropped_at[j]) for j, c in enumerate(channels)
                                   if np.isfinite(carry.dropped_at[j])}, transonic=out.transonic)
    k_stop = int(carry.counters[_STEP])
    if status == _BROKE_DOWN:
        result.diverged_at = float(t[k_stop])
        why = why or f"covariance has non-finite entries at t = {t[k_stop]:.3f} s"
        # the channels whose innovations ran over three sigma in the second before
        grew = _grown_channels(out, channels, t, float(t[k_stop]) - 1.0, float(t[k_stop]), 9.0)
        result.diverged_why = f"covariance broke down ({why})" + (
            f"; the readings the filter could not follow in the second before: {grew}" if grew else
            f"; no channel's innovations were over three sigma in the second before ({', '.join(channels)} read)")
    elif status == _NON_FINITE:
        result.diverged_at, result.diverged_why = float(t[k_stop]), "the state became non-finite"
    elif status == _DIVERGED:
        result.diverged_at = float(carry.counters[_HIGH_SINCE])
        grew = _grown_channels(out, channels, t, result.diverged_at, t[k_stop], settings.divergence_nis)
        result.diverged_why = (f"the innovations stayed {value:.0f} times their expected size for "
                               f"{settings.divergence_time:g} s" + (f" ({grew})" if grew else ""))
    elif status == _NO_CHANNELS:
        result.diverged_at = float(t[k_stop])
        result.diverged_why = ("no consistent channel remains: " +
                               ", ".join(f"{c} was dropped at t = {result.dropped[c]:.2f} s" for c in result.dropped) +
                               ", each because its innovations grew past what a working sensor gives")
    return result


def _grown_channels(out, channels, t, t0, t1, level):
    """Name the channels whose normalised innovations squared averaged over ``level`` from t0 to t1."""
    sel = (t >= t0) & (t <= t1)
    parts = []
    for j, c in enumerate(channels):
        r = out.innov[sel, j] / out.innov_std[sel, j]
        r = r[np.isfinite(r)]
        if r.size and float(np.mean(r**2)) > level:
            first = t[sel][np.flatnonzero(np.isfinite(out.innov[sel, j]))[0]]
            parts.append(f"{c}: {np.sqrt(np.mean(r**2)):.0f} sigma from t = {first:.2f} s")
    return "; ".join(parts)


CHUNK = 200  # steps per compiled call between progress reports
ALTITUDE = 0  # the altitude's state index, and so what the altitude channel reads (idmodels.channel_record)
# A reading taken while it stays out of the gate (the vehicle seen first by one sensor) counts in
# full up to this many gates out; beyond, it is weighed down to that (a fault of several samples)
FAULT_WEIGHT = 4.0


@kernel(inline=True)
def _record_repair(out, counters, step, kind, amount):
    if kind != ukf.REPAIR_NONE:
        i = int(counters[_REPAIRS])
        if i < out.repair_log.shape[0]:
            out.repair_log[i, 0], out.repair_log[i, 1], out.repair_log[i, 2] = step, kind, amount
        counters[_REPAIRS] += 1


@kernel(inline=True)
def _assign(x, P, x_new, P_new):
    """x[:] = x_new and P[:, :] = P_new, written out (numba's slice assignment compiles a
    shape check with a formatted message: seconds of compiling)."""
    for i in range(x.size):
        x[i] = x_new[i]
        for j in range(x.size):
            P[i, j] = P_new[i, j]


@kernel(inline=True)
def predict_k(x, P, dt, elevator, mass, model, noise, cfg):
    """Eq. 6, the time update over an interval of ``dt`` s: the sigma points of (x, P) through
    the process model (RK4 in substeps of at most cfg.max_substep), recombined with Q_rate dt.
    Return (x̄, P̄, repair kind, amount); with kind REPAIR_FAILED, x and P unchanged."""
    L, kind, amount = ukf.cholesky_repair_k(cfg.spread * P)
    if kind == ukf.REPAIR_FAILED:
        return x, P, kind, amount
    n_sub = max(1, int(np.ceil(dt / cfg.max_substep - 1e-9)))
    sig = idmodels.propagate_points(ukf.sigma_points_k(x, L), dt, n_sub, elevator, mass, model.n_dyn, model.slots,
                                    model.drag_model, model.area, model.length, model.inertia, model.site,
                                    model.dtemp)
    xp, Pp = ukf.unscented_transform_k(sig, noise.wm, noise.wc, noise.Q_rate * dt)
    return xp, Pp, kind, amount


@kernel(inline=True)
def gated_update_k(k, readings, reads, model, noise, cfg, carry, out):
    """Eqs. 7-8 at step k with the innovation gate (module docstring): update (carry.x,
    carry.P) in place with the channels read at k that pass it, write the innovations and NIS,
    and count the rejected. The sigma points are drawn once from the predicted (x, P); each
    retry without a rejected channel reuses them. Return _OK or _BROKE_DOWN."""
    t, Z = readings.t, readings.Z
    x, P = carry.x, carry.P
    m = Z.shape[1]
    if cfg.adapt_time > 0.0 and k > 0:  # the noise parameters' prediction: forget the past
        rho = np.exp(-(t[k] - t[k - 1]) / cfg.adapt_time)
        for j in range(m):
            carry.vb_alpha[j] *= rho
            carry.vb_beta[j] *= rho
    for j in range(m):
        out.noise_std[k, j] = np.sqrt(noise_var(carry, noise, j))
    transonic = False
    if cfg.transonic_high > 0.0:  # the barometer's transonic stretch, by the predicted Mach number
        mach = x[1] / air_point(x[0], model.site, model.dtemp)[3]
        transonic = cfg.transonic_low <= mach <= cfg.transonic_high
    out.transonic[k] = transonic
    sel = np.empty(m, dtype=np.int64)
    n_sel = 0
    for j in range(m):
        if np.isfinite(Z[k, j]) and not np.isfinite(carry.dropped_at[j]) \
                and not (transonic and reads.state[j] == ALTITUDE and not np.isfinite(cfg.transonic_var)):
            sel[n_sel] = j
            n_sel += 1
    if n_sel == 0:
        return _OK
    n_avail = n_sel
    avail = np.empty(n_avail, dtype=np.int64)
    for a in range(n_avail):
        avail[a] = sel[a]
    out_now = np.zeros(m, dtype=np.bool_)
    exempt = np.zeros(m, dtype=np.bool_)  # out since a previous sample, for gate_release: taken
    for j in range(m):
        exempt[j] = np.isfinite(carry.rejected_since[j]) and t[k] - carry.rejected_since[j] >= cfg.gate_release
    gating = cfg.gate if t[k] - t[0] >= cfg.gate_after else 0.0
    L, kind, amount = ukf.cholesky_repair_k(cfg.spread * P)
    _record_repair(out, carry.counters, k, kind, amount)
    if kind == ukf.REPAIR_FAILED:
        return _BROKE_DOWN
    sigmas = ukf.sigma_points_k(x, L)
    extra = np.zeros(m)  # variance added to a reading taken while out of the gate (Huber), or transonic
    if transonic and np.isfinite(cfg.transonic_var):
        for j in range(m):
            if reads.state[j] == ALTITUDE:
                extra[j] = cfg.transonic_var
    done = False
    while not done:
        idx = np.empty(n_sel, dtype=np.int64)
        state, bias, delay = np.empty(n_sel, dtype=np.int64), np.empty(n_sel, dtype=np.int64), np.empty(n_sel, dtype=np.int64)
        for a in range(n_sel):  # written out: numba's fancy indexing compiles slowly
            idx[a] = sel[a]
            state[a], bias[a], delay[a] = reads.state[sel[a]], reads.bias[sel[a]], reads.delay[sel[a]]
        zs = idmodels.measure_points(sigmas, state, bias, delay, readings.elevator[k],
                                     readings.mass[k], model.n_dyn, model.slots, model.drag_model, model.area, model.length,
                                     model.inertia, model.site, model.dtemp)
        z = np.empty(n_sel)
        R = np.zeros((n_sel, n_sel))
        for a in range(n_sel):
            z[a] = Z[k, idx[a]]
            R[a, a] = noise_var(carry, noise, idx[a]) + extra[idx[a]]
        zbar, Cz, Pxz = ukf.update_terms_k(x, sigmas, zs, noise.wm, noise.wc)
        xu, Pu, y, S, q = ukf.update_with_k(x, P, zbar, Cz, Pxz, z, R)
        n_out = 0
        n_weigh = 0
        if gating > 0.0:
            for a in range(n_sel):
                j = idx[a]
                if extra[j] > 0.0:
                    continue  # weighed down already
                ratio = abs(y[a]) / np.sqrt(S[a, a])
                out_now[j] = ratio > gating
                if out_now[j] and not exempt[j]:
                    n_out += 1
                elif ratio > FAULT_WEIGHT * gating:
                    # taken while it stays out, but far beyond what the vehicle does between two
                    # samples: its variance is raised until the reading is FAULT_WEIGHT gates
                    # out, so a fault that lasts several samples moves the state by a bounded
                    # step each, the smaller the further out it is
                    extra[j] = y[a] ** 2 / (FAULT_WEIGHT * gating) ** 2 - S[a, a]
                    n_weigh += 1
        if n_weigh > 0 and (n_out == 0 or (n_out > 1 and readings.manoeuvre[k])):
            continue  # again with the weighed-down variances, before the update is taken
        if n_out == 0 or (n_out > 1 and readings.manoeuvre[k]):
            for a in range(n_sel):
                out.innov[k, idx[a]] = y[a]
                out.innov_std[k, idx[a]] = np.sqrt(S[a, a])
            out.nis[k] = q / n_sel
            if cfg.adapt_time > 0.0:
                xu, Pu = adapted_update(x, P, zbar, Cz, Pxz, z, idx, xu, Pu, y, S, R, k, t, noise, cfg, carry, out, extra,
                                        gating)
            _assign(x, P, xu, Pu)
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
                carry.rejected_since[j] = np.nan
        else:
            out.rejected[j] += 1
            if not np.isfinite(carry.rejected_since[j]):
                carry.rejected_since[j] = t[k]
    return _OK


@kernel(inline=True)
def divergence_watch_k(k, t, nis, counters, cfg):
    """Return the mean NIS over the last cfg.nis_window s if it has stayed above
    cfg.divergence_nis for cfg.divergence_time s (diverged; the time it went high is in
    counters), else 0.0."""
    w0 = int(counters[_NIS_START])
    while t[w0] < t[k] - cfg.nis_window:
        w0 += 1
    counters[_NIS_START] = w0
    total, count = 0.0, 0
    for i in range(w0, k + 1):
        if np.isfinite(nis[i]):
            total += nis[i]
            count += 1
    mean_nis = total / count if count else 0.0
    if mean_nis > cfg.divergence_nis:
        if not np.isfinite(counters[_HIGH_SINCE]):
            counters[_HIGH_SINCE] = t[k]
        if t[k] - counters[_HIGH_SINCE] >= cfg.divergence_time:
            return mean_nis
    else:
        counters[_HIGH_SINCE] = np.nan
    return 0.0


@kernel
def _run_steps(k0, k1, readings, reads, model, noise, cfg, carry, out):
    """Run steps k0..k1-1 of the filter (see :func:`run`): predict, gated update, watch;
    ``carry`` and ``out`` are updated in place. Return (status, value): _OK, or why it
    stopped (the step in carry.counters[_STEP]; for _DIVERGED the mean NIS)."""
    t = readings.t
    x, P = carry.x, carry.P
    keep = out.P_history.shape[0] > 0
    for k in range(k0, k1):
        carry.counters[_STEP] = k
        if k > 0:
            xp, Pp, kind, amount = predict_k(x, P, t[k] - t[k - 1], readings.held[k - 1], readings.mass[k - 1], model, noise,
                                             cfg)
            _record_repair(out, carry.counters, k, kind, amount)
            if kind == ukf.REPAIR_FAILED:
                return _BROKE_DOWN, 1.0
            _assign(x, P, xp, Pp)
        if gated_update_k(k, readings, reads, model, noise, cfg, carry, out) != _OK:
            return _BROKE_DOWN, 1.0
        finite = True
        for i in range(x.size):
            out.x[k, i] = x[i]
            out.std[k, i] = np.sqrt(max(P[i, i], 0.0))
            finite = finite and np.isfinite(x[i])
        for i in range(x.size):
            for j in range(x.size):
                finite = finite and np.isfinite(P[i, j])
                if keep:
                    out.P_history[k, i, j] = P[i, j]
        if not finite:
            return _NON_FINITE, 0.0
        mean_nis = divergence_watch_k(k, t, out.nis, carry.counters, cfg)
        if mean_nis > 0.0:
            return _DIVERGED, mean_nis
        all_dropped = True
        for a in range(carry.dropped_at.size):
            all_dropped = all_dropped and np.isfinite(carry.dropped_at[a])
        if all_dropped:
            return _NO_CHANNELS, 0.0
    return _OK, 0.0
