"""The readings and the elevator as the identification filter takes them.

Before filtering, identify cleans what the filter's innovation gate cannot yet judge: isolated
spikes in the first seconds of the window, while the state is still settling, and spikes in
the elevator (an input, which the gate never sees); and it estimates the elevator from its
noisy readings where the log resolves the surface's motion (:mod:`rocketid_cli.core.inputs`).
"""

from __future__ import annotations

import numpy as np

from ..core import inputs
from ..core.eom import dynamic_pressure
from .common import fill_gaps, present
from .idsetup import FAST_ELEVATOR, NOISE_FLOOR, mad_noise

EARLY_SPIKE_SIGMAS = 10.0


def early_spikes(Z, t, channels, R, gate_after, moved=None) -> dict:
    """Blank (NaN, in place) the isolated spikes of each channel in ``Z`` before the filter's
    gate applies (its first ``gate_after`` s, while the state is still settling): readings more
    than EARLY_SPIKE_SIGMAS noise sigmas off the mean of their agreeing neighbours. Return
    {channel: count} of those blanked. Later spikes are the innovation gate's. A reading within
    two samples of a commanded manoeuvre (``moved``, (K,)) is the vehicle answering it (a doublet
    shows in a_y and the gyro as a one-sample peak) and is kept; and this is not called where the
    log does not resolve the elevator's motion."""
    early = t < t[0] + gate_after
    if moved is not None and moved.any():
        near = np.convolve(moved.astype(float), np.ones(5), mode="same") > 0
        early = early & ~near
    counts = {}
    for j, c in enumerate(channels):
        mask = inputs.isolated_spikes(Z[:, j], R[c], EARLY_SPIKE_SIGMAS) & early
        if mask.any():
            Z[mask, j] = np.nan
            counts[c] = int(mask.sum())
    return counts


def elevator_input(sub, t, reversals, params, priors, vehicle, tuning, smooth, lag, warnings):
    """Return (the elevator the filter takes (K,), its metadata record) from the window's
    readings: isolated spikes the gyro did not feel replaced from their neighbours, then the
    fixed-lag estimate where the log resolves the surface (core.inputs). Appends warnings."""
    raw = sub["elevator"].to_numpy(dtype=float)
    if "elevator" in tuning.get("noise", {}):
        sigma_e, source = float(tuning["noise"]["elevator"]), "tuning"
    else:
        sigma_e, source = mad_noise(raw, NOISE_FLOOR["elevator"]), "estimated"
    spikes = inputs.isolated_spikes(raw, sigma_e)
    # Without the gyro's word, or at a rate that does not resolve the surface's motion (where
    # a short deflection is one sample), a deflection cannot be told from a spike: keep them.
    if spikes.any() and reversals <= FAST_ELEVATOR and "cm_delta_e" in params and present(sub, "pitch_rate") \
            and present(sub, "velocity"):
        qbar = dynamic_pressure(sub["altitude"].to_numpy(dtype=float), sub["velocity"].to_numpy(dtype=float),
                                vehicle.site_altitude)
        sensitivity = priors["cm_delta_e"][0][0] * qbar * vehicle.reference_area * vehicle.reference_length / vehicle.inertia
        spikes &= ~inputs.felt(spikes, t, raw, sub["pitch_rate"].to_numpy(dtype=float), sensitivity)
    else:
        spikes[:] = False
    if spikes.any():
        raw = np.where(spikes, np.nan, raw)
        warnings.append(f"{int(spikes.sum())} elevator readings were isolated spikes (over {inputs.SPIKE_SIGMAS:g} "
                        f"noise sigmas off their neighbours) and were replaced from their neighbours")
    elevator = fill_gaps(t, raw)
    record = {"smoothing": "off", "noise_sigma": sigma_e, "noise_source": source, "unit": "rad",
              "spikes_replaced": int(spikes.sum())}
    if smooth and np.isfinite(raw).sum() >= 10:
        estimate, intensity, kept = inputs.smooth_input(t, raw, sigma_e, lag)
        ok = np.isfinite(raw)
        record.update({"lag_s": lag, "intensity_rad2_per_s3": intensity, "variance_kept": kept,
                       "rms_change": float(np.sqrt(np.mean((estimate[ok] - raw[ok]) ** 2)))})
        if kept < inputs.WORTH_IT:
            elevator, record["smoothing"] = estimate, "fixed-lag integrated random walk"
        else:
            record["smoothing"] = (f"off: the estimate would keep {100 * kept:.0f} % of the noise's variance; "
                                   "this log does not resolve the surface's motion well enough")
    return elevator, record
