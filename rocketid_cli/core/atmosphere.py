"""The International Standard Atmosphere (ISO 2533 / U.S. Standard Atmosphere 1976).

Layers up to 32 km geopotential altitude, which covers every small rocket. The input is the
*geometric* altitude above mean sea level, converted to geopotential altitude

    H = r0 Z / (r0 + Z),   r0 = 6 356 766 m

before the layer formulas are applied:

    T = T_b + L (H - H_b)
    p = p_b (T / T_b)^(-g0 M / (R* L))      (L != 0)
    p = p_b exp(-g0 M (H - H_b) / (R* T_b)) (L == 0)
    rho = p / (R T),  a = sqrt(gamma R T)

Inputs may be any shape; outputs have the same shape.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

G0 = 9.80665  # m/s², standard gravity
R_AIR = 287.05287  # J/(kg K), specific gas constant of dry air (R*/M)
GAMMA = 1.4  # ratio of specific heats
R0_GEOPOTENTIAL = 6356766.0  # m, the radius used for geopotential altitude in USSA-1976

# Layer bases: geopotential altitude (m), temperature (K), lapse rate (K/m).
_H_BASE = np.array([0.0, 11000.0, 20000.0, 32000.0])
_T_BASE = np.array([288.15, 216.65, 216.65, 228.65])
_LAPSE = np.array([-0.0065, 0.0, 0.001, 0.0028])
P0 = 101325.0  # Pa, sea-level pressure


def _base_pressures() -> np.ndarray:
    p = [P0]
    for i in range(len(_H_BASE) - 1):
        dh = _H_BASE[i + 1] - _H_BASE[i]
        t_b, lapse = _T_BASE[i], _LAPSE[i]
        if lapse == 0.0:
            p.append(p[-1] * np.exp(-G0 * dh / (R_AIR * t_b)))
        else:
            p.append(p[-1] * ((t_b + lapse * dh) / t_b) ** (-G0 / (R_AIR * lapse)))
    return np.array(p)


_P_BASE = _base_pressures()
_N_LAYERS = len(_H_BASE)


@kernel
def isa_point(altitude):
    """Return (temperature K, pressure Pa, density kg/m³, speed of sound m/s) at one
    geometric altitude above mean sea level (m): the layer formulas of the module docstring."""
    h = R0_GEOPOTENTIAL * altitude / (R0_GEOPOTENTIAL + altitude)
    layer = 0
    while layer < _N_LAYERS - 1 and h >= _H_BASE[layer + 1]:
        layer += 1
    t_b, lapse, p_b = _T_BASE[layer], _LAPSE[layer], _P_BASE[layer]
    dh = h - _H_BASE[layer]
    temperature = t_b + lapse * dh
    if lapse == 0.0:
        pressure = p_b * np.exp(-G0 * dh / (R_AIR * t_b))
    else:
        pressure = p_b * (temperature / t_b) ** (-G0 / (R_AIR * lapse))
    return temperature, pressure, pressure / (R_AIR * temperature), np.sqrt(GAMMA * R_AIR * temperature)


@kernel
def _isa_fill(z, out):
    for i in range(z.size):
        out[0, i], out[1, i], out[2, i], out[3, i] = isa_point(z[i])


def isa(altitude):
    """Return (temperature K, pressure Pa, density kg/m³, speed of sound m/s).

    ``altitude`` is geometric altitude above mean sea level in metres, any shape; the
    outputs have its shape. Below sea level the troposphere is extended; above 47 km
    geopotential the 32-47 km layer is extended (no small rocket gets there).
    """
    z = np.asarray(altitude, dtype=float)
    out = np.empty((4, z.size))
    _isa_fill(np.ascontiguousarray(z).reshape(-1), out)
    return tuple(out[i].reshape(z.shape) for i in range(4))


def density(altitude):
    """Return air density (kg/m³) at geometric altitude above sea level (m)."""
    return isa(altitude)[2]


def pressure(altitude):
    """Return static pressure (Pa) at geometric altitude above sea level (m)."""
    return isa(altitude)[1]


def pressure_altitude(p):
    """Return geometric altitude above sea level (m) at which the ISA pressure is ``p`` (Pa).

    The inverse of :func:`pressure`, used to turn a barometer's reading into height.
    """
    p = np.asarray(p, dtype=float)
    layer = np.clip(len(_P_BASE) - 1 - np.searchsorted(_P_BASE[::-1], p, side="left"), 0, len(_P_BASE) - 1)
    t_b = _T_BASE[layer]
    lapse = _LAPSE[layer]
    p_b = _P_BASE[layer]
    isothermal = lapse == 0.0
    safe_lapse = np.where(isothermal, 1.0, lapse)
    with np.errstate(divide="ignore", invalid="ignore"):
        dh_grad = t_b / safe_lapse * ((p / p_b) ** (-R_AIR * safe_lapse / G0) - 1.0)
        dh_iso = -R_AIR * t_b / G0 * np.log(p / p_b)
    h = _H_BASE[layer] + np.where(isothermal, dh_iso, dh_grad)
    return R0_GEOPOTENTIAL * h / (R0_GEOPOTENTIAL - h)


# --- the day's air: the standard atmosphere offset by a constant temperature --------------------
#
# A barometer measures pressure; a logger (or ingest) turns it into height through the standard
# atmosphere. On a day warmer than standard by dT, the air between two pressure levels is
# thicker by (T + dT) / T, so the geometric height gained is
#
#     dz/dh_std = (T_std(h_std) + dT) / T_std(h_std)
#
# with h_std the standard-atmosphere height of the same pressure. In the troposphere, with
# T_std(h) = T0 + L h taken on the geometric height (the geopotential correction of a term
# that is itself a few percent is below 1e-5 of it), that integrates to
#
#     z - z_site = (h_std - h_site) + (dT / L) ln(T_std(h_std) / T_std(h_site))
#
# and above the tropopause (11 km) the gain is linear at (216.65 + dT) / 216.65 (the site is below
# it: the vehicle file holds it under 9 km). The pressure at
# a height is the standard atmosphere's at its h_std, anchored at the site; the temperature is
# T_std(h_std) + dT, and the density and the speed of sound follow from those. dT = 0 is the
# standard atmosphere, bit for bit.

_T0, _L0, _H_TROPO = 288.15, -0.0065, 11000.0
_T_TROPO = _T0 + _L0 * _H_TROPO


@kernel
def _gain(h_std, site, dtemp):
    """Return the geometric height above ``site`` gained up to the standard height ``h_std``
    (both m above sea level), and its derivative d z / d h_std."""
    hi = min(h_std, _H_TROPO)
    z = (hi - site) + dtemp / _L0 * np.log((_T0 + _L0 * hi) / (_T0 + _L0 * site))
    slope = 1.0 + dtemp / (_T0 + _L0 * hi)
    if h_std > _H_TROPO:
        slope = 1.0 + dtemp / _T_TROPO
        z += (h_std - _H_TROPO) * slope
    return z, slope


@kernel
def standard_height_point(h, site, dtemp):
    """Return the standard-atmosphere height (m above sea level) whose pressure is found
    ``h`` metres (geometric) above ``site`` on a day warmer than standard by ``dtemp`` K:
    Newton's method on :func:`_gain`, two steps (below 1e-9 m up to 10 km above the site)."""
    if dtemp == 0.0:
        return h + site
    t_site = _T0 + _L0 * site
    x = site + h * t_site / (t_site + dtemp)
    for _ in range(2):
        z, slope = _gain(x, site, dtemp)
        x -= (z - h) / slope
    return x


