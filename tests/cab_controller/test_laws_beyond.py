"""The laws beyond the thesis (LQG, SH-ADD, hybrid) and the layers (stroke management, valve-lag
compensation, adaptive schedule) against hand-computed commands and independent solutions."""

import math

import numpy as np
import pytest

from cab_controller import lqg_design
from cab_controller.adaptive import RoughnessEstimator
from cab_controller.beyond import c0
from cab_controller.geometry import CabGeometry
from cab_controller.laws import make_law
from cab_controller.layers import smoothstep
from cab_controller.lqg import LqgLaw
from cab_controller.presets import LAYER_GAINS, LQG_DEFAULTS, PRESETS
from cab_controller.semi_laws import FilteredDerivative, HybridLaw, ShAddLaw
from cab_controller.valve import Valve
from cab_plant.hardware import Hardware
from cab_plant.params import truck_params
from cabrig_common.names import DT
from cabrig_common.vehicle import load_vehicle

VEHICLE = load_vehicle()
GEOM = CabGeometry.from_vehicle(VEHICLE)
VALVE = Valve(300.0, 12000.0, 0.01)
RNG = np.random.default_rng(11)
BEYOND = ("lqg_active", "lqg_semi", "sh_add_semi", "hybrid_semi", "skyhook_active_c20_stroke",
          "tuned_semi", "tuned_active")
SEMI = [n for n in BEYOND if PRESETS[n].semi_active]


def random_states(n=300):
    return RNG.normal(0, 0.2, (n, 4)), RNG.normal(0, 0.2, (n, 4)), RNG.normal(0, 0.03, (n, 4))


# --- the valve ----------------------------------------------------------------------------------

def test_valve_clip_by_hand():
    v = np.array([0.1, 0.1, 0.1, 0.01, 0.0])
    f = VALVE.clip([-600.0, -5000.0, 100.0, -2500.0, -50.0], v)
    # c = 6000 in range; 50000 -> c_max; putting power in -> c_min; 250000 -> c_max; v = 0 -> 0
    np.testing.assert_allclose(f, [-600.0, -1200.0, -30.0, -120.0, 0.0])


# --- SH-ADD and the hybrid -----------------------------------------------------------------------

def test_sh_add_coefficient_by_hand():
    law = ShAddLaw(VALVE, alpha=10.0, acc_hz=20.0)
    a = np.array([0.5, 0.5, 2.0, -2.0])     # a^2 vs alpha^2 v^2 = 1: sky, sky, ADD, ADD
    v = np.array([0.1, 0.1, 0.1, 0.1])
    v_rel = np.array([0.05, -0.05, 0.05, 0.05])  # sky: v v_rel > 0 -> max; < 0 -> min; ADD: a v_rel
    assert law.coefficient(a, v, v_rel).tolist() == [12000.0, 300.0, 12000.0, 300.0]


def test_filtered_derivative_of_a_ramp_is_its_slope():
    d = FilteredDerivative(4, 20.0)
    slope = np.array([1.0, -2.0, 0.5, 0.0])
    for k in range(400):  # 1 s, 25 time constants of the 20 Hz filter
        y = d.step(slope * k * DT)
    np.testing.assert_allclose(y, slope, atol=1e-9)


def test_sh_add_command_on_a_ramp_by_hand():
    law = ShAddLaw(VALVE, alpha=2 * math.pi, acc_hz=20.0)
    lower = np.zeros(4)
    for k in range(400):  # cab velocity rising at 1 m/s^2: a = 1, v = 1 k DT
        up = np.full(4, 1.0 * k * DT) + 0.05
        f = law.command(up, lower)
    v = up[0]  # 1.0475: a^2 = 1 < alpha^2 v^2 -> skyhook; v v_rel > 0 -> c_max
    np.testing.assert_allclose(f, -12000.0 * v)


def test_hybrid_by_hand():
    law = HybridLaw(VALVE, c_sky=5000.0, c_gnd=2000.0, mix=0.8)
    # v_rel 0.15: sky -500 and ground 2000 * -0.05 = -100 both dissipate: 0.8 * -500 + 0.2 * -100
    np.testing.assert_allclose(law.command([0.1] * 4, [-0.05] * 4), [-420.0] * 4)
    # v_rel 0.05: the ground part +100 would put power in: gated, 0.8 * -500 = -400 (c 8000)
    np.testing.assert_allclose(law.command([0.1] * 4, [0.05] * 4), [-400.0] * 4)
    # v_rel 0.01: c = 0.8 * 2500 / 0.01 -> c_max
    np.testing.assert_allclose(law.command([0.5] * 4, [0.49] * 4), [-120.0] * 4, rtol=1e-9)


