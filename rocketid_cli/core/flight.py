"""A guided small solid rocket in the pitch plane: the simulator behind ``rocketid simulate``.

The integrated state ``s`` has shape ``(..., 10)``:

    0 downrange x (m)    1 altitude h (m)    2 airspeed V (m/s)   3 pitch phi (rad)
    4 alpha (rad)        5 pitch rate omega (rad/s)               6..9 fin angles d1..d4 (rad)

Columns 1..5 follow :mod:`rocketid_cli.core.eom`; dx/dt = V cos(gamma) R_e / r. Each fin
has a servo: a first-order lag with time constant tau, a rate limit and a position
limit (the command is clipped to the position limit),

    d(delta_i)/dt = clip((clip(c_i, -max, max) - delta_i) / tau, -rate, rate),

and the fins mix into the elevator as de = (d1 + d2 - d3 - d4)/4 (paper §2). On the
launch rail alpha = omega = 0 and the pitch is held at the launch elevation; the rail
carries the weight's normal component and holds the rocket until thrust exceeds the
weight's axial component.

The aerodynamics come from a callable ``aero(mach, alpha, elevator) -> (..., 4)`` giving
(cd, cl, cm, cm_q); the total moment coefficient is cm + cm_q omega L_ref / V.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import aero as aero_model
from . import eom
from .earth import R_EARTH, gravity
from .rk4 import rk4_step

X, H, V, PHI, ALPHA, OMEGA = range(6)
FINS = slice(6, 10)
FIN_MIX = np.array([0.25, 0.25, -0.25, -0.25])
FIN_SIGN = np.array([1.0, 1.0, -1.0, -1.0])  # fin commands for a pure elevator input


@dataclass(frozen=True)
class Motor:
    """Thrust curve (time after ignition s, thrust N), linear between points, zero outside."""

    time: np.ndarray
    thrust: np.ndarray
    propellant_mass: float  # kg, burnt in proportion to impulse delivered

    def thrust_at(self, t):
        """Return thrust (N) at time after ignition ``t`` (s)."""
        return np.interp(t, self.time, self.thrust, left=0.0, right=0.0)

    def __post_init__(self):
        dt_seg = np.diff(self.time)
        cumulative = np.concatenate([[0.0], np.cumsum(dt_seg * 0.5 * (self.thrust[1:] + self.thrust[:-1]))])
        object.__setattr__(self, "_slope", np.diff(self.thrust) / dt_seg)
        object.__setattr__(self, "_cumulative", cumulative)

    def impulse_fraction(self, t):
        """Return the fraction of total impulse delivered by time ``t`` (s) after ignition.

        The thrust is linear on each segment, so the impulse is exact:
        I(t) = I_i + T_i (t - t_i) + slope_i (t - t_i)² / 2.
        """
        tc = np.minimum(np.maximum(t, self.time[0]), self.time[-1])
        i = np.minimum(np.searchsorted(self.time, tc, side="right") - 1, len(self._slope) - 1)
        tau = tc - self.time[i]
        impulse = self._cumulative[i] + self.thrust[i] * tau + 0.5 * self._slope[i] * tau**2
        return impulse / self._cumulative[-1]

    @property
    def burn_time(self) -> float:
        """Time after ignition at which the thrust curve ends (s)."""
        return float(self.time[-1])


@dataclass(frozen=True)
class FlightSetup:
    """Everything the simulator needs, in SI units (built from the vehicle file)."""

    dry_mass: float  # kg, the unpowered mass
    dry_inertia: float  # kg m², I_z unpowered; scaled with mass while propellant burns
    reference_area: float
    reference_length: float
    site_altitude: float
    motor: Motor
    elevation: float  # rad, launch rail elevation
    rail_length: float  # m
    ignition_time: float  # s, log time of ignition (pad samples before it)
    max_time: float  # s, end of the simulation if the rocket has not landed
    controller_start: float  # s after ignition
    controller_rate_hz: float
    kp: float  # rad of elevator per rad of pitch error
    kd: float  # rad of elevator per rad/s of pitch rate
    program_time: np.ndarray  # s after ignition
    program_pitch: np.ndarray  # rad
    switch_time: float  # s after ignition; the guidance program changes here
    program_after_time: np.ndarray
    program_after_pitch: np.ndarray
    servo_tau: float  # s
    servo_rate: float  # rad/s
    servo_max: float  # rad
    fin_offsets: np.ndarray = field(default_factory=lambda: np.zeros(4))  # rad, fin misalignment
    doublet_times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s after ignition
    doublet_amplitude: float = 0.0  # rad
    doublet_duration: float = 0.0  # s, whole doublet (+A then -A)


def pitch_command(setup: FlightSetup, t_ign):
    """Return the guidance program's pitch command (rad) at time after ignition ``t_ign``."""
    if t_ign < setup.switch_time:
        return float(np.interp(t_ign, setup.program_time, setup.program_pitch))
    return float(np.interp(t_ign, setup.program_after_time, setup.program_after_pitch))


