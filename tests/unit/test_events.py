"""Flight events from the axial accelerometer: later motors and the coasts between them."""

import numpy as np
import pytest

from rocketid_cli.core import events
from rocketid_cli.core.atmosphere import G0
from rocketid_cli.stages.identify.choice import detect_window
from rocketid_cli.stages.identify.read import Telemetry


def _two_stage(rate=100.0):
    """A two-stage climb's specific force (m/s²) and altitude: a booster 0-2 s at 8 g, a 3 s
    coast, a sustainer 5-8 s at 5 g, then a coast to apogee at 40 s and a parachute's shock."""
    t = np.arange(-1.0, 60.0, 1.0 / rate)
    a = np.where(t < 0, G0, -0.4 * G0)
    a = np.where((t >= 0) & (t < 2.0), 8 * G0, a)
    a = np.where((t >= 5.0) & (t < 8.0), 5 * G0, a)
    a = np.where((t >= 40.2) & (t < 40.3), -6 * G0, a)
    h = np.where(t < 0, 0.0, 3000.0 * np.sin(np.pi / 2 * np.clip(t, 0, 80) / 40.0))
    return t, a, h


def test_a_later_motor_is_found_with_its_ignition_and_burnout():
    t, a, _ = _two_stage()
    first = events.detect_burnout(t, a, events.detect_liftoff(t, a))
    assert 1.9 < first < 2.2
    burns = events.later_burns(t, a, first, until=37.0)
    assert len(burns) == 1
    (ignition, burnout), = burns
    assert 4.9 < ignition <= 5.0 and 7.9 < burnout < 8.2
    assert events.coasts(first, burns, 60.0) == [(first, ignition), (burnout, 60.0)]


def test_a_single_motor_and_a_parachute_shock_are_no_later_burn():
    t, a, _ = _two_stage()
    a = np.where((t >= 5.0) & (t < 8.0), -0.4 * G0, a)
    a = np.where((t >= 40.2) & (t < 40.3), 6 * G0, a)  # the ejection's shock, positive
    first = events.detect_burnout(t, a, events.detect_liftoff(t, a))
    assert events.later_burns(t, a, first, until=37.0) == []
    assert events.later_burns(t, a, first) == []  # 0.1 s of shock is not a motor either


def test_the_window_is_the_longest_coast_and_never_starts_in_a_burn():
    t, a, h = _two_stage()
    flight = Telemetry("two-stage.parquet", t, {"accel_x": a, "altitude": h}, {})
    w = detect_window(flight)
    assert 8.0 < w.start < 8.8 and w.end < 40.2, w
    assert "2 motors" in w.reason and "the longest of the 2 coasts" in w.reason, w.reason
    # Given a start in the booster's coast, the window ends at the sustainer's ignition.
    early = detect_window(flight, start=2.5)
    assert 4.9 < early.end <= 5.0 and "the next motor's ignition" in early.reason, early.reason


def test_the_window_is_the_longest_stretch_of_steady_air_brakes():
    # One motor; the air brakes open to 60 % at 12 s and close at 30 s: the window is the
    # steady stretch at 60 %, past the brakes' travel.
    t, a, h = _two_stage()
    a = np.where((t >= 5.0) & (t < 8.0), -0.4 * G0, a)
    brake = np.where((t >= 12.0) & (t < 30.0), 0.6, 0.0)
    flight = Telemetry("brakes.parquet", t, {"accel_x": a, "altitude": h, "airbrake": brake}, {})
    w = detect_window(flight)
    assert abs(w.start - 12.3) < 0.02 and abs(w.end - 29.99) < 0.02, w
    assert "the air brakes move 2 times" in w.reason and "at 60 % deployment" in w.reason, w.reason


def test_air_brakes_that_never_hold_are_refused_with_the_reason():
    from rocketid_cli.errors import WorkFailed

    t, a, h = _two_stage()
    a = np.where((t >= 5.0) & (t < 8.0), -0.4 * G0, a)
    brake = np.clip((t - 2.0) / 60.0, 0.0, 1.0)  # opening steadily from burnout through the coast
    flight = Telemetry("brakes.parquet", t, {"accel_x": a, "altitude": h, "airbrake": brake}, {})
    with pytest.raises(WorkFailed, match="the air brakes never hold one deployment"):
        detect_window(flight)


