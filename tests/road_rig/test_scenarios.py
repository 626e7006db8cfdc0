"""Scenarios: names, defaults, obstacles, lane change, sweep, refusal of bad input."""

import math

import numpy as np
import pytest
from scipy import signal

from road_rig import scenarios
from road_rig.scenarios import SCENARIOS, build

DESIGN_NAMES = {"less", "badly", *(f"iso_{c}" for c in "ABCDEFGH"), "long_dip", "bump",
                "pothole", "lane_change_1s", "lane_change_3s", "sweep"}


def test_scenario_names_and_thesis_defaults():
    assert set(SCENARIOS) == DESIGN_NAMES
    kmh = 1 / 3.6
    for name in ("less", "badly", "iso_C"):
        assert (build(name).speed, build(name).default_duration) == pytest.approx((70 * kmh, 20))
    for name in ("lane_change_1s", "lane_change_3s"):
        assert (build(name).speed, build(name).default_duration) == pytest.approx((70 * kmh, 10))
    assert (build("long_dip").speed, build("long_dip").default_duration) == \
        pytest.approx((40 * kmh, 5))
    assert build("less").options["road_length"] == 1000.0


def test_geometry_comes_from_the_vehicle_description():
    from cabrig_common.vehicle import load_vehicle

    v = load_vehicle()
    o = build("less").options
    assert o["wheelbase"] == pytest.approx(v["chassis.a"] + v["chassis.b"])
    assert o["track_width"] == pytest.approx(v["axle_front.track"])
    assert build("less", wheelbase=4.0).options["wheelbase"] == 4.0


@pytest.mark.parametrize("call, words", [
    (lambda: build("motorway"), ["unknown scenario", "less", "iso_H", "sweep"]),
    (lambda: build("less", speed=-3.0), ["speed"]),
    (lambda: build("less", speed=float("nan")), ["speed"]),
    (lambda: build("less", seed=-1), ["seed"]),
    (lambda: build("less", seed=1.5), ["seed"]),
    (lambda: build("less", depth=0.1), ["unknown option", "road_length", "coherence"]),
    (lambda: build("less", coherence="exponential"), ["isotropic", "independent"]),
    (lambda: build("pothole", base="iso_Z"), ["iso_Z", "flat", "iso_A", "badly"]),
    (lambda: build("pothole", track="middle"), ["both", "left", "right"]),
    (lambda: build("long_dip", depth=-0.1), ["depth"]),
    (lambda: build("long_dip", start_time=200.0), ["obstacle", "road_length"]),
    (lambda: build("sweep", f_start=30.0), ["f_start"]),
    (lambda: build("sweep", pattern="yaw"), ["heave", "pitch", "roll"]),
    (lambda: build("iso_A", road_length=5.0), ["road_length"]),
    (lambda: build("iso_A", n_min=0.0001), ["n_min"]),
    (lambda: build("iso_A").posts(np.array([0.0, np.nan])), ["finite"]),
])
def test_bad_names_and_values_are_refused_with_what_is_valid(call, words):
    with pytest.raises(ValueError) as err:
        call()
    for word in words:
        assert word in str(err.value)


def test_long_dip_shape_position_and_delay():
    sc = build("long_dip")
    o = sc.options
    v, length, depth, t0 = sc.speed, o["length"], o["depth"], o["start_time"]
    tau = o["wheelbase"] / v
    t = np.arange(0.0, sc.default_duration, 0.0025)
    z, zd = sc.posts(t)
    front_bottom = t0 + 0.5 * length / v
    assert t[np.argmin(z[:, 0])] == pytest.approx(front_bottom, abs=0.003)
    assert t[np.argmin(z[:, 2])] == pytest.approx(front_bottom + tau, abs=0.003)
    assert z.min() == pytest.approx(-depth, rel=1e-3)
    np.testing.assert_allclose(z[:, 0], z[:, 1])  # both tracks
    # flat outside the dip (the C2 spline rings at the dip's curvature jumps by < 1 um)
    assert np.all(np.abs(z[t < t0 - 0.01, :2]) < 1e-6)
    assert np.all(np.abs(z[t > t0 + length / v + tau + 0.01]) < 1e-6)
    # cosine shape: z(x) = -(D/2)(1 - cos(2 pi (x - x0)/L)), checked at the quarter points
    tq = t0 + np.array([0.25, 0.75]) * length / v
    assert sc.posts(tq)[0][:, 0] == pytest.approx([-depth / 2, -depth / 2], rel=1e-3)
    # peak post velocity of the cosine: pi D v / L
    assert np.abs(zd[:, 0]).max() == pytest.approx(math.pi * depth * v / length, rel=2e-3)


