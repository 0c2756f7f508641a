"""A second generator of test flights, written apart from `rocketid simulate`.

Nothing here imports rocketid: the physics, the atmosphere, the controller and the sensors
are written again from the textbook so that a flight from here is not of the identification
model's structure. What differs from the model the tool fits:

- the aerodynamic derivatives depend on Mach, and lift, drag and moment have α|α| and α⁴
  terms (and drag a δe² term) that the model has not;
- the air moves: a wind that grows with height plus band-limited gusts, horizontal and
  vertical, so the angle of attack is not pitch minus the ground path;
- a flat earth with gravity falling off with height (the model's is round);
- the launch site is at 1350 m, and the log starts at liftoff: no pad samples;
- the log is a vendor's CSV: time in ms, baro altitude in ft, accelerations in g, the gyro
  in deg/s, pitch and the four fin angles in deg with a roll trim on the fins;
- the barometer lags (a first-order 0.06 s), every channel has noise, and the IMU channels
  have biases;
- ``warm=dT`` flies a day dT warmer than standard: the air's temperature falls at the standard
  lapse from the site's standard temperature plus dT, the pressure follows from hydrostatic
  balance anchored at the site's standard pressure, and the barometer reports what a logger
  computes from it, the standard atmosphere's height for the pressure (so short of the climb).

`fly()` returns the log's text, its column map, a vehicle file and the truth sampled at the
log's times. `faulty=True` doubles the biases, drops 1.5 s of rows in the coast and puts
spikes into several channels.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

G0 = 9.80665
R_EARTH = 6.371e6
R_AIR = 287.053
SITE = 1350.0  # m above sea level
ELEVATION_DEG = 82.0
RAIL = 5.0  # m
DRY_MASS = 9.5  # kg after burnout
PROPELLANT = 2.0  # kg
S_REF = math.pi * 0.05**2  # 100 mm body
L_REF = 1.9  # m
I_DRY, I_WET = 3.1, 3.6  # kg m²
THRUST = np.array([[0.0, 0.0], [0.05, 1450.0], [0.3, 1350.0], [1.5, 1200.0], [2.6, 950.0], [3.0, 250.0], [3.2, 0.0]])
BURN = 3.2
ROLL_TRIM_DEG = 0.6
DT = 0.002  # s, the integration step (every logging rate used divides it)

_IMPULSE = np.concatenate([[0.0], np.cumsum(np.diff(THRUST[:, 0]) * 0.5 * (THRUST[1:, 1] + THRUST[:-1, 1]))])


def thrust(t: float) -> float:
    return float(np.interp(t, THRUST[:, 0], THRUST[:, 1], right=0.0))


def mass(t: float) -> tuple[float, float]:
    """Mass and pitch inertia: the propellant burns in proportion to the impulse delivered."""
    i = float(np.interp(t, THRUST[:, 0], _IMPULSE))
    left = 1.0 - i / _IMPULSE[-1]
    return DRY_MASS + PROPELLANT * left, I_DRY + (I_WET - I_DRY) * left


def _air(z: float, warm: float) -> tuple[float, float]:
    """Temperature and pressure at a geometric height z (m): the ISA troposphere, or on a day
    ``warm`` K warmer, a linear lapse from the site's standard temperature plus ``warm`` with the
    pressure anchored at the site's standard pressure (hydrostatic balance, constant g)."""
    h = R_EARTH * z / (R_EARTH + z)  # geopotential
    if warm == 0.0:
        temp = 288.15 - 0.0065 * h
        return temp, 101325.0 * (temp / 288.15) ** (G0 / (0.0065 * R_AIR))
    t_site, p_site = _air(SITE, 0.0)
    h_site = R_EARTH * SITE / (R_EARTH + SITE)
    temp = t_site + warm - 0.0065 * (h - h_site)
    return temp, p_site * (temp / (t_site + warm)) ** (G0 / (0.0065 * R_AIR))


def atmosphere(z: float, warm: float = 0.0) -> tuple[float, float]:
    """Density and speed of sound at a geometric height z (m) (:func:`_air`)."""
    temp, p = _air(z, warm)
    return p / (R_AIR * temp), math.sqrt(1.4 * R_AIR * temp)


def standard_height(p: float) -> float:
    """What a logger computes from a pressure: the ISA troposphere's height for it (m)."""
    return 288.15 / 0.0065 * (1.0 - (p / 101325.0) ** (0.0065 * R_AIR / G0))


