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