# --- LQG -----------------------------------------------------------------------------------------

def lqg(semi: bool, **over) -> LqgLaw:
    g = {**LQG_DEFAULTS, **over}
    if semi:
        g.pop("f_limit")
    return LqgLaw(GEOM, semi, c0(VEHICLE, semi), VALVE, **g)


def test_kalman_gain_is_the_limit_of_the_riccati_recursion():
    law = lqg(False)
    m = lqg_design.design_model(GEOM, law.c0, LQG_DEFAULTS["chassis_hz"])
    Ad, _, Qd = lqg_design.discretise(m, DT, LQG_DEFAULTS["w_cab"], LQG_DEFAULTS["w_chassis"])
    R = lqg_design.measurement_noise(GEOM, LQG_DEFAULTS["sigma_stroke"], LQG_DEFAULTS["sigma_vel"])
    P = np.eye(9)  # the time-varying filter's covariance recursion, iterated to convergence
    for _ in range(4000):
        K = P @ np.linalg.inv(P + R)
        P = Ad @ (P - K @ P) @ Ad.T + Qd
    np.testing.assert_allclose(law.L, P @ np.linalg.inv(P + R), atol=1e-8)


def test_process_noise_matches_a_fine_quadrature():
    m = lqg_design.design_model(GEOM, c0(VEHICLE, False), 2.0)
    _, _, Qd = lqg_design.discretise(m, DT, 1.0, 3.0)
    import scipy.linalg
    Qc = np.diag([0.0] * 3 + [1.0] * 3 + [9.0] * 3)
    ts = np.linspace(0, DT, 101)
    vals = [scipy.linalg.expm(m.A * t) @ Qc @ scipy.linalg.expm(m.A * t).T for t in ts]
    np.testing.assert_allclose(Qd, np.trapezoid(vals, ts, axis=0), rtol=1e-4, atol=1e-12)


def test_lqr_gain_solves_the_riccati_equation_with_cross_term_and_stabilises():
    law = lqg(False)
    m = lqg_design.design_model(GEOM, law.c0, LQG_DEFAULTS["chassis_hz"])
    assert np.linalg.eigvals(m.A - m.B @ law.G).real.max() < 0
    # the optimal cost-to-go is quadratic: perturbing G raises the closed-loop cost (Lyapunov)
    T = GEOM.kinematics()
    Z = np.zeros((4, 3))
    Cv, Cs = np.hstack([Z, T, Z]), np.hstack([T, Z, Z])

    def cost(G):
        Acl = m.A - m.B @ G
        Ca = m.Ca - m.Da @ G
        Q = Ca.T @ Ca + 100 * Cv.T @ Cv + 625 * Cs.T @ Cs + 1e-6 * G.T @ G
        import scipy.linalg
        X = scipy.linalg.solve_continuous_lyapunov(Acl.T, -Q)
        return np.trace(X)

    best = cost(law.G)
    for _ in range(5):
        assert cost(law.G * (1 + 0.05 * RNG.normal(size=law.G.shape))) > best


def test_lqg_predicts_the_true_state_through_the_sensor_delay():
    law = lqg(False, latency_steps=3.0, sigma_stroke=1e-6, sigma_vel=1e-6)
    P, T = GEOM.modal_estimator(), GEOM.kinematics()
    x = np.zeros(9)
    x[3], x[7] = 0.05, 0.02  # cab heave velocity, chassis roll velocity
    hist = []
    for k in range(600):  # the design model itself as the plant, measured 3 steps late
        hist.append(x.copy())
        y = hist[max(k - 3, 0)]
        f = law.control(T @ y[3:6], T @ y[6:9], T @ y[0:3])
        x = law.Ad @ x + law.Bd @ f
        if k > 300:
            np.testing.assert_allclose(law.x_now, hist[k], atol=1e-5)
    assert np.abs(P @ (T @ x[0:3]) - x[0:3]).max() < 1e-12  # modal round trip exact