def test_pothole_on_one_track_enveloped_and_on_a_random_road():
    sc = build("pothole")
    t = np.arange(0.0, 3.0, 0.0005)
    z, _ = sc.posts(t)
    assert np.all(z[:, 1] == 0) and np.all(z[:, 3] == 0)  # right track untouched
    assert -0.05 < z[:, 0].min() < -0.03  # enveloping (0.25 m) takes some of the 50 mm
    raw = build("pothole", envelope_length=0.0).posts(t)[0]
    assert raw[:, 0].min() == pytest.approx(-0.05, rel=1e-3)
    both = build("pothole", track="both", envelope_length=0.0).posts(t)[0]
    np.testing.assert_allclose(both[:, 0], both[:, 1])
    rough = build("pothole", base="less", seed=3, envelope_length=0.0)
    base = build("less", seed=3)
    diff = rough.posts(t)[0] - base.posts(t)[0]
    np.testing.assert_allclose(diff, raw, atol=1e-9)  # the obstacle on top of the random road


def test_bump_is_the_round_top_hump():
    sc = build("bump")
    o = sc.options
    t_top = o["start_time"] + 0.5 * o["length"] / sc.speed
    assert sc.posts(np.array([t_top]))[0][0, :2] == pytest.approx([o["height"]] * 2, rel=1e-4)


@pytest.mark.parametrize("name, cycle", [("lane_change_1s", 1.0), ("lane_change_3s", 3.0)])
def test_lane_change_steering_input(name, cycle):
    sc = build(name)
    t0 = sc.options["t_start"]
    t = np.arange(0.0, sc.default_duration, 0.0025)
    steer = sc.steering(t)
    assert steer.max() == pytest.approx(math.radians(30.0), rel=1e-4)
    assert steer.min() == pytest.approx(-math.radians(30.0), rel=1e-4)
    assert t[np.argmax(steer)] == pytest.approx(t0 + cycle / 4, abs=0.003)  # left first
    assert np.all(steer[(t < t0) | (t > t0 + cycle)] == 0)
    z, zd = sc.posts(t)
    assert not z.any() and not zd.any()  # smooth road
    assert not build("less").steering(t).any()


def test_sweep_frequency_amplitude_and_patterns():
    sc = build("sweep", f_start=1.0, f_end=16.0, sweep_time=8.0)
    t = np.arange(0.0, sc.default_duration, 1e-4)
    z, zd = sc.posts(t)
    # instantaneous frequency from the analytic signal of the velocity
    phase = np.unwrap(np.angle(signal.hilbert(zd[:, 0])))
    f_inst = np.gradient(phase, t) / (2 * np.pi)
    for tm in (2.0, 4.0, 6.0):
        k = np.searchsorted(t, tm)
        assert f_inst[k] == pytest.approx(2.0 ** (tm / 2.0), rel=0.03)
    mid = (t > 2) & (t < 6)
    assert np.abs(zd[mid, 0]).max() == pytest.approx(0.05, rel=0.02)  # constant velocity
    assert z[0].tolist() == [0.0] * 4 and np.all(z[t > 8.0] == 0)
    central = (z[2:, 0] - z[:-2, 0]) / 2e-4
    np.testing.assert_allclose(central, zd[1:-1, 0], atol=2e-4)
    for pattern, signs in (("heave", [1, 1, 1, 1]), ("pitch", [1, 1, -1, -1]),
                           ("roll", [1, -1, 1, -1])):
        zp, _ = build("sweep", pattern=pattern).posts(np.array([3.3]))
        np.testing.assert_allclose(zp[0], zp[0, 0] * np.array(signs))


def test_less_and_badly_are_iso_classes():
    assert build("less").road_class == scenarios.ROAD_MAPPING["less"]
    assert build("badly").road_class == scenarios.ROAD_MAPPING["badly"]


def test_road_level_option_scales_the_road_and_refuses_implausible_levels():
    """gd0 sets Gd(n0): four times the level doubles the heights (same seed, same phases);
    0 is the default (less: its calibrated ROAD_LEVEL); NaN, negative and 1e308 are refused."""
    t = np.arange(0.0, 5.0, 0.0025)
    base = build("iso_C", seed=2).posts(t)[0]
    four = build("iso_C", seed=2, gd0=4 * 256e-6).posts(t)[0]
    np.testing.assert_allclose(four, 2.0 * base, rtol=1e-9, atol=1e-12)
    assert build("less").gd0 == scenarios.ROAD_LEVEL["less"]
    for bad in (float("nan"), -1.0, 1e308):
        with pytest.raises(ValueError, match="gd0"):
            build("less", gd0=bad)