@kernel
def air_point(h, site, dtemp):
    """Return (temperature K, pressure Pa, density kg/m³, speed of sound m/s) at ``h`` metres
    (geometric) above a site at ``site`` m above sea level, on a day whose air is ``dtemp`` K
    warmer than the standard atmosphere's (the offset atmosphere above; 0: :func:`isa_point`)."""
    if dtemp == 0.0:
        return isa_point(h + site)
    t_std, p, _, _ = isa_point(standard_height_point(h, site, dtemp))
    temperature = t_std + dtemp
    return temperature, p, p / (R_AIR * temperature), np.sqrt(GAMMA * R_AIR * temperature)


@kernel
def _air_fill(h, site, dtemp, out):
    for i in range(h.size):
        out[0, i], out[1, i], out[2, i], out[3, i] = air_point(h[i], site, dtemp)


def air(height, site=0.0, dtemp=0.0):
    """Return (temperature K, pressure Pa, density kg/m³, speed of sound m/s) at geometric
    ``height`` above the site (m, any shape), in the offset atmosphere of :func:`air_point`."""
    if dtemp == 0.0:
        return isa(np.asarray(height, dtype=float) + site)
    h = np.asarray(height, dtype=float)
    out = np.empty((4, h.size))
    _air_fill(np.ascontiguousarray(h).reshape(-1), float(site), float(dtemp), out)
    return tuple(out[i].reshape(h.shape) for i in range(4))


def temperature_offset(site, site_temperature):
    """Return the day's offset from the standard atmosphere (K), given the air's temperature at
    the site (K; None: the standard atmosphere, 0)."""
    if site_temperature is None:
        return 0.0
    return float(site_temperature) - float(isa_point(float(site))[0])


@kernel
def _height_fill(h, site, dtemp, to_geometric, out):
    for i in range(h.size):
        if not np.isfinite(h[i]):
            out[i] = np.nan
        elif to_geometric:
            out[i] = _gain(site + h[i], site, dtemp)[0]
        else:
            out[i] = standard_height_point(h[i], site, dtemp) - site


def _heights(h, site, dtemp, to_geometric):
    h = np.asarray(h, dtype=float)
    if dtemp == 0.0:
        return h.copy()
    out = np.empty(h.size)
    _height_fill(np.ascontiguousarray(h).reshape(-1), float(site), float(dtemp), to_geometric, out)
    return out.reshape(h.shape)


def geometric_height(standard_height, site, dtemp):
    """Return the geometric height above the site (m) of a standard-atmosphere height above it
    (a barometer's reading: what loggers and ingest compute), on a day ``dtemp`` K warmer than
    standard (:func:`_gain`). NaN stays NaN."""
    return _heights(standard_height, site, dtemp, True)


def standard_height(height, site, dtemp):
    """Return the standard-atmosphere height above the site (m) that a barometer reads at a
    geometric ``height`` above it (m) on a day ``dtemp`` K warmer than standard: the inverse of
    :func:`geometric_height` (:func:`standard_height_point`; what a logger would report, and
    ``simulate --stream`` sends). NaN stays NaN."""
    return _heights(height, site, dtemp, False)