def coefficients(mach: float, alpha: float, delta: float, qhat: float) -> tuple[float, float, float]:
    """The truth: Mach-dependent derivatives with nonlinear terms in α."""
    m2 = mach * mach
    cd0 = float(np.interp(mach, [0.0, 0.3, 0.5, 0.7, 0.8, 0.9, 1.0], [0.45, 0.42, 0.41, 0.43, 0.48, 0.60, 0.72]))
    cd = cd0 + (3.2 + 1.5 * m2) * alpha**2 + 30.0 * alpha**4 + 0.8 * delta**2
    cl = 10.5 * (1 + 0.4 * m2) * alpha + 4.0 * alpha * abs(alpha) + 2.2 * (1 + 0.25 * m2) * delta
    cm = -4.0 * (1 + 0.5 * m2) * alpha - 2.5 * alpha * abs(alpha) - 7.5 * (1 + 0.2 * m2) * delta - 25.0 * qhat
    return cl, cd, cm


@dataclass
class Wind:
    """A power-law wind along the launch azimuth, with gusts from filtered white noise."""

    speed10: float
    t: np.ndarray
    gust_x: np.ndarray
    gust_z: np.ndarray

    @classmethod
    def make(cls, rng, speed10=5.0, sigma=(1.5, 0.7), tau=2.0, duration=80.0):
        """``speed10`` m/s at 10 m; gusts of ``sigma`` (horizontal, vertical) m/s, a first-order
        process of time constant ``tau`` s (the Dryden scale length at low altitude, about
        300 m, over the coast's speed: between light and moderate turbulence)."""
        t = np.arange(0.0, duration, 0.05)
        out = []
        for s in sigma:
            g = np.zeros(t.size)
            a = math.exp(-0.05 / tau)
            for k in range(1, t.size):
                g[k] = a * g[k - 1] + s * math.sqrt(1 - a * a) * rng.standard_normal()
            out.append(g)
        return cls(speed10, t, out[0], out[1])

    def at(self, t: float, height: float) -> tuple[float, float]:
        base = self.speed10 * (max(height, 1.0) / 10.0) ** 0.14
        scale = min(1.0, max(height, 0.0) / 30.0)  # no gusts on the rail
        return base + scale * float(np.interp(t, self.t, self.gust_x)), scale * float(np.interp(t, self.t, self.gust_z))


@dataclass
class Controller:
    """A pitch-program follower with doublets, run at 50 Hz; the servo is first order with a
    rate limit."""

    doublets: bool
    program: tuple = ((BURN + 0.5, 74.0), (BURN + 6.0, 60.0), (BURN + 12.0, 38.0), (BURN + 18.0, 12.0), (BURN + 24.0, -10.0))
    kp: float = 0.6
    kd: float = 0.06
    start: float = BURN + 0.5
    amplitude: float = math.radians(2.5)
    width: float = 0.2  # s, the whole doublet
    every: float = 1.2  # s
    limit: float = math.radians(10.0)
    tau: float = 0.025
    rate: float = math.radians(250.0)

    def command(self, t, theta, q):
        if t < self.start:
            return 0.0
        tt, pp = zip(*self.program)
        cmd = math.radians(float(np.interp(t, tt, pp)))
        d = -self.kp * (cmd - theta) + self.kd * q
        if self.doublets and t > self.start + 1.0:
            phase = (t - self.start - 1.0) % self.every
            if phase < self.width:
                d += self.amplitude if phase < self.width / 2 else -self.amplitude
        return max(-self.limit, min(self.limit, d))


def _rates(t, s, delta, wind, warm=0.0):
    """Derivatives of [x, z, vx, vz, theta, q] (inertial, z above sea level)."""
    _, z, vx, vz, theta, q = s
    m, inertia = mass(t)
    wx, wz = wind.at(t, z - SITE)
    ax_air, az_air = vx - wx, vz - wz
    v = math.hypot(ax_air, az_air)
    rho, a = atmosphere(z, warm)
    gam = math.atan2(az_air, ax_air)
    alpha = theta - gam
    cl, cd, cm = coefficients(v / a, alpha, delta, q * L_REF / max(v, 1.0))
    qs = 0.5 * rho * v * v * S_REF
    lift, drag, thr = qs * cl, qs * cd, thrust(t)
    fx = thr * math.cos(theta) - lift * math.sin(gam) - drag * math.cos(gam)
    fz = thr * math.sin(theta) + lift * math.cos(gam) - drag * math.sin(gam)
    g = G0 * (R_EARTH / (R_EARTH + z)) ** 2
    return np.array([vx, vz, fx / m, fz / m - g, q, qs * L_REF * cm / inertia]), (fx / m, fz / m, alpha, v / a, cl, cd, cm)