def test_clipped_optimal_is_the_valve_clip_of_the_optimal_force():
    semi, active = lqg(True, latency_steps=0.0), lqg(False, latency_steps=0.0, f_limit=1e7)
    active.c0 = semi.c0
    active.set_gains(q_acc=LQG_DEFAULTS["q_acc"])  # re-design on the semi-active's c0
    u, lo, s = random_states(1)
    np.testing.assert_allclose(semi.control(u[0], lo[0], s[0]),
                               VALVE.clip(active.control(u[0], lo[0], s[0]), u[0] - lo[0]))


def test_active_lqg_respects_its_force_limit():
    law = lqg(False, f_limit=500.0)
    for u, lo, s in zip(*random_states(), strict=True):
        assert np.abs(law.control(u * 10, lo, s)).max() <= 500.0


def test_lqg_gains_checked():
    law = lqg(False)
    with pytest.raises(ValueError, match="whole number"):
        law.set_gains(latency_steps=1.5)
    with pytest.raises(ValueError, match="needs the strokes"):
        law.command(np.zeros(4), np.zeros(4))
    assert "f_limit" not in lqg(True).gain_names


# --- semi-active: never active power --------------------------------------------------------------

@pytest.mark.parametrize("name", SEMI)
def test_semi_active_laws_never_put_power_in(name):
    law = make_law(name)
    for u, lo, s in zip(*random_states(), strict=True):
        f = law.control(u, lo, s)
        assert np.all(f * (u - lo) <= 1e-12)
        c = -f / np.where(u == lo, 1.0, u - lo)
        assert np.all((c >= 0) & (c <= VALVE.c_max * (1 + 1e-12)))


# --- the stroke layer ----------------------------------------------------------------------------

def test_stroke_layer_blend_by_hand_and_continuous():
    law = make_law("skyhook_active_c20_stroke")  # s_on 25 mm, s_full 38 mm, c_firm 12 kN s/m
    g = law.gains
    u, lo = np.full(4, 0.1), np.full(4, -0.1)
    s = np.array([0.01, 0.025, 0.0315, -0.05])
    x = (0.0315 - 0.025) / 0.013  # = 0.5: w = 0.5
    w = np.array([0.0, 0.0, smoothstep(x), 1.0])
    barrier = np.array([0.0, 0.0, g["k_barrier"] * 0.0065**2, -g["k_barrier"] * 0.025**2])
    want = (1 - w) * -20e3 * 0.1 + w * -12e3 * 0.2 - barrier
    np.testing.assert_allclose(law.control(u, lo, s), want)
    # no jump: across s_on and s_full the force changes by O(ds) only (slope < 1 MN/m)
    for edge in (0.025, 0.038, -0.025, -0.038):
        ss = edge + np.linspace(-1e-4, 1e-4, 201)
        f = np.array([law.control(u, lo, np.full(4, x))[0] for x in ss])
        assert np.abs(np.diff(f)).max() < 1.0  # N per 1 um of stroke


def test_stroke_layer_gains_checked():
    with pytest.raises(ValueError, match="s_full"):
        make_law("skyhook_active_c20_stroke", s_full=0.02)
    with pytest.raises(ValueError, match="k_barrier must be 0"):
        make_law("tuned_semi", k_barrier=1e5)
    assert set(LAYER_GAINS["stroke"]) <= set(make_law("tuned_active").gain_names)


def ramp_run(preset: str, hardware: str, rate=0.15, ramp_s=1.0, duration=2.5):
    """The posts rise at `rate` m/s for ramp_s, then hold: the largest |stroke| and end-stop
    force of the closed loop on the plant."""
    from cab_plant.truck import RoadInput, TruckModel

    truck, law = TruckModel(VEHICLE, hardware), make_law(preset)

    def road(t):
        return RoadInput(np.full(4, rate * min(t, ramp_s)), np.full(4, rate * (t < ramp_s)), 0.0)

    r0, smax, fstop = road(0.0), 0.0, 0.0
    for k in range(int(duration / DT)):
        s = truck.sensors()
        smax, fstop = max(smax, np.abs(s.stroke).max()), max(fstop, np.abs(s.end_stop_force).max())
        r1 = road((k + 1) * DT)
        truck.step(law.control(s.upper_v, s.lower_v, s.stroke), r0, r1)
        r0 = r1
    return smax, fstop


