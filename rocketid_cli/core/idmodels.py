"""Process and measurement models of the identification filter (paper eqs. 1, 3, 4, 9).

The filter state is the model's dynamic states, then its aerodynamic parameters (random
walks), then the sensor biases it estimates (random walks):

    full, lumped:  [h, V, phi, alpha, omega] + parameters + biases
    drag:          [h, V, gamma] + [cd0] + biases

Every function takes the sigma points ``X`` of shape (N, n) and returns an array with N
rows: one call covers all 2n+1 points. The zero-lift point mass of the drag model is

    dh/dt = V sin(gamma),  dV/dt = -D/m - g sin(gamma),  dgamma/dt = -(g/V - V/r) cos(gamma)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import aero, eom
from .atmosphere import isa
from .earth import R_EARTH, gravity
from .rk4 import rk4_step

DYNAMIC = {
    "full": ("altitude", "velocity", "pitch", "alpha", "pitch_rate"),
    "lumped": ("altitude", "velocity", "pitch", "alpha", "pitch_rate"),
    "drag": ("altitude", "velocity", "flight_path"),
}
PARAMETERS = {"full": aero.FULL, "lumped": aero.LUMPED, "drag": aero.DRAG}
MIN_SPEED = 1.0  # m/s: sigma points below this are held here in the equations (no division by ~0)


@dataclass(frozen=True)
class Airframe:
    """Vehicle constants the equations need (SI)."""

    reference_area: float
    reference_length: float
    inertia: float
    site_altitude: float


@dataclass(frozen=True)
class Layout:
    """Which states the filter carries, in order."""

    model: str
    params: tuple  # parameter names carried (a subset of the model's, e.g. no delta_e terms without an elevator)
    biases: tuple  # measurement channels with a bias state

    @property
    def dynamic(self) -> tuple:
        return DYNAMIC[self.model]

    @property
    def names(self) -> tuple:
        return self.dynamic + self.params + tuple(f"bias_{b}" for b in self.biases)

    @property
    def n(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def n_dyn(self) -> int:
        return len(self.dynamic)


def _full_params(layout: Layout, X):
    """Return the (N, 7) or (N, 6) parameter array of the model, zeros for terms not carried."""
    names = PARAMETERS[layout.model]
    n_dyn = len(DYNAMIC[layout.model])
    if layout.params == names:  # every term carried: a view of the state
        return X[:, n_dyn:n_dyn + len(names)]
    out = np.zeros((X.shape[0], len(names)))
    for j, name in enumerate(names):
        if name in layout.params:
            out[:, j] = X[:, n_dyn + layout.params.index(name)]
    return out


def coefficients(layout: Layout, X, elevator, airframe: Airframe):
    """Return (cl, cd, cm) of the model at sigma points ``X`` with elevator ``elevator`` (rad)."""
    if layout.model == "drag":
        cd = X[:, layout.n_dyn]
        zero = np.zeros_like(cd)
        return zero, cd, zero
    p = _full_params(layout, X)
    v = np.maximum(X[:, 1], MIN_SPEED)
    fn = aero.full_coefficients if layout.model == "full" else aero.lumped_coefficients
    return fn(p, X[:, 3], elevator, X[:, 4], v, airframe.reference_length)


def _loads(layout, X, elevator, airframe):
    _, _, rho, _ = isa(X[:, 0] + airframe.site_altitude)
    q = 0.5 * rho * X[:, 1] ** 2
    cl, cd, cm = coefficients(layout, X, elevator, airframe)
    return eom.loads(q, cl, cd, cm, airframe.reference_area, airframe.reference_length)


def derivatives(layout: Layout, X, elevator, mass, airframe: Airframe):
    """Return d/dt of the dynamic states, shape (N, n_dyn)."""
    lift, drag, moment = _loads(layout, X, elevator, airframe)
    if layout.model == "drag":
        h, v, gamma = X[:, 0], np.maximum(X[:, 1], MIN_SPEED), X[:, 2]
        g = gravity(h + airframe.site_altitude)
        r = R_EARTH + airframe.site_altitude + h
        return np.stack([v * np.sin(gamma), -drag / mass - g * np.sin(gamma), -(g / v - v / r) * np.cos(gamma)], axis=1)
    x = X[:, :5].copy()
    x[:, 1] = np.maximum(x[:, 1], MIN_SPEED)
    return eom.rhs(x, lift, drag, moment, 0.0, mass, airframe.inertia, airframe.site_altitude)


def propagate(layout: Layout, X, dt, n_sub, elevator, mass, airframe: Airframe):
    """Integrate every sigma point over ``dt`` with ``n_sub`` RK4 substeps; parameters and biases are held."""
    h = dt / n_sub
    out = X.copy()
    dyn = X[:, : layout.n_dyn]

    def f(_t, d):
        full = np.concatenate([d, X[:, layout.n_dyn:]], axis=1)
        return derivatives(layout, full, elevator, mass, airframe)

    for _ in range(n_sub):
        dyn = rk4_step(f, 0.0, dyn, h)
    out[:, : layout.n_dyn] = dyn
    return out


def measure(layout: Layout, X, channels, elevator, mass, airframe: Airframe):
    """Return the predicted readings of ``channels`` at sigma points ``X``, shape (N, len(channels))."""
    cols = []
    loads = None
    for ch in channels:
        if ch in ("accel_x", "accel_y"):
            if loads is None:
                loads = _loads(layout, X, elevator, airframe)
            lift, drag, _ = loads
            alpha = X[:, 3] if layout.model != "drag" else 0.0
            ax, ay = eom.specific_force(alpha, lift, drag, 0.0, mass)
            value = ax if ch == "accel_x" else ay
        elif ch == "altitude":
            value = X[:, 0]
        elif ch == "velocity":
            value = X[:, 1]
        elif ch in ("pitch", "alpha", "pitch_rate"):
            value = X[:, layout.index(ch)]
        else:
            raise ValueError(f"no measurement model for channel {ch!r}")
        if ch in layout.biases:
            value = value + X[:, layout.index(f"bias_{ch}")]
        cols.append(np.broadcast_to(value, (X.shape[0],)))
    return np.stack(cols, axis=1)


def flight_path(layout: Layout, X):
    """Return gamma (rad) at states ``X``."""
    if layout.model == "drag":
        return X[:, 2]
    return X[:, 2] - X[:, 3]
