"""Damper/actuator hardware, end stops, fail-safe and input checking (cab_plant.hardware)."""

import numpy as np
import pytest
from scipy import signal

from cab_plant.hardware import KINDS, Hardware
from cab_plant.kernel import stop_force
from cab_plant.params import truck_params
from cab_plant.truck import RoadInput, TruckModel
from cabrig_common.vehicle import load_vehicle

DT = 0.0025


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def friction(vehicle, v, key):
    """The seal friction -F tanh(v / v_friction) of a hardware key (docs/cab_plant.md)."""
    return -vehicle[key] * np.tanh(np.asarray(v) / vehicle["passive_damper.v_friction"])


def rough(n, seed, amp=0.01):
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, [0.5, 15.0], btype="bandpass", fs=1 / DT, output="sos")
    z = signal.sosfilt(sos, rng.normal(size=(n + 1, 4)), axis=0)
    z *= amp / z.std()
    zd = np.gradient(z, DT, axis=0)
    return [RoadInput(z[k], zd[k], 0.0) for k in range(n + 1)]


@pytest.mark.parametrize("kind", ["semi_active", "semi_active_ideal"])
def test_semi_active_never_delivers_energy(vehicle, kind):
    """Random commands of either sign on a rough road: F * v_rel <= 0 at every sample."""
    m = TruckModel(vehicle, kind)
    rng = np.random.default_rng(7)
    roads = rough(800, 11)
    worst, busy = 0.0, 0
    for k in range(800):
        m.step(rng.normal(0, 3000, 4), roads[k], roads[k + 1])
        s = m.sensors()
        p = s.damper_force * s.rel_v
        worst = max(worst, p.max())
        busy += int(np.any(np.abs(s.damper_force) > 100))
    assert worst <= 0.0
    assert busy > 200          # the dampers did work


def test_semi_active_valve_limits_and_lag(vehicle):
    """At a fixed relative velocity the damping follows the command's c = -F/v inside
    [c_min, c_max] with the first-order valve lag (exact exponential)."""
    p = truck_params(vehicle)
    hw = Hardware([p], "semi_active")
    c_min, c_max, tau = (p.hw[k] for k in ("semi_active.c_min", "semi_active.c_max",
                                           "semi_active.tau_valve"))
    v = np.full((1, 4), 0.2)
    c0 = hw.c[0].copy()
    # ask for 50 kN s/m (beyond c_max) at the front, 1 kN s/m at the rear, the wrong sign last
    cmd = np.array([[-0.2 * 50e3, -0.2 * 50e3, -0.2 * 1e3, 0.2 * 1e3]])
    for k in range(1, 9):
        hw.hold(cmd, v, False, DT)
        e = np.exp(-k * DT / tau)
        want = np.array([c_max, c_max, 1e3, c_min])
        np.testing.assert_allclose(hw.c[0], want + (c0 - want) * e, rtol=1e-12)
        np.testing.assert_allclose(
            hw.applied(v)[0],
            -hw.c[0] * 0.2 + friction(vehicle, 0.2, "hardware.semi_active.f_friction"),
            rtol=1e-12)


def test_ideal_semi_active_is_the_thesis_gate(vehicle):
    p = truck_params(vehicle)
    hw = Hardware([p], "semi_active_ideal")
    v = np.array([[0.1, -0.1, 0.1, 0.0]])
    cmd = np.array([[-5000.0, -5000.0, 7000.0, 300.0]])
    hw.hold(cmd, v, False, DT)
    np.testing.assert_array_equal(hw.applied(v), [[-5000.0, 0.0, 0.0, 0.0]])


def test_active_force_limit_and_bandwidth(vehicle):
    p = truck_params(vehicle)
    f_max, bw = p.hw["active.f_max"], p.hw["active.bandwidth"]
    hw = Hardware([p], "active")
    v = np.zeros((1, 4))
    cmd = np.array([[1e6, -1e6, 0.5 * f_max, 0.0]])
    tau = 1 / (2 * np.pi * bw)
    n = int(round(tau / DT * 3))
    for _ in range(n):
        hw.hold(cmd, v, False, DT)
    e = np.exp(-n * DT / tau)
    want = np.array([f_max, -f_max, 0.5 * f_max, 0]) * (1 - e)
    np.testing.assert_allclose(hw.applied(v)[0], want, rtol=1e-12)
    # with motion, the parallel damping and the seal friction add to the actuator force
    v1 = np.full((1, 4), 0.1)
    extra = -p.hw["active.c_parallel"] * 0.1 + friction(vehicle, 0.1, "hardware.active.f_friction")
    np.testing.assert_allclose(hw.applied(v1)[0], want + extra, rtol=1e-12)
    # through the model: a huge command never shows more than f_max (+ damping and friction)
    m = TruckModel(vehicle, "active")
    roads = rough(400, 3)
    for k in range(400):
        m.step(np.array([1e5, -1e5, 1e5, -1e5]), roads[k], roads[k + 1])
        s = m.sensors()
        margin = p.hw["active.c_parallel"] * np.abs(s.rel_v) + p.hw["active.f_friction"]
        assert np.all(np.abs(s.damper_force) <= f_max + margin + 1e-9)