def excitation(setup: FlightSetup, t_ign):
    """Return the doublet excitation (rad of elevator) at time after ignition ``t_ign``."""
    if setup.doublet_amplitude == 0.0 or setup.doublet_duration <= 0.0:
        return 0.0
    since = t_ign - setup.doublet_times
    half = 0.5 * setup.doublet_duration
    value = np.where((since >= 0) & (since < half), 1.0, 0.0) - np.where((since >= half) & (since < 2 * half), 1.0, 0.0)
    return setup.doublet_amplitude * float(value.sum())


def mass_inertia(setup: FlightSetup, t_ign):
    """Return (mass kg, inertia kg m²) at time after ignition (arrays or floats)."""
    burnt = setup.motor.impulse_fraction(t_ign)
    mass = setup.dry_mass + setup.motor.propellant_mass * (1.0 - burnt)
    return mass, setup.dry_inertia * mass / setup.dry_mass


def aero_state(setup: FlightSetup, s, aero):
    """Return (q, mach, elevator, cd, cl, cm_total) for states ``s`` (..., 10)."""
    q, mach = eom.air_data(s[..., H], s[..., V], setup.site_altitude)
    elevator = s[..., FINS] @ FIN_MIX
    coeffs = aero(mach, s[..., ALPHA], elevator)
    v = np.maximum(s[..., V], 1e-3)
    cm = aero_model.damped_moment(coeffs[..., 2], coeffs[..., 3], s[..., OMEGA], v, setup.reference_length)
    return q, mach, elevator, coeffs[..., 0], coeffs[..., 1], cm


def rhs(setup: FlightSetup, t_ign, s, command, on_rail, aero):
    """Return ds/dt (..., 10) at time after ignition ``t_ign`` with fin commands ``command`` (4,)."""
    thrust = setup.motor.thrust_at(t_ign)
    mass, inertia = mass_inertia(setup, t_ign)
    q, _, _, cd, cl, cm = aero_state(setup, s, aero)
    lift, drag, moment = eom.loads(q, cl, cd, cm, setup.reference_area, setup.reference_length)
    ds = np.zeros_like(s)
    h, v = s[..., H], s[..., V]
    r = R_EARTH + setup.site_altitude + h
    gamma = s[..., PHI] - s[..., ALPHA]
    if on_rail:
        g = gravity(h + setup.site_altitude)
        accel = (thrust - drag) / mass - g * np.sin(gamma)
        accel = np.where((v <= 0.0) & (accel < 0.0), 0.0, accel)
        ds[..., H] = v * np.sin(gamma)
        ds[..., V] = accel
    else:
        ds[..., H:OMEGA + 1] = eom.rhs(s[..., H:OMEGA + 1], lift, drag, moment, thrust, mass, inertia, setup.site_altitude)
    ds[..., X] = v * np.cos(gamma) * (R_EARTH + setup.site_altitude) / r
    target = np.clip(command, -setup.servo_max, setup.servo_max)
    ds[..., FINS] = np.clip((target - s[..., FINS]) / setup.servo_tau, -setup.servo_rate, setup.servo_rate)
    return ds


@dataclass
class Trajectory:
    """The fine-step history of a simulated flight (arrays of shape (n,) or (n, 10))."""

    time: np.ndarray  # s, log time
    state: np.ndarray
    on_rail: np.ndarray  # bool
    liftoff_time: float
    rail_exit_time: float
    burnout_time: float
    landed: bool


