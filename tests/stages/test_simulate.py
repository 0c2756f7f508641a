import numpy as np
import pytest

from rocketid_cli.core import atmosphere
from rocketid_cli.core.sensors import Channel, read
from rocketid_cli.errors import UsageError, VehicleError
from rocketid_cli.stages.simulate import internal_step, parse_truth_scale, simulate
from rocketid_cli.tables import read_table
from rocketid_cli.stages import simulate as stage
from rocketid_cli.vehicle import default_vehicle

from ..conftest import noiseless_text, vehicle_from_text

G0 = 9.80665


def test_default_flight_is_like_the_papers_rocket(default_flight):
    s = default_flight.summary
    assert 1500.0 <= s["apogee"] <= 2100.0, f"expected apogee 1500-2100 m, got {s['apogee']:.0f} m"
    assert s["burnout_time"] < 7.0, f"expected burnout before 7 s, got {s['burnout_time']:.2f} s"
    assert s["coast_duration"] >= 25.0, f"expected at least 25 s unpowered, got {s['coast_duration']:.1f} s"
    assert s["coast_max_load_factor"] <= 2.5, f"expected coast load factor <= 2.5 g, got {s['coast_max_load_factor']:.2f} g"
    assert s["guidance_switch_time"] == pytest.approx(25.5)  # 23.5 s after ignition, ignition at 2 s
    assert default_flight.warnings == []


def test_default_flight_columns_and_rate(default_flight):
    c = default_flight.columns
    np.testing.assert_allclose(np.diff(c["time"]), 0.1, atol=1e-12)
    expected = {"time", "altitude", "velocity", "accel_x", "accel_y", "pitch_rate", "pitch", "elevator", "mass",
                "true_altitude", "true_velocity", "true_pitch", "true_alpha", "true_pitch_rate", "true_elevator",
                "true_cl", "true_cd", "true_cm", "true_mach", "true_thrust", "true_flight_path", "true_accel_x", "true_accel_y"}
    assert set(c) == expected
    # Noise on: readings differ from the truth by about the configured sigma (1 m on altitude).
    resid = c["altitude"] - c["true_altitude"]
    assert 0.8 < resid.std() < 1.2 and abs(resid.mean()) < 0.2


def test_logged_accelerations_are_the_contract_specific_force(noiseless_flight):
    # Recompute a_x, a_y from the true_* columns with an independent q = rho V²/2 and
    # compare with the (noise-free) accelerometer readings, off the rail.
    c = noiseless_flight.columns
    v = default_vehicle()
    off = c["time"] > noiseless_flight.summary["rail_exit_time"] + 0.01
    rho = atmosphere.density(c["true_altitude"] + v.site_altitude)
    q = 0.5 * rho * c["true_velocity"] ** 2
    lift, drag = q * v.reference_area * c["true_cl"], q * v.reference_area * c["true_cd"]
    a = c["true_alpha"]
    ax = (c["true_thrust"] + lift * np.sin(a) - drag * np.cos(a)) / c["mass"]
    ay = (lift * np.cos(a) + drag * np.sin(a)) / c["mass"]
    np.testing.assert_allclose(c["accel_x"][off], ax[off], rtol=0, atol=1e-9)
    np.testing.assert_allclose(c["accel_y"][off], ay[off], rtol=0, atol=1e-9)
    coast = c["time"] > noiseless_flight.summary["burnout_time"]
    assert (c["accel_x"][coast] < 0).mean() > 0.9  # drag decelerates in the coast


def test_pad_and_rail_readings(noiseless_flight):
    c = noiseless_flight.columns
    pad = c["time"] < 2.0
    elevation = np.radians(70.0)
    np.testing.assert_allclose(c["accel_x"][pad], G0 * np.sin(elevation), rtol=1e-6)
    np.testing.assert_allclose(c["accel_y"][pad], G0 * np.cos(elevation), rtol=1e-6)
    np.testing.assert_allclose(c["altitude"][pad], 0.0)
    rail = c["time"] < noiseless_flight.summary["rail_exit_time"]
    np.testing.assert_allclose(c["true_alpha"][rail], 0.0)
    np.testing.assert_allclose(c["true_pitch"][rail], elevation)


def test_servo_respects_its_position_and_rate_limits(noiseless_flight):
    c = noiseless_flight.columns
    servo = default_vehicle().servo
    assert np.abs(c["true_elevator"]).max() <= np.radians(servo.limit_deg) + 1e-12
    rate = np.abs(np.diff(c["true_elevator"]) / np.diff(c["time"]))
    assert rate.max() <= np.radians(servo.rate_limit_deg_s) * (1 + 1e-9)
    # Under closed-loop control in the coast, alpha and the elevator move together (the
    # paper's alpha ~ -2 de, §4.4): a strong negative correlation.
    coast = (c["time"] > 7.0) & (c["time"] < 25.0)
    r = np.corrcoef(c["true_alpha"][coast], c["true_elevator"][coast])[0, 1]
    assert r < -0.9, f"expected alpha and de strongly anti-correlated without excitation, got r = {r:.2f}"