def test_ideal_actuator_is_the_command(vehicle):
    """active_ideal (the thesis, sec 6.1): the force is the command, beyond any limit, at
    once, at any velocity; fail-safe: the passive curve."""
    p = truck_params(vehicle)
    hw = Hardware([p], "active_ideal")
    v = np.array([[0.3, -0.2, 0.0, 0.1]])
    cmd = np.array([[9000.0, -7000.0, 4800.0, -1.0]])
    hw.hold(cmd, v, False, DT)
    np.testing.assert_array_equal(hw.applied(v), cmd)
    hw.hold(cmd, v, True, DT)
    np.testing.assert_allclose(hw.applied(v), hw.passive_force(v))


def test_passive_curve_is_the_yaml_table(vehicle):
    """The passive hardware reproduces passive_damper.v_/f_ (np.interp, as the passive
    controller does) plus the seal friction, and continues the end slopes outside the table."""
    p = truck_params(vehicle)
    hw = Hardware([p], "passive")
    vf, ff, vr, fr = (np.array(vehicle[f"passive_damper.{k}"])
                      for k in ("v_front", "f_front", "v_rear", "f_rear"))
    for vel in np.linspace(vf[0], vf[-1], 37):
        got = hw.applied(np.full((1, 4), vel))[0]
        fric = [friction(vehicle, vel, f"passive_damper.f_friction_{s}")
                for s in ("front", "front", "rear", "rear")]
        np.testing.assert_allclose(got, np.add([np.interp(vel, vf, ff)] * 2
                                               + [np.interp(vel, vr, fr)] * 2, fric),
                                   rtol=1e-9, atol=1e-9)
    beyond = vf[-1] + 0.5
    slope = (ff[-1] - ff[-2]) / (vf[-1] - vf[-2])
    want = ff[-1] + 0.5 * slope + friction(vehicle, beyond, "passive_damper.f_friction_front")
    assert hw.applied(np.full((1, 4), beyond))[0, 0] == pytest.approx(want)
    # low speed: the friction makes the damper much stiffer than its linear rate below ~5 mm/s
    slow = hw.applied(np.full((1, 4), 0.002))[0, 0]
    assert -slow / 0.002 > 5 * vehicle["cab.c_f"]
    # the curve is dissipative, asymmetric and degressive with the linear slope c_f near 0
    assert np.all(ff * vf <= 0)
    assert abs(np.interp(0.3, vf, ff)) != abs(np.interp(-0.3, vf, ff))
    assert -(ff[6] - ff[5]) / (vf[6] - vf[5]) == pytest.approx(vehicle["cab.c_f"])
    assert abs(np.interp(0.5, vf, ff)) < vehicle["cab.c_f"] * 0.5


def test_stop_force_engages_exactly_at_clearance(vehicle):
    cab = truck_params(vehicle).cab
    cl, k, pr = cab["stop_clearance"], cab["k_stop"], cab["stop_progression"]
    s = np.array([-cl - 0.004, -cl, -cl + 1e-9, 0.0, cl - 1e-9, cl, cl + 0.004])
    f = [stop_force(x, 0.0, np.array([cl, k, pr, 0.0])) for x in s]
    d = 0.004
    np.testing.assert_allclose(f, [k * d * (1 + d / pr), 0, 0, 0, 0, 0, -k * d * (1 + d / pr)])
    # damping while in contact, but a stop never pulls (bump) or pushes (rebound)
    assert stop_force(-cl - 1e-4, 5.0, np.array([cl, k, pr, 800.0])) == 0.0


def test_stops_in_the_model(vehicle):
    """A big road on the passive_linear truck: the stop force is zero while the stroke is inside
    the clearance and non-zero whenever it is beyond it, with the sign of the stop."""
    m = TruckModel(vehicle, "passive_linear")
    cl = vehicle["cab.stop_clearance"]
    roads = rough(1600, 5, amp=0.04)
    hits = 0
    for k in range(1600):
        m.step(np.zeros(4), roads[k], roads[k + 1])
        s = m.sensors()
        inside = np.abs(s.stroke) <= cl
        assert np.all(s.end_stop_force[inside] == 0.0)
        bump, reb = s.stroke < -cl, s.stroke > cl
        assert np.all(s.end_stop_force[bump] >= 0) and np.all(s.end_stop_force[reb] <= 0)
        hits += int(np.sum(bump | reb))
    assert hits > 20
    assert m._core.contact_substeps > 0


