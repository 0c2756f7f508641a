"""The identification table and its metadata from a filter run: one row per step with the
states, parameters, biases and delays and their sigma, the coefficients along the flight, the
innovations and the NIS; the final estimates, correlations, convergence time and delays.
"""

from __future__ import annotations

import numpy as np

from ..core import idmodels
from ..core.atmosphere import isa
from .idsetup import BOOST_LAGS

CONVERGED_SIGMA = 0.05  # relative sigma under which a parameter counts as identified
CONVERGED_BAND = 0.05  # and its estimate moves by less than this fraction
CONVERGED_HOLD = 2.0  # over this many seconds


def delay_record(probed, carried, boost_lag) -> dict:
    """The metadata's ``delays``: {channel: value (s), std, unit, source} from the first pass's
    probe of a dropped delay state (``probed``), the final estimate of a carried one
    (``carried``) and the delay fitted to the boost that was taken out of the altitude first."""
    out = {}
    for ch, p in {**probed, **carried}.items():
        out[ch] = {"value": p["value"], "std": p["std"], "unit": "s",
                   "source": p.get("source", "estimated in flight")}
    if boost_lag is not None:
        a = out.get("altitude")
        if a is None:  # no delay state (the drag model)
            state = ""
        elif "altitude" in carried:
            state = f"; then {a['value']:+.4g} s {a['source']}"
        else:
            state = f"; the rest ({a['value']:+.4g} s) {a['source'].replace('estimated in a first filter pass; ', '')}"
        step = float(BOOST_LAGS[1] - BOOST_LAGS[0])
        out["altitude"] = {"value": float(boost_lag + (a["value"] if a is not None and "altitude" in carried else 0.0)),
                           "std": a["std"] if a is not None else step, "unit": "s",
                           "source": f"fitted to the boost ({boost_lag:.3f} s, on a {step:g} s grid) and taken out of the "
                                     "readings" + state}
    return out


def columns(layout, result, t, elevator, mass, airframe, channels):
    x, s = result.x, result.std
    cols = {"time": t}
    for name in layout.dynamic:
        cols[name] = x[:, layout.index(name)]
    cols["flight_path"] = idmodels.flight_path(layout, x)
    for name in layout.extras:
        cols[name] = x[:, layout.index(name)]
        cols[f"{name}_std"] = s[:, layout.index(name)]
    cl, cd, cm = idmodels.coefficients(layout, x, elevator, airframe)
    if layout.model != "drag":
        cols["cl"] = cl
    cols["cd"] = cd
    if layout.model != "drag":
        cols["cm"] = cm
    cols["mach"] = x[:, 1] / isa(x[:, 0] + airframe.site_altitude)[3]
    for j, c in enumerate(channels):
        cols[f"innov_{c}"] = result.innovations[:, j]
        cols[f"innov_{c}_std"] = result.innovation_std[:, j]
    cols["nis"] = result.nis
    return cols


def smoothed(layout, x_s, s_s, t, elevator, airframe, columns):
    """Add the smoother's histories as smoothed_<name> columns; return its summary for the metadata.

    The summary gives each parameter's smoothed estimate averaged over the window (a constant
    parameter's best offline value) with the mean of its smoothed sigma.
    """
    for name in layout.names:
        i = layout.index(name)
        columns[f"smoothed_{name}"] = x_s[:, i]
        if name not in layout.dynamic:
            columns[f"smoothed_{name}_std"] = s_s[:, i]
    cl, cd, cm = idmodels.coefficients(layout, x_s, elevator, airframe)
    columns["smoothed_cd"] = cd
    if layout.model != "drag":
        columns["smoothed_cl"], columns["smoothed_cm"] = cl, cm
    return {
        "method": "unscented Rauch-Tung-Striebel smoother over the filter's history (offline; the online filter above is the paper's method)",
        "parameters": {name: {"value": float(np.mean(x_s[:, layout.index(name)])), "std": float(np.mean(s_s[:, layout.index(name)]))}
                       for name in layout.extras},
    }


def summary(layout, result, t):
    """Final estimates, correlations and the convergence time."""
    P = result.P_final
    d = np.sqrt(np.maximum(np.diag(P), 1e-300))
    corr = P / np.outer(d, d)
    est = list(layout.extras)
    idx = [layout.index(n) for n in est]
    params = {}
    for n, i in zip(est, idx):
        v, s = float(result.x[-1, i]), float(d[i])
        params[n] = {"value": v, "std": s, "rel_std_pct": 100.0 * s / abs(v) if v != 0 else float("inf")}
    sub = corr[np.ix_(idx, idx)]
    pairs = [{"a": est[i], "b": est[j], "r": float(sub[i, j])} for i in range(len(est)) for j in range(i + 1, len(est))
             if abs(sub[i, j]) > 0.9]
    # converged_at: the first time from which every well-identified force parameter (cl_*, cd*)
    # keeps its relative sigma under 5 % to the end of the window, and moves by less than 5 %
    # over the next 2 s (steady, while still free to follow a slow Mach dependence).
    force = [n for n in layout.params if n.startswith(("cl", "cd")) and params[n]["rel_std_pct"] < 100 * CONVERGED_SIGMA]
    converged_at = None
    if force:
        ok = np.ones(t.size, dtype=bool)
        for n in force:
            i = layout.index(n)
            x, sd = result.x[:, i], result.std[:, i]
            sigma_ok = sd < CONVERGED_SIGMA * np.abs(x)
            # sigma under the limit from each time to the end
            ok &= np.flip(np.logical_and.accumulate(np.flip(sigma_ok)))
            ahead = np.searchsorted(t, t + CONVERGED_HOLD, side="right")
            steady = np.array([np.all(np.abs(x[k:ahead[k]] - x[k]) <= CONVERGED_BAND * abs(x[k])) for k in range(t.size)])
            ok &= steady & (t + CONVERGED_HOLD <= t[-1])
        k = np.flatnonzero(ok)
        converged_at = float(t[k[0]]) if k.size else None
    return {
        "parameters": params,
        "correlation": {"names": est, "matrix": sub.tolist()},
        "high_correlations": pairs,
        "converged_at": converged_at,
        "converged_definition": (f"the first time from which each of {', '.join(force) or 'no parameter'}, the force parameters "
                                 f"with final relative sigma under {100 * CONVERGED_SIGMA:g} %, keeps its relative sigma under "
                                 f"{100 * CONVERGED_SIGMA:g} % to the end of the window and moves by less than "
                                 f"{100 * CONVERGED_BAND:g} % over the next {CONVERGED_HOLD:g} s"),
    }
