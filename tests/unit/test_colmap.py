import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rocketid_cli.colmap import parse_map, unit_factor
from rocketid_cli.errors import InputError

BASE = '[columns.time]\nname = "t"\nunit = "s"\n[columns.altitude]\nname = "h"\nunit = "m"\n[columns.accel_x]\nname = "a"\nunit = "m/s^2"\n'

# Each canonical column with units a logger might use, and the factor to SI.
UNITS = {
    "time": [("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("min", 60.0)],
    "altitude": [("m", 1.0), ("ft", 0.3048), ("km", 1000.0)],
    "accel_x": [("m/s^2", 1.0), ("g", 9.80665), ("G", 9.80665), ("mg", 9.80665e-3), ("ft/s^2", 0.3048)],
    "velocity": [("m/s", 1.0), ("ft/s", 0.3048), ("kt", 1852.0 / 3600.0), ("km/h", 1 / 3.6), ("mph", 0.44704)],
    "pitch_rate": [("rad/s", 1.0), ("deg/s", np.pi / 180.0), ("rpm", 2 * np.pi / 60.0)],
    "pitch": [("rad", 1.0), ("deg", np.pi / 180.0)],
    "elevator": [("deg", np.pi / 180.0), ("mrad", 1e-3)],
    "mass": [("kg", 1.0), ("lb", 0.45359237), ("g", 1e-3)],
}


@pytest.mark.parametrize("canonical,unit,factor", [(c, u, f) for c, us in UNITS.items() for u, f in us])
def test_units_convert_to_si(canonical, unit, factor):
    got, pressure = unit_factor(unit, canonical, "m.toml")
    assert got == pytest.approx(factor, rel=1e-12) and not pressure


@pytest.mark.parametrize("unit,factor", [("Pa", 1.0), ("hPa", 100.0), ("mbar", 100.0), ("kPa", 1000.0), ("psi", 6894.757293168)])
def test_altitude_may_be_a_pressure(unit, factor):
    got, pressure = unit_factor(unit, "altitude", "m.toml")
    assert pressure and got == pytest.approx(factor, rel=1e-9)


@settings(max_examples=60)
@given(st.sampled_from([(c, u, f) for c, us in UNITS.items() for u, f in us]), st.floats(-1e4, 1e4, allow_nan=False))
def test_every_supported_unit_round_trips(case, x_si):
    canonical, unit, _ = case
    factor, _ = unit_factor(unit, canonical, "m.toml")
    raw = x_si / factor
    assert factor * raw == pytest.approx(x_si, rel=1e-12, abs=1e-12)


def test_weighted_sum_scale_and_offset():
    m = parse_map(BASE + '[columns.elevator]\nnames = ["f1", "f2", "f3", "f4"]\nweights = [0.25, 0.25, -0.25, -0.25]\nunit = "deg"\nscale = 2.0\noffset = 1.0\n', "m.toml")
    spec = m.columns["elevator"]
    assert spec.names == ("f1", "f2", "f3", "f4") and spec.weights == (0.25, 0.25, -0.25, -0.25)
    assert (spec.scale, spec.offset) == (2.0, 1.0) and spec.factor == pytest.approx(np.pi / 180)


@pytest.mark.parametrize(
    "text,message",
    [
        (BASE + "[columns.wind]\nname = 'w'\nunit = 'm/s'\n", "unknown canonical column 'wind'; expected one of: time, altitude"),
        (BASE.replace('unit = "m"', 'unit = "furlongz"'), "column 'altitude': unknown unit 'furlongz'"),
        (BASE.replace('unit = "m"', 'unit = "kg"'), "column 'altitude': unit 'kg' cannot be converted to m or a pressure unit"),
        (BASE + "[columns.pitch]\nname = 'p'\n", "[columns.pitch] needs a 'unit' string"),
        (BASE + "[columns.pitch]\nname = 'p'\nnames = ['q']\nunit = 'deg'\n", "needs exactly one of 'name' or 'names'"),
        (BASE + "[columns.pitch]\nnames = ['p', 'q']\nweights = [1]\nunit = 'deg'\n", "'weights' must be a list of 2 numbers"),
        (BASE + "[columns.pitch]\nname = 'p'\nunit = 'deg'\ngain = 2\n", "unknown key 'gain' in [columns.pitch]"),
        (BASE + "[columns.pitch]\nname = 'p'\nunit = 'deg'\nscale = 'x'\n", "column 'pitch': key 'scale': expected a number, got 'x'"),
        (BASE.replace("[columns.altitude]", "[columns.velocity]").replace('unit = "m"\n', 'unit = "m/s"\n'),
         "the map has no [columns.altitude]"),
        ("[columns.time\nname = 't'", "not valid TOML"),
        ("x = 1\n", "unknown key 'x'; expected only [columns.<name>] tables"),
        (BASE + "[columns.pitch]\nname = 'p'\nunit = 'deg'\ntime_unit = 's'\n", "'time_unit' needs 'time'"),
        (BASE + "[columns.pitch]\nname = 'p'\nunit = 'deg'\ntime = 3\n", "'time' must name the log column"),
        (BASE + "[columns.pitch]\nname = 'p'\nunit = 'deg'\ntime = 'tp'\ntime_unit = 'm'\n", "unit 'm' cannot be converted to s"),
    ],
)
def test_bad_maps_are_refused_by_name(text, message):
    with pytest.raises(InputError) as info:
        parse_map(text, "m.toml")
    assert message in str(info.value) and str(info.value).startswith("m.toml: ")