@pytest.mark.parametrize("kind", KINDS)
def test_failsafe_as_documented(vehicle, kind):
    """Fail-safe with a wild command: passive kinds ignore it; semi_active valve goes to
    c_failsafe (through the lag); ideal: c_failsafe linear; active: passive-curve force."""
    m = TruckModel(vehicle, kind)
    roads = rough(800, 9)
    actuator, curve = [], []
    for k in range(800):
        m.step(np.full(4, 2500.0), roads[k], roads[k + 1], failsafe=True)
        if kind == "active":
            s = m.sensors()
            actuator.append(s.damper_force + vehicle["hardware.active.c_parallel"] * s.rel_v
                            - friction(vehicle, s.rel_v, "hardware.active.f_friction"))
            curve.append(Hardware([m.params], "passive").passive_force(s.rel_v[None])[0])
    s = m.sensors()
    v = s.rel_v
    side = np.array([0, 0, 1, 1])
    if kind == "passive":
        hw = Hardware([m.params], "passive")
        np.testing.assert_allclose(s.damper_force, hw.applied(v[None])[0])
    elif kind == "passive_linear":
        c = np.where(side, vehicle["cab.c_r"], vehicle["cab.c_f"])
        np.testing.assert_allclose(s.damper_force, -c * v)
    elif kind in ("semi_active", "semi_active_ideal"):
        c = np.where(side, vehicle[f"hardware.{kind}.c_failsafe_rear"],
                     vehicle[f"hardware.{kind}.c_failsafe_front"])
        fric = friction(vehicle, v, "hardware.semi_active.f_friction") * (
            kind == "semi_active")
        # the valve has long settled (2 s >> tau_valve)
        np.testing.assert_allclose(s.damper_force, -c * v + fric, rtol=1e-9)
    elif kind == "active_ideal":
        hw = Hardware([m.params], "active_ideal")
        np.testing.assert_allclose(s.damper_force, hw.passive_force(v[None])[0])
    else:
        # the actuator tracks the passive-curve force through its first-order lag: the curve's
        # force filtered by that lag (exact discrete form, one step behind) follows it closely
        tau = 1 / (2 * np.pi * vehicle["hardware.active.bandwidth"])
        lagged = signal.lfilter([1 - np.exp(-DT / tau)], [1, -np.exp(-DT / tau)],
                                np.array(curve), axis=0)
        err = np.array(actuator)[400:] - lagged[400:]
        assert np.sqrt(np.mean(err**2)) < 0.15 * np.sqrt(np.mean(lagged[400:] ** 2))


def test_bad_inputs_raise_clear_errors(vehicle):
    with pytest.raises(ValueError, match="valid: passive, passive_linear"):
        TruckModel(vehicle, "magic")
    with pytest.raises(ValueError, match="rear hardware 'x'"):
        TruckModel(vehicle, "passive", "x")
    bad = dict(vehicle, **{"cab.m_c": -3.0})
    with pytest.raises(ValueError, match="cab.m_c = -3.0 must be > 0"):
        TruckModel(bad)
    missing = {k: v for k, v in vehicle.items() if k != "axle_rear.k_t"}
    with pytest.raises(ValueError, match="missing key axle_rear.k_t"):
        TruckModel(missing)
    nonmono = dict(vehicle, **{"passive_damper.f_front": list(reversed(
        vehicle["passive_damper.f_front"]))})
    with pytest.raises(ValueError, match="passive_damper.f_front must be monotonically"):
        TruckModel(nonmono)
    with pytest.raises(ValueError, match="speed"):
        TruckModel(vehicle, speed=float("nan"))
    with pytest.raises(ValueError, match="sensor_latency_steps"):
        TruckModel(vehicle, sensor_latency_steps=-1)
    m = TruckModel(vehicle)
    r = RoadInput(np.zeros(4), np.zeros(4), 0.0)
    with pytest.raises(ValueError, match="non-finite forces"):
        m.step(np.array([0.0, np.nan, 0.0, 0.0]), r, r)
    with pytest.raises(ValueError, match="4 forces"):
        m.step(np.zeros(3), r, r)
    with pytest.raises(ValueError, match="non-finite"):
        m.step(np.zeros(4), r, RoadInput(np.array([0, 0, np.inf, 0]), np.zeros(4), 0.0))
    with pytest.raises(ValueError, match="4 numbers"):
        m.step(np.zeros(4), r, RoadInput(np.zeros(3), np.zeros(4), 0.0))
    assert m.t == 0.0     # nothing was integrated


def test_hardware_refuses_arrays_of_the_wrong_shape(vehicle):
    """The kernels index without bounds checks: Hardware checks (variants, corners) first."""
    hw = Hardware([truck_params(vehicle)], "active")
    for call in (lambda: hw.applied(np.zeros((2, 4))), lambda: hw.passive_force(np.zeros(4)),
                 lambda: hw.hold(np.zeros((1, 4)), np.zeros((1, 3)), False, DT)):
        with pytest.raises(ValueError, match=r"need \(1, 4\) arrays"):
            call()
