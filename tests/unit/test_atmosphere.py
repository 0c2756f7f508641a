import numpy as np
import pytest
from hypothesis import given, strategies as st

from rocketid_cli.core import atmosphere, earth
from rocketid_cli.core.eom import dynamic_pressure

# Published ISA values by geopotential altitude (ICAO Doc 7488 / USSA-1976):
# H (m): temperature K, pressure Pa, density kg/m³, speed of sound m/s.
ISA_GEOPOTENTIAL = {
    0.0: (288.15, 101325.0, 1.2250, 340.294),
    1000.0: (281.65, 89874.6, 1.11164, 336.434),
    2000.0: (275.15, 79495.2, 1.00649, 332.529),
    5000.0: (255.65, 54019.9, 0.736116, 320.529),
    11000.0: (216.65, 22632.1, 0.363918, 295.070),
}
# USSA-1976 Table I by geometric altitude Z (m).
ISA_GEOMETRIC = {
    1000.0: (281.651, 89876.3, 1.11166, 336.435),
    2000.0: (275.154, 79501.4, 1.00655, 332.532),
    5000.0: (255.676, 54048.3, 0.736429, 320.545),
    11000.0: (216.774, 22699.9, 0.364801, 295.154),
}
TOL = 1e-3  # the 0.1 %


def _geometric(h_geopotential):
    r0 = atmosphere.R0_GEOPOTENTIAL
    return r0 * h_geopotential / (r0 - h_geopotential)


@pytest.mark.parametrize("table,to_z", [(ISA_GEOPOTENTIAL, _geometric), (ISA_GEOMETRIC, lambda z: z)])
def test_isa_matches_published_values(table, to_z):
    for h, expected in table.items():
        got = atmosphere.isa(to_z(h))
        for name, g, e in zip(("temperature", "pressure", "density", "sound"), got, expected):
            rel = abs(float(g) / e - 1.0)
            assert rel < TOL, f"{name} at {h:.0f} m: expected {e}, got {float(g):.6g} ({100 * rel:.3f} % off, limit 0.1 %)"


def test_site_altitude_shifts_the_atmosphere():
    # 100 m above a site at 1500 m ASL sees the air of 1600 m ASL.
    q_site = dynamic_pressure(100.0, 50.0, site_altitude=1500.0)
    assert q_site == pytest.approx(0.5 * atmosphere.density(1600.0) * 2500.0, rel=1e-12)
    assert q_site < dynamic_pressure(100.0, 50.0)


@given(st.floats(min_value=-400.0, max_value=30000.0))
def test_pressure_altitude_inverts_pressure(z):
    assert float(atmosphere.pressure_altitude(atmosphere.pressure(z))) == pytest.approx(z, abs=1e-6)


def test_vectorised_over_any_shape():
    h = np.linspace(0, 12000, 24).reshape(2, 3, 4)
    t, p, rho, a = atmosphere.isa(h)
    assert t.shape == p.shape == rho.shape == a.shape == h.shape
    assert np.all(np.diff(rho.ravel()) < 0)


def test_gravity_falls_with_altitude():
    assert float(earth.gravity(0.0)) == pytest.approx(9.80665)
    # inverse square: at 10 km, (6371/6381)² = 0.99687
    assert float(earth.gravity(10000.0)) / 9.80665 == pytest.approx((6371.0 / 6381.0) ** 2, rel=1e-12)
