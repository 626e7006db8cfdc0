"""The roll layer (cab_controller.roll): the command against a hand computation, its continuity,
the semi-active clip, and in closed loop on the 1 s lane change."""

import math

import numpy as np
import pytest

from cab_controller.geometry import CabGeometry
from cab_controller.laws import SkyhookLaw, make_law
from cab_controller.roll import RollLayer
from cab_controller.valve import Valve
from cabrig_common.names import DT
from cabrig_common.vehicle import load_vehicle

VEHICLE = load_vehicle()
GEOM = CabGeometry.from_vehicle(VEHICLE)
VALVE = Valve(300.0, 12000.0, 0.01)
GAINS = {"roll_c": 20e3, "roll_on": 0.02, "roll_band": 0.04, "roll_hz": 1.0}


def roll_motion(p):
    """Upper corner velocities of a pure cab roll at p rad/s (thesis frame, eqs 2.40-2.42: the
    corner velocity is T @ (z', th_x', th_y'))."""
    return GEOM.kinematics() @ np.array([0.0, p, 0.0])


def test_roll_moment_by_hand():
    law = RollLayer(SkyhookLaw(False, 1000.0), GEOM, VALVE, GAINS)
    p0, n = 0.08, 50
    u, lo = roll_motion(p0), np.zeros(4)
    for _ in range(n):
        f = law.control(u, lo, None)
    # the trigger: a first-order low-pass of a step, exactly p0 (1 - e^(-2 pi f t)) after n steps
    p_f = p0 * (1 - math.exp(-2 * math.pi * 1.0 * n * DT))
    x = (p_f - 0.02) / 0.04
    assert 0 < x < 1  # inside the blend: 0.59
    w = 3 * x**2 - 2 * x**3
    assert law.p_f == pytest.approx(p_f, rel=1e-12)
    assert law.w == pytest.approx(w, rel=1e-12)
    extra = f - (-1000.0 * u)  # the skyhook law's own force
    # the extra forces are a pure roll moment -roll_c p0: no heave force, no pitch moment
    # (eqs 2.40-2.42: T' F) and no warp (eq 2.44)
    np.testing.assert_allclose(GEOM.kinematics().T @ extra, [0.0, -w * 20e3 * p0, 0.0],
                               atol=1e-9)
    wf, wr = GEOM.w_f, GEOM.w_r
    assert np.dot([wf, -wf, -wr, wr], extra) == pytest.approx(0.0, abs=1e-9)


def test_below_the_trigger_the_law_acts_alone_and_the_moment_fades_in_without_a_jump():
    inner = SkyhookLaw(False, 1000.0)
    law = RollLayer(SkyhookLaw(False, 1000.0), GEOM, VALVE, GAINS)
    lo = np.zeros(4)
    for _ in range(400):
        u = roll_motion(0.015)
        np.testing.assert_array_equal(law.control(u, lo, None), inner.control(u, lo, None))
    # a slow ramp of the roll rate through roll_on and roll_on + roll_band: the force moves by
    # a few newtons per 2.5 ms step, no step change
    law.reset()
    prev, steps = None, 4000
    for k in range(steps):
        f = law.control(roll_motion(0.1 * k / steps), lo, None)
        if prev is not None:
            assert np.abs(f - prev).max() < 5.0
        prev = f
    assert law.w == pytest.approx(1.0)


def test_semi_active_roll_layer_is_the_valve_clip_and_dissipative():
    law = RollLayer(SkyhookLaw(True, 2000.0, 0.0), GEOM, VALVE, {**GAINS, "roll_hz": 50.0})
    rng = np.random.default_rng(4)
    for _ in range(300):
        u, lo = roll_motion(rng.normal(0, 0.1)) + rng.normal(0, 0.02, 4), rng.normal(0, 0.05, 4)
        f = law.control(u, lo, None)
        v = u - lo
        assert np.all(f * v <= 1e-12)
        c = -f / np.where(np.abs(v) > 1e-4, v, 1.0)
        big = np.abs(v) > 1e-4
        assert np.all((c[big] >= VALVE.c_min - 1e-9) & (c[big] <= VALVE.c_max + 1e-9))


def test_roll_layer_gains_checked():
    with pytest.raises(ValueError, match="roll_band"):
        make_law("tuned_semi", roll_band=0.0)
    with pytest.raises(ValueError, match="roll_hz"):
        make_law("tuned_active", roll_hz=-1.0)
    assert {"roll_c", "roll_on", "roll_band", "roll_hz"} <= set(make_law("tuned_semi").gains)


def test_roll_layer_lowers_the_lane_change_roll_in_closed_loop():
    from cab_plant.truck import REALISTIC_SENSORS
    from cabrig_study.offline import run_case
    from road_rig.scenarios import build

    def roll(**gains):
        return run_case("tuned_active", build("lane_change_1s"), "active", 4.0,
                        configuration="driving", sensors=REALISTIC_SENSORS, gains=gains,
                        noise_seed=1).max_roll_rad

    off, on = roll(roll_c=0.0), roll(roll_c=60e3, roll_on=0.0)
    assert on < 0.8 * off


@pytest.mark.parametrize("preset, hardware", [("tuned_semi", "semi_active"),
                                              ("tuned_active", "active")])
def test_shipped_presets_hold_the_lane_change_roll_below_passive(preset, hardware):
    """The issue's target on the 1 s lane change (the roll peaks within 4 s), realistic
    sensors on a noise seed the tuning did not use."""
    from cab_plant.truck import REALISTIC_SENSORS
    from cabrig_study.offline import run_case
    from road_rig.scenarios import build

    def roll(name, hw):
        return run_case(name, build("lane_change_1s"), hw, 4.0, configuration="driving",
                        sensors=REALISTIC_SENSORS, noise_seed=7).max_roll_rad

    assert roll(preset, hardware) < roll("passive", "passive")
