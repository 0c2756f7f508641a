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


# --- the day's air: the standard atmosphere offset by a temperature ---------------------------

def _gain_by_quadrature(h_std, site, dtemp):
    """The geometric height gained up to the standard height ``site + h_std``: the integral of
    (T + dT) / T over the standard heights, T the ISA temperature (scipy's quadrature)."""
    from scipy.integrate import quad

    def ratio(x):
        t = float(atmosphere.isa(x)[0])
        return (t + dtemp) / t

    return quad(ratio, site, site + h_std, limit=200)[0]


@pytest.mark.parametrize("site,dtemp", [(0.0, 15.0), (1401.0, 28.0), (130.0, -12.0), (3000.0, 5.0)])
def test_a_warm_days_geometric_height_is_the_standard_height_stretched_by_the_temperature(site, dtemp):
    # The closed form takes the ISA temperature on the geometric height; against the
    # quadrature on the geopotential one it is within 2 cm over a 3 km climb, 0.3 m over 12 km.
    for h_std, tol in ((100.0, 1e-3), (3000.0, 0.02), (12000.0, 0.3)):
        z = float(atmosphere.geometric_height(h_std, site, dtemp))
        assert z == pytest.approx(_gain_by_quadrature(h_std, site, dtemp), abs=tol), (site, dtemp, h_std)
        assert (z > h_std) == (dtemp > 0)  # a warm day climbs more than its barometer's standard height says
        back = float(atmosphere.standard_height_point(z, site, dtemp)) - site
        assert back == pytest.approx(h_std, abs=1e-6)


def test_the_standard_day_is_the_standard_atmosphere_bit_for_bit():
    h = np.array([-50.0, 0.0, 700.0, 3500.0, 15000.0])
    for got, want in zip(atmosphere.air(h, 1350.0, 0.0), atmosphere.isa(h + 1350.0)):
        assert np.array_equal(got, want)
    assert np.array_equal(atmosphere.geometric_height(h, 1350.0, 0.0), h)
    assert atmosphere.temperature_offset(1350.0, None) == 0.0


def test_a_warm_days_air_is_thinner_and_faster_at_the_same_height():
    site, dtemp = 1401.0, 28.0
    assert atmosphere.temperature_offset(site, 279.04550659 + dtemp) == pytest.approx(dtemp, abs=1e-6)
    t0, p0, rho0, a0 = (float(x) for x in atmosphere.air(0.0, site, dtemp))
    ts, ps, rhos, as_ = (float(x) for x in atmosphere.isa(site))
    assert p0 == pytest.approx(ps, rel=1e-12)  # anchored at the site's standard pressure
    assert t0 == pytest.approx(ts + dtemp) and rho0 == pytest.approx(rhos * ts / (ts + dtemp))
    assert a0 == pytest.approx(as_ * np.sqrt((ts + dtemp) / ts))
    # 2 km up, the pressure is the standard atmosphere's at the standard height of that level.
    h_std = float(atmosphere.standard_height_point(2000.0, site, dtemp))
    t, p, rho, _ = (float(x) for x in atmosphere.air(2000.0, site, dtemp))
    assert h_std < site + 2000.0 and p == pytest.approx(float(atmosphere.pressure(h_std)), rel=1e-12)
    assert rho == pytest.approx(p / (atmosphere.R_AIR * t))


def test_the_barometers_standard_height_inverts_the_geometric_one():
    z = np.array([0.0, 10.0, 500.0, 3000.0, 12000.0, np.nan])
    h = atmosphere.standard_height(z, 1350.0, 20.0)
    assert np.allclose(atmosphere.geometric_height(h, 1350.0, 20.0), z, rtol=0, atol=1e-9, equal_nan=True)
    assert np.all(h[1:5] < z[1:5])  # a warm day's barometer reads short of the climb
    assert np.array_equal(atmosphere.standard_height(z, 1350.0, 0.0), z, equal_nan=True)