def _derivative(t, s, delta, wind, warm=0.0):
    return _rates(t, s, delta, wind, warm)[0]


def _on_rail(t, s, warm=0.0):
    """Motion along the rail: no rotation, and no sinking back before the thrust lifts it."""
    _, z, vx, vz, theta, _ = s
    m, _ = mass(t)
    v = math.hypot(vx, vz)
    rho, _ = atmosphere(z, warm)
    along = thrust(t) / m - G0 * math.sin(theta) - 0.5 * rho * v * v * S_REF * 0.45 / m
    if v <= 0.0 and along < 0.0:
        along = 0.0
    c, sn = math.cos(theta), math.sin(theta)
    return np.array([vx, vz, along * c, along * sn, 0.0, 0.0])


@functools.lru_cache(maxsize=4)
def integrate(doublets: bool, seed: int, gusts: bool = True, warm: float = 0.0) -> dict:
    """The flight from ignition to 1.5 s past apogee on the DT grid (the gusts drawn from
    ``seed``; without ``gusts`` the wind is the steady profile alone)."""
    rng = np.random.default_rng([seed, 0])
    wind = Wind.make(rng) if gusts else Wind.make(rng, sigma=(0.0, 0.0))
    ctrl = Controller(doublets)
    theta0 = math.radians(ELEVATION_DEG)
    s = np.array([0.0, SITE, 0.0, 0.0, theta0, 0.0])
    delta, cmd, t, apogee = 0.0, 0.0, 0.0, None
    rows = []
    while True:
        rail = math.hypot(s[0], s[1] - SITE) < RAIL
        if not rail and round(t / DT) % 10 == 0:  # the controller's 50 Hz
            cmd = ctrl.command(t, s[4], s[5])
        ddelta = max(-ctrl.rate, min(ctrl.rate, (cmd - delta) / ctrl.tau))
        f = functools.partial(_on_rail, warm=warm) if rail else functools.partial(_derivative, delta=delta, wind=wind,
                                                                                    warm=warm)
        k1 = f(t, s)
        k2 = f(t + DT / 2, s + DT / 2 * k1)
        k3 = f(t + DT / 2, s + DT / 2 * k2)
        k4 = f(t + DT, s + DT * k3)
        if rail:
            fx, fz = (k1[2], k1[3] + G0)
            rows.append((t, *s, delta, fx, fz, 0.0, math.hypot(s[2], s[3]) / atmosphere(s[1], warm)[1], 0.0, 0.45, 0.0, True))
        else:
            _, extra = _rates(t, s, delta, wind, warm)
            rows.append((t, *s, delta, *extra, False))
        s = s + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        delta += ddelta * DT
        t = round(t + DT, 9)
        if apogee is None and t > BURN and s[3] < 0:
            apogee = t
        if apogee is not None and t > apogee + 1.5:
            break
    cols = ("t", "x", "z", "vx", "vz", "theta", "q", "delta", "fx", "fz", "alpha", "mach", "cl", "cd", "cm", "rail")
    return {c: np.array([r[i] for r in rows]) for i, c in enumerate(cols)}


HEADER = "time_ms,baro_alt_ft,acc_x_g,acc_y_g,gyr_z_dps,pitch_deg,fin1_deg,fin2_deg,fin3_deg,fin4_deg"

MAP = """# the vendor's CSV, as a user maps it
[columns.time]
name = "time_ms"
unit = "ms"
[columns.altitude]
name = "baro_alt_ft"
unit = "ft"
[columns.accel_x]
name = "acc_x_g"
unit = "g"
[columns.accel_y]
name = "acc_y_g"
unit = "g"
[columns.pitch_rate]
name = "gyr_z_dps"
unit = "deg/s"
[columns.pitch]
name = "pitch_deg"
unit = "deg"
[columns.elevator]
names = ["fin1_deg", "fin2_deg", "fin3_deg", "fin4_deg"]
weights = [0.25, 0.25, -0.25, -0.25]
unit = "deg"
"""

VEHICLE = f"""# what the team knows of its rocket
name = "independent"
mass = {DRY_MASS}
reference_area = {S_REF:.6f}
reference_length = {L_REF}
inertia = {I_DRY}
site_altitude = {SITE}

[launch]
elevation_deg = {ELEVATION_DEG}
rail_length = {RAIL}
"""