def test_stroke_layer_keeps_a_forced_ramp_off_the_stop():
    clearance = VEHICLE["cab.stop_clearance"]
    smax, fstop = ramp_run("skyhook_active_c20", "active")
    assert smax > clearance and fstop > 1000.0  # the law alone holds the cab: into the stop
    smax, fstop = ramp_run("skyhook_active_c20_stroke", "active")
    assert smax < clearance and fstop == 0.0


# --- valve-lag compensation ----------------------------------------------------------------------

def test_valve_lag_lead_by_hand_and_against_the_plant_valve():
    law = make_law("tuned_semi")
    layer = law  # the outermost layer of tuned_semi is the valve-lag compensation
    assert type(layer).__name__ == "ValveLagLayer"
    layer.c_hat = np.full(4, 3000.0)
    e = math.exp(-DT / 0.01)
    m = 0.01 / DT * (1 - e)
    c = layer.lead(np.full(4, 3500.0))
    np.testing.assert_allclose(c, (3500 - m * 3000) / (1 - m))  # 7340 N s/m, in range
    np.testing.assert_allclose(layer.c_hat, c + (3000 - c) * e)
    # the plant's valve (cab_plant.hardware, semi_active) from c = 3000 under that command
    # produces the step mean coefficient 3500
    hw = Hardware([truck_params(VEHICLE, "rig")], "semi_active")
    v = np.full((1, 4), 0.2)
    hw.S[0, :, 0] = 3000.0
    extra = hw.hold(-c[None, :] * v, v, False, DT)
    # the force held = extra - c_nom v = -c_mean v + friction
    v_f = VEHICLE["passive_damper.v_friction"]
    friction = -VEHICLE["hardware.semi_active.f_friction"] * np.tanh(0.2 / v_f)
    np.testing.assert_allclose(-(extra - friction - hw.c_nom * v) / v, 3500.0, rtol=1e-9)


# --- the adaptive schedule -----------------------------------------------------------------------

def test_roughness_estimator_gives_the_rms():
    est = RoughnessEstimator(2.0)
    assert est.step(np.full(4, 0.03)) == pytest.approx(0.03)  # unbiased from the first sample
    est = RoughnessEstimator(2.0)
    t = np.arange(int(20 / DT)) * DT
    for tk in t:
        rho = est.step(0.04 * np.sin(2 * np.pi * 1.3 * tk + np.arange(4)))
    assert rho == pytest.approx(0.04 / math.sqrt(2), rel=0.02)


def test_adaptive_layer_blends_by_roughness():
    from cab_controller.adaptive import AdaptiveLayer
    from cab_controller.semi_laws import HybridLaw as H

    smooth, rough = H(VALVE, c_sky=2000.0, c_gnd=0.0, mix=1.0), H(VALVE, c_sky=8000.0,
                                                                  c_gnd=0.0, mix=1.0)
    law = AdaptiveLayer(smooth, rough, {"rho_lo": 0.01, "rho_hi": 0.03, "rho_tau": 1.0})
    assert law.gains["rough_c_sky"] == 8000.0
    up = np.full(4, 0.1)
    assert law.control(up, np.full(4, 0.005), None)[0] == pytest.approx(-200.0)  # smooth
    law.reset()
    assert law.control(up, np.full(4, -0.05), None)[0] == pytest.approx(-800.0)   # rough
    law.reset()
    law.control(up, np.full(4, 0.02), None)   # halfway: lam = 0.5
    assert law.lam == pytest.approx(0.5)
    law.set_gains(rough_c_sky=4000.0)
    assert rough.gains["c_sky"] == 4000.0


@pytest.mark.parametrize("name", BEYOND)
def test_every_beyond_preset_builds_and_answers(name):
    law = make_law(name)
    u, lo, s = random_states(5)
    for k in range(5):
        assert np.isfinite(law.control(u[k], lo[k], s[k])).all()
    assert set(law.gains) == set(law.gain_names)


def test_friction_compensation_adds_the_seal_friction_on_the_estimate():
    plain, comp = lqg(False, latency_steps=0.0), lqg(False, latency_steps=0.0, f_fric=100.0)
    u, lo, s = random_states(1)
    f0, f1 = plain.control(u[0], lo[0], s[0]), comp.control(u[0], lo[0], s[0])
    x = comp.x_now
    v_rel = GEOM.kinematics() @ (x[3:6] - x[6:9])
    np.testing.assert_allclose(f1 - f0, 100.0 * np.tanh(v_rel / 0.01), atol=1e-9)
