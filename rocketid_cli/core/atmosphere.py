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

G0 = 9.80665  # m/s², standard gravity
R_AIR = 287.05287  # J/(kg K), specific gas constant of dry air (R*/M)
GAMMA = 1.4  # ratio of specific heats
R0_GEOPOTENTIAL = 6356766.0  # m, the radius used for geopotential altitude in USSA-1976

# Layer bases: geopotential altitude (m), temperature (K), lapse rate (K/m).
_H_BASE = np.array([0.0, 11000.0, 20000.0, 32000.0])
_T_BASE = np.array([288.15, 216.65, 216.65, 228.65])
_LAPSE = np.array([-0.0065, 0.0, 0.001, 0.0028])
P0 = 101325.0  # Pa, sea-level pressure
T0 = 288.15  # K, sea-level temperature


def _base_pressures() -> np.ndarray:
    p = [P0]
    for i in range(len(_H_BASE) - 1):
        dh = _H_BASE[i + 1] - _H_BASE[i]
        p.append(_layer_pressure(p[-1], _T_BASE[i], _LAPSE[i], dh))
    return np.array(p)


def _layer_pressure(p_b, t_b, lapse, dh):
    if lapse == 0.0:
        return p_b * np.exp(-G0 * dh / (R_AIR * t_b))
    return p_b * ((t_b + lapse * dh) / t_b) ** (-G0 / (R_AIR * lapse))


_P_BASE = _base_pressures()


def geopotential(altitude):
    """Return geopotential altitude (m) for geometric altitude above sea level (m)."""
    z = np.asarray(altitude, dtype=float)
    return R0_GEOPOTENTIAL * z / (R0_GEOPOTENTIAL + z)


def isa(altitude):
    """Return (temperature K, pressure Pa, density kg/m³, speed of sound m/s).

    ``altitude`` is geometric altitude above mean sea level in metres, any shape.
    Below sea level the troposphere is extended; above 47 km geopotential the
    top layer is extended (no small rocket gets there).
    """
    h = geopotential(altitude)
    if h.size and _H_BASE[1] > h.max() and h.min() > -2000.0:  # all in the troposphere: the common case, fast
        temperature = T0 + _LAPSE[0] * h
        pressure = P0 * (temperature / T0) ** (-G0 / (R_AIR * _LAPSE[0]))
        return temperature, pressure, pressure / (R_AIR * temperature), np.sqrt(GAMMA * R_AIR * temperature)
    layer = np.clip(np.searchsorted(_H_BASE, h, side="right") - 1, 0, len(_H_BASE) - 1)
    t_b = _T_BASE[layer]
    lapse = _LAPSE[layer]
    p_b = _P_BASE[layer]
    dh = h - _H_BASE[layer]
    temperature = t_b + lapse * dh
    isothermal = lapse == 0.0
    safe_lapse = np.where(isothermal, 1.0, lapse)
    with np.errstate(over="ignore", invalid="ignore"):
        p_grad = p_b * (temperature / t_b) ** (-G0 / (R_AIR * safe_lapse))
    p_iso = p_b * np.exp(-G0 * dh / (R_AIR * t_b))
    pressure = np.where(isothermal, p_iso, p_grad)
    density = pressure / (R_AIR * temperature)
    sound = np.sqrt(GAMMA * R_AIR * temperature)
    return temperature, pressure, density, sound


def density(altitude):
    """Return air density (kg/m³) at geometric altitude above sea level (m)."""
    return isa(altitude)[2]


def speed_of_sound(altitude):
    """Return the speed of sound (m/s) at geometric altitude above sea level (m)."""
    return isa(altitude)[3]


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