def fly(rate_hz: float, doublets: bool, seed: int = 1, faulty: bool = False, gusts: bool = True, warm: float = 0.0,
        tell_temperature: bool = True):
    """One flight: (log text, map text, vehicle text, truth dict at the log's times). On a warm
    day the vehicle file gives the site's air temperature unless ``tell_temperature`` is false."""
    f = integrate(doublets, seed, gusts, warm)
    rng = np.random.default_rng([seed, 1, int(rate_hz), int(faulty)])  # the sensors' noise
    moving = np.flatnonzero(np.hypot(f["vx"], f["vz"]) > 0.0)
    first = int(moving[0])  # the logger starts at liftoff: no pad samples
    step = int(round(1.0 / (rate_hz * DT)))
    idx = np.arange(first, f["t"].size, step)
    t = f["t"][idx]
    n = t.size
    theta = f["theta"][idx]
    # The barometer: the height above the site, through a first-order lag, with noise.
    lag = np.empty(f["z"].size)
    lag[0] = f["z"][0]
    a = DT / 0.06
    for k in range(1, lag.size):
        lag[k] = lag[k - 1] + a * (f["z"][k] - lag[k - 1])
    scale = 2.0 if faulty else 1.0
    burning = t < BURN
    if warm == 0.0:
        height = lag[idx] - SITE
    else:  # the logger's standard-atmosphere height of the pressure, above the pad's
        pad = standard_height(_air(SITE, warm)[1])
        height = np.array([standard_height(_air(z, warm)[1]) for z in lag[idx]]) - pad
    alt = height + rng.normal(0.0, 0.6, n)
    bx = f["fx"][idx] * np.cos(theta) + f["fz"][idx] * np.sin(theta)  # specific force, body axes
    by = -f["fx"][idx] * np.sin(theta) + f["fz"][idx] * np.cos(theta)
    acc_noise = np.where(burning, 2.5, 0.15)  # m/s²: the motor's vibration
    ax = bx + scale * 0.12 + rng.normal(0.0, 1.0, n) * acc_noise
    ay = by - scale * 0.08 + rng.normal(0.0, 1.0, n) * acc_noise
    gyro = f["q"][idx] + scale * math.radians(0.3) + rng.normal(0.0, math.radians(0.25), n)
    pitch = theta + scale * math.radians(0.2) + rng.normal(0.0, math.radians(0.2), n)
    de = f["delta"][idx]
    trim = math.radians(ROLL_TRIM_DEG)
    fins = [de + trim, de - trim, -de + trim, -de - trim]
    fins = [np.round(np.degrees(x + rng.normal(0.0, math.radians(0.05), n)), 1) for x in fins]
    chans = [alt / 0.3048, ax / G0, ay / G0, np.degrees(gyro), np.degrees(pitch)]
    keep = np.ones(n, bool)
    if faulty:
        coast = np.flatnonzero(t > BURN + 6.0)
        k0 = int(coast[0])
        keep[(t >= t[k0]) & (t < t[k0] + 1.5)] = False  # a 1.5 s dropout: the logger wrote nothing
        spikes = rng.choice(np.flatnonzero(t > BURN + 1.0), size=12, replace=False)
        for j, k in enumerate(spikes):
            c = j % 4
            chans[c] = chans[c].copy()
            chans[c][k] += (4000.0, 9.0, -7.0, 400.0)[c] * (1 if j % 2 == 0 else -1)
    ms = np.round(t * 1000.0).astype(int)
    lines = [HEADER]
    for k in np.flatnonzero(keep):
        vals = [f"{chans[0][k]:.1f}", f"{chans[1][k]:.4f}", f"{chans[2][k]:.4f}", f"{chans[3][k]:.2f}", f"{chans[4][k]:.2f}"]
        vals += [f"{x[k]:.1f}" for x in fins]
        lines.append(f"{ms[k]}," + ",".join(vals))
    truth = {c: f[c][idx] for c in ("t", "mach", "alpha", "cl", "cd", "cm", "delta")}
    truth["t"] = ms / 1000.0
    vehicle = VEHICLE
    if warm != 0.0 and tell_temperature:
        vehicle = vehicle.replace(f"site_altitude = {SITE}\n", f"site_altitude = {SITE}\n"
                                  f"site_temperature = {_air(SITE, warm)[0]:.2f}   # K, the air at the pad on the day\n")
        assert "site_temperature" in vehicle
    return "\n".join(lines) + "\n", MAP, vehicle, truth