def test_a_window_the_user_gives_is_not_split_by_the_air_brakes():
    t, a, h = _two_stage()
    a = np.where((t >= 5.0) & (t < 8.0), -0.4 * G0, a)
    brake = np.where((t >= 12.0) & (t < 30.0), 0.6, 0.0)
    flight = Telemetry("brakes.parquet", t, {"accel_x": a, "altitude": h, "airbrake": brake}, {})
    w = detect_window(flight, start=3.0, end=20.0)
    assert (w.start, w.end) == (3.0, 20.0) and "air brakes" not in w.reason, w


def test_the_apogee_is_the_top_of_the_climb_not_an_ejection_transient():
    # A climb to 3587 m at 26.0 s read at 100 Hz with 0.5 m noise, then the drogue's ejection
    # 0.7 s later: the barometer reads 700 m low for 0.4 s, then 80 m high for 0.2 s (Lince's
    # log does this; its maximum, 3668.5 m at 28.89 s, is such a transient).
    t = np.arange(0.0, 40.0, 0.01)
    h = 3587.0 - 0.5 * 9.81 * (t - 26.0) ** 2
    h = np.where(t > 26.0, 3587.0 - 25.0 * (t - 26.0), h)  # under the drogue
    h = h + np.random.default_rng(0).normal(0.0, 0.5, t.size)
    h[(t >= 26.7) & (t < 27.1)] -= 700.0
    h[(t >= 28.8) & (t < 29.0)] += 80.0 + 25.0 * 2.8
    at, top = events.detect_apogee(t, h)
    # the top is flat: 0.3 s from it the climb is 0.4 m lower, within the noise
    assert abs(at - 26.0) < 0.3 and abs(top - 3587.0) < 1.0, (at, top)
    # another channel's rows between the readings (a log of two series side by side) span no time
    t2 = np.repeat(t, 2) + np.tile([0.0, 0.002], t.size)
    h2 = np.where(np.arange(t2.size) % 2 == 0, np.repeat(h, 2), np.nan)
    assert events.detect_apogee(t2, h2) == (at, top)


def _apogee_by_definition(t, altitude):
    """detect_apogee's definition computed over every reading: the highest point of the wide
    running median, then the highest of the short one within APOGEE_SPAN of it."""
    ok = np.isfinite(altitude)
    t, y = t[ok], altitude[ok]
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    width = max(events.APOGEE_MEDIAN, 2 * int(round(events.APOGEE_SPAN / (2 * step))) + 1) if step > 0 else events.APOGEE_MEDIAN
    wide = events.running_median(y, width)
    near = np.abs(t - t[int(np.argmax(wide))]) <= events.APOGEE_SPAN
    smooth = np.where(near, events.running_median(y, events.APOGEE_MEDIAN), -np.inf)
    k = int(np.argmax(smooth))
    return float(t[k]), float(smooth[k])


@pytest.mark.parametrize("kind", ["noise", "ties", "flight", "flat"])
def test_the_apogee_searched_near_the_highest_readings_is_the_definitions(kind):
    # detect_apogee computes its medians only within half a window of a reading as high as the
    # median at the log's highest reading (so a logger armed for an hour costs nothing); its
    # answer must be the one the medians over every reading give, ties and missing readings too.
    rng = np.random.default_rng({"noise": 1, "ties": 2, "flight": 3, "flat": 4}[kind])
    for _ in range(200):
        n = int(rng.integers(2, 400))
        t = np.cumsum(rng.uniform(0.005, 0.2, n))
        y = {"noise": lambda: rng.normal(0.0, 1.0, n), "ties": lambda: np.round(rng.normal(0.0, 3.0, n)),
             "flight": lambda: np.concatenate([np.zeros(n // 2), 100.0 * np.sin(np.linspace(0.0, 3.0, n - n // 2))])
             + rng.normal(0.0, 0.5, n), "flat": lambda: np.full(n, 5.0)}[kind]()
        y[rng.random(n) < 0.1] = np.nan
        if np.isfinite(y).sum() < 2:
            continue
        assert events.detect_apogee(t, y) == _apogee_by_definition(t, y)