def fly(setup: FlightSetup, aero, dt, end_time=None, progress=None):
    """Integrate the flight with fixed-step RK4 of step ``dt`` (s) from the pad to landing.

    The log starts at t = 0 with the rocket on the pad; ignition is at
    ``setup.ignition_time``. Integration stops when the rocket is back at the launch
    altitude, or at ``end_time`` (default ``setup.max_time``). ``progress(fraction)`` is
    called now and then.
    """
    t_end = setup.max_time if end_time is None else end_time
    n_max = int(np.ceil(t_end / dt - 1e-9)) + 1
    states = np.empty((n_max, 10))
    rail = np.empty(n_max, dtype=bool)
    s = np.zeros(10)
    s[PHI] = setup.elevation
    s[FINS] = 0.0
    command = np.array(setup.fin_offsets, dtype=float)
    next_tick = setup.controller_start
    tick = 1.0 / setup.controller_rate_hz
    on_rail = True
    liftoff = rail_exit = np.nan
    landed = False
    n = 0
    for k in range(n_max):
        t = k * dt
        t_ign = t - setup.ignition_time
        states[k] = s
        if on_rail and np.hypot(s[X], s[H]) >= setup.rail_length:
            on_rail = False
            rail_exit = t
        if np.isnan(liftoff) and s[V] > 0.0:
            liftoff = t - dt
        if not on_rail and s[H] < 0.0:
            landed = True
            n = k + 1
            rail[k] = on_rail
            break
        if not on_rail and t_ign >= next_tick - 1e-12:
            error = s[PHI] - pitch_command(setup, t_ign)
            de = setup.kp * error + setup.kd * s[OMEGA] + excitation(setup, t_ign)
            command = de * FIN_SIGN + setup.fin_offsets
            next_tick += tick * max(1, np.floor((t_ign - next_tick) / tick) + 1)
        rail[k] = on_rail
        n = k + 1
        if k == n_max - 1:
            break
        s = rk4_step(lambda tt, ss: rhs(setup, tt - setup.ignition_time, ss, command, on_rail, aero), t, s, dt)
        if on_rail:
            s[ALPHA] = 0.0
            s[OMEGA] = 0.0
            s[PHI] = setup.elevation
            s[V] = max(s[V], 0.0)
        if progress is not None and k % 200 == 0:
            progress(min(t / t_end, 1.0), f"t = {t:.0f} s of flight, altitude {s[H]:.0f} m")
    burnout = setup.ignition_time + setup.motor.burn_time
    return Trajectory(
        time=np.arange(n) * dt,
        state=states[:n].copy(),
        on_rail=rail[:n].copy(),
        liftoff_time=float(liftoff),
        rail_exit_time=float(rail_exit),
        burnout_time=float(burnout),
        landed=landed,
    )


def derived(setup: FlightSetup, traj: Trajectory, aero):
    """Return the derived quantities along a trajectory as a dict of arrays (n,).

    Keys: elevator, flight_path, thrust, mass, mach, dynamic_pressure, cl, cd, cm,
    accel_x, accel_y (specific force, including the rail's reaction while on the rail).
    """
    s = traj.state
    t_ign = traj.time - setup.ignition_time
    thrust = setup.motor.thrust_at(t_ign)
    mass, _ = mass_inertia(setup, t_ign)
    q, mach, elevator, cd, cl, cm = aero_state(setup, s, aero)
    lift, drag, _ = eom.loads(q, cl, cd, cm, setup.reference_area, setup.reference_length)
    ax, ay = eom.specific_force(s[:, ALPHA], lift, drag, thrust, mass)
    # On the rail the rail carries the weight's normal component, and on the pad also
    # its axial one: the accelerometer reads -g resolved in body axes plus (T - D)/m.
    g = gravity(s[:, H] + setup.site_altitude)
    gamma = s[:, PHI] - s[:, ALPHA]
    held = traj.on_rail & (s[:, V] <= 0.0) & ((thrust - drag) / mass < g * np.sin(gamma))
    ax = np.where(held, g * np.sin(gamma), ax)
    ay = np.where(traj.on_rail, g * np.cos(gamma), ay)
    return {
        "elevator": elevator,
        "flight_path": gamma,
        "thrust": thrust,
        "mass": mass,
        "mach": mach,
        "dynamic_pressure": q,
        "cl": cl,
        "cd": cd,
        "cm": cm,
        "accel_x": ax,
        "accel_y": ay,
    }