def test_doublets_decorrelate_alpha_from_the_elevator():
    v = vehicle_from_text(noiseless_text())
    result = simulate(v, seed=0, rate_hz=50.0, excitation=True)
    c = result.columns
    coast = (c["time"] > 7.0) & (c["time"] < 25.0)
    r = np.corrcoef(c["true_alpha"][coast], c["true_elevator"][coast])[0, 1]
    assert r > -0.88, f"expected doublets to break the alpha-de collinearity, got r = {r:.2f}"
    assert result.metadata["sensors"]["rate_hz"] == 50.0


def test_truth_scale_scales_the_table():
    v = vehicle_from_text(noiseless_text("\n[truth]\ncl = 0.9\n"))
    result = simulate(v, seed=0, truth_scale={"cd": 1.1})
    c = result.columns
    table = v.aero_table(c["true_mach"], c["true_alpha"], c["true_elevator"])
    flying = c["time"] > 2.0
    np.testing.assert_allclose(c["true_cd"][flying], 1.1 * table[flying, 0], rtol=1e-6)
    np.testing.assert_allclose(c["true_cl"][flying], 0.9 * table[flying, 1], rtol=1e-5, atol=1e-9)
    assert result.metadata["truth_scale"] == {"cd": 1.1, "cl": 0.9, "cm": 1.0}


def test_seed_gives_identical_readings_and_another_seed_differs():
    v = default_vehicle()
    a = simulate(v, seed=5).columns
    b = simulate(v, seed=5).columns
    c = simulate(v, seed=6).columns
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["altitude"], c["altitude"])
    np.testing.assert_array_equal(a["true_altitude"], c["true_altitude"])  # the flight itself is not random


def test_sensor_model_bias_delay_dropout_and_spikes():
    t_fine = np.linspace(0, 10, 10001)
    x = np.sin(t_fine)
    t = np.arange(0, 10, 0.01)
    rng = np.random.default_rng(0)
    y, bias = read(Channel(bias=0.5, delay=0.2), t_fine, x, t, rng)
    np.testing.assert_allclose(y[t >= 0.2], np.sin(t[t >= 0.2] - 0.2) + 0.5, atol=1e-6)
    assert bias == 0.5
    y, _ = read(Channel(dropout=0.1, spike=0.05, spike_size=3.0), t_fine, x, t, rng)
    assert 0.05 < np.isnan(y).mean() < 0.15
    jumps = np.abs(y - np.sin(t))
    assert 0.02 < (jumps > 2.9).mean() < 0.08


def test_internal_step_divides_the_sample_period():
    for rate in (10.0, 20.0, 50.0, 100.0, 33.0, 1000.0):
        dt = internal_step(rate)
        assert dt <= 0.005 + 1e-15
        n = (1.0 / rate) / dt
        assert abs(n - round(n)) < 1e-9


@pytest.mark.parametrize("text,message", [
    ("cd=1.1,cx=2", "--truth-scale: expected key=value pairs with keys cd, cl, cm, got 'cx=2'"),
    ("cd", "--truth-scale: expected key=value pairs"),
    ("cl=abc", "--truth-scale: expected a number for cl, got 'abc'"),
    ("cm=-1", "--truth-scale: expected a positive scale for cm"),
])
def test_bad_truth_scale_is_refused(text, message):
    with pytest.raises(UsageError, match=message):
        parse_truth_scale(text)


def test_simulate_needs_a_motor_and_a_table(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text('mass = 12.0\nreference_area = 0.0113\nreference_length = 1.6\ninertia = 2.5\n')
    from rocketid_cli.vehicle import load_vehicle

    with pytest.raises(VehicleError, match=r"v.toml: simulate needs a \[motor\] section"):
        simulate(load_vehicle(path))


def test_written_file_records_vehicle_and_events(tmp_path):
    v = vehicle_from_text(noiseless_text().replace("max_time = 120.0", "max_time = 12.0"))
    out = tmp_path / "f.parquet"
    stage.run(out, v, [], seed=2)
    frame, meta = read_table(out, "telemetry")
    assert meta["command"] == "simulate" and meta["settings"]["seed"] == 2
    assert meta["burnout_time"] == pytest.approx(6.5) and 2.0 < meta["liftoff_time"] < 2.1  # ignition at 2 s
    assert meta["vehicle"]["toml"] == v.toml_text and "csv" in meta["vehicle"]["aero_table"]
    assert meta["warnings"] == ["the flight had not landed by max_time = 12 s; the log ends there"]
    assert frame["time"].iloc[-1] == pytest.approx(12.0)
