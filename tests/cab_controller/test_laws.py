"""Control laws against values computed by hand and independent solutions (thesis 2.4-2.8, 4.3)."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from cab_controller import lqr_design, semiactive
from cab_controller.geometry import CabGeometry
from cab_controller.laws import LqrLaw, ModalSkyhookLaw, SkyhookLaw, make_law
from cab_controller.presets import GAINS, PRESETS, get_preset, presets_of
from cabrig_common.names import DT
from cabrig_common.vehicle import load_vehicle

VEHICLE = load_vehicle()
GEOM = CabGeometry.from_vehicle(VEHICLE)
RNG = np.random.default_rng(7)

DESIGN_PRESETS = (
    "passive skyhook_active_c10 skyhook_active_c20 skyhook_active_c50 skyhook_active_c100 "
    "skyhook_semi_c1 skyhook_semi_c5 skyhook_semi_c10 skyhook_semi_c20 "
    "modal_active_h100_r50_p50 modal_active_h100_r100_p50 modal_active_h100_r50_p100 "
    "modal_semi_h10_r5_p5 modal_semi_h10_r10_p5 modal_semi_h10_r5_p10 lqr_q1 lqr_q10 lqr_q20"
).split()


def random_velocities(n=200):
    return RNG.normal(0, 0.2, (n, 4)), RNG.normal(0, 0.2, (n, 4))


# --- presets -------------------------------------------------------------------------------------

def test_presets_are_the_design_list_with_si_gains():
    assert list(PRESETS)[:len(DESIGN_PRESETS)] == DESIGN_PRESETS  # then the laws beyond it
    assert PRESETS["skyhook_active_c50"].gains == {"c_sky": 50e3}
    assert PRESETS["skyhook_semi_c5"].gains == {"c_sky": 5e3, "v0": 0.01}
    assert PRESETS["skyhook_semi_c5"].semi_active
    assert not PRESETS["skyhook_active_c10"].semi_active
    assert PRESETS["modal_active_h100_r100_p50"].gains == {
        "c_heave": 100e3, "c_roll": 100e3, "c_pitch": 50e3}
    assert PRESETS["modal_semi_h10_r5_p10"].gains == {
        "c_heave": 10e3, "c_roll": 5e3, "c_pitch": 10e3, "v0": 0.01}
    assert PRESETS["lqr_q20"].gains["q_scale"] == 20 and PRESETS["lqr_q20"].gains["r_scale"] == 1
    for n in DESIGN_PRESETS:
        p = PRESETS[n]
        assert p.source and set(p.gains) <= set(GAINS[p.family]) and not p.layers
    assert presets_of("lqr") == ("lqr_q1", "lqr_q10", "lqr_q20")


def test_unknown_or_foreign_preset_is_refused_with_the_valid_list():
    with pytest.raises(ValueError, match="valid: .*skyhook_active_c10"):
        get_preset("skyhook_active_c30")
    with pytest.raises(ValueError, match="unknown lqr preset 'passive'; valid: lqr_q1, lqr_q10"):
        get_preset("passive", "lqr")
    with pytest.raises(ValueError, match="unknown gain"):
        make_law("skyhook_active_c10", c_heave=1.0)


# --- semi-active gating and no-jerk --------------------------------------------------------------

def test_no_jerk_factor_limits():
    v = np.array([0.0, 0.01, -0.01, 1.0, -1e-6])
    f = semiactive.no_jerk(v, 0.01)
    assert f[0] == 0.0  # zero at zero relative velocity
    assert f[1] == pytest.approx(1 - math.exp(-1)) and f[2] == f[1]  # even in v_rel
    assert f[3] == pytest.approx(1.0, abs=1e-40)  # -> 1 for |v_rel| >> v0
    assert semiactive.no_jerk(v, 0.0).tolist() == [1.0] * 5  # v0 = 0: f = 1
    assert semiactive.no_jerk(v, math.inf).tolist() == [0.0] * 5  # v0 = inf: f = 0
    assert np.all(np.diff(semiactive.no_jerk(np.linspace(0, 1, 50), 0.05)) > 0)


def test_gate_passes_only_dissipative_forces():
    f = semiactive.gate([-100.0, -100.0, 50.0, 50.0, 7.0], [0.1, -0.1, -0.2, 0.2, 0.0])
    assert f.tolist() == [-100.0, 0.0, 50.0, 0.0, 7.0]


# --- individual skyhook --------------------------------------------------------------------------

def test_active_skyhook_by_hand():
    law = make_law("skyhook_active_c20")
    f = law.command([0.1, -0.05, 0.0, 0.3], [0.2, 0.0, 0.1, -0.1])
    # F = -c_sky v_upper: opposes the absolute velocity of each corner (sign-corrected eq 2.58).
    assert f.tolist() == pytest.approx([-2000.0, 1000.0, 0.0, -6000.0])


def test_semi_active_skyhook_by_hand():
    law = make_law("skyhook_semi_c10")  # c_sky = 10 kN s/m, v0 = 10 mm/s
    up, low = np.array([0.1, 0.1, -0.05, -0.05]), np.array([0.09, 0.2, -0.02, -0.1])
    f = law.command(up, low)
    # fl: v_rel = +0.01, high state, f = 1 - e^-1; fr: v_rel = -0.1 against v_up: low state;
    # rl: v_rel = -0.03 same sign as v_up: high, f = 1 - e^-3; rr: v_rel = +0.05: low.
    expected = [-1000.0 * (1 - math.exp(-1)), 0.0, 500.0 * (1 - math.exp(-3)), 0.0]
    assert f.tolist() == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", [n for n in DESIGN_PRESETS if "semi" in n])
def test_semi_active_never_injects_energy(name):
    law = make_law(name)
    for up, low in zip(*random_velocities(), strict=True):
        f = law.command(up, low)
        assert np.all(f * (up - low) <= 0.0)


def test_semi_active_equals_gated_active_times_no_jerk():
    semi, active = make_law("skyhook_semi_c20"), make_law("skyhook_active_c10", c_sky=20e3)
    for up, low in zip(*random_velocities(50), strict=True):
        fa = active.command(up, low)
        high = up * (up - low) >= 0
        expected = np.where(high, fa, 0.0) * (1 - np.exp(-np.abs(up - low) / 0.01))
        assert semi.command(up, low) == pytest.approx(expected)


# --- modal transforms and modal skyhook ----------------------------------------------------------

def test_modal_estimator_inverts_the_kinematics():
    T, P = GEOM.kinematics(), GEOM.modal_estimator()
    assert P @ T == pytest.approx(np.eye(3))  # eqs 2.34-2.39 undo eq 2.21
    c = GEOM.l_r * GEOM.w_r / (GEOM.l_f * GEOM.w_f)
    assert P @ [1.0, -1.0, -c, c] == pytest.approx(np.zeros(3), abs=1e-12)  # its null space
    q = np.array([0.01, 0.02, -0.03])  # z, th_x, th_y: by eq 2.21 with the thesis signs
    corners = [q[0] - GEOM.w_f * q[1] + GEOM.l_f * q[2], q[0] + GEOM.w_f * q[1] + GEOM.l_f * q[2],
               q[0] - GEOM.w_r * q[1] - GEOM.l_r * q[2], q[0] + GEOM.w_r * q[1] - GEOM.l_r * q[2]]
    assert P @ corners == pytest.approx(q)


def test_force_distribution_reproduces_heave_roll_pitch_with_zero_warp():
    D = GEOM.force_distribution()
    wf, wr, lf, lr = GEOM.w_f, GEOM.w_r, GEOM.l_f, GEOM.l_r
    for fh, mr, mp in RNG.normal(0, 1000, (20, 3)):
        F = D @ [fh, mr, mp]
        assert F.sum() == pytest.approx(fh)  # eq 2.40
        assert -F[0] * wf + F[1] * wf - F[2] * wr + F[3] * wr == pytest.approx(mr)  # eq 2.41
        assert (F[0] + F[1]) * lf - (F[2] + F[3]) * lr == pytest.approx(mp)  # eq 2.42
        assert F[0] * wf - F[1] * wf - F[2] * wr + F[3] * wr == pytest.approx(0, abs=1e-9)  # 2.44


def test_active_modal_skyhook_by_hand():
    law = make_law("modal_active_h100_r50_p100")
    L, wf, wr, lf, lr = GEOM.L, GEOM.w_f, GEOM.w_r, GEOM.l_f, GEOM.l_r
    zero = np.zeros(4)
    # Pure heave velocity v: F_heave = -c_heave v split so that the pitch moment is zero.
    v = 0.1
    fh = -100e3 * v
    assert law.command(np.full(4, v), zero) == pytest.approx(
        [fh * lr / (2 * L)] * 2 + [fh * lf / (2 * L)] * 2)
    # Pure roll rate r (thesis th_x): zero warp splits M_roll equally front and rear.
    r = 0.2
    mr = -50e3 * r
    up = np.array([-wf, wf, -wr, wr]) * r
    m, n = mr / (4 * wf), mr / (4 * wr)
    assert law.command(up, zero) == pytest.approx([-m, m, -n, n])
    # Pure pitch rate q (thesis th_y): F = (a, a, b, b) with 2a + 2b = 0, 2a l_f - 2b l_r = M.
    q = 0.05
    mp = -100e3 * q
    up = np.array([lf, lf, -lr, -lr]) * q
    a = mp / (2 * L)
    assert law.command(up, zero) == pytest.approx([a, a, -a, -a])
    assert law.modal_command(up) == pytest.approx([0, 0, mp])


def test_semi_active_modal_is_the_gated_active_modal_with_no_jerk():
    semi = make_law("modal_semi_h10_r10_p5")
    active = make_law("modal_active_h100_r50_p50", c_heave=10e3, c_roll=10e3, c_pitch=5e3)
    for up, low in zip(*random_velocities(50), strict=True):
        fa, vrel = active.command(up, low), up - low
        expected = np.where(fa * vrel <= 0, fa, 0.0) * (1 - np.exp(-np.abs(vrel) / 0.01))
        assert semi.command(up, low) == pytest.approx(expected)


# --- passive -------------------------------------------------------------------------------------

def test_passive_reproduces_the_vehicle_curve():
    law = make_law("passive")
    vf, ff = VEHICLE["passive_damper.v_front"], VEHICLE["passive_damper.f_front"]
    vr, fr = VEHICLE["passive_damper.v_rear"], VEHICLE["passive_damper.f_rear"]
    for i in range(len(vf)):  # the table points themselves, relative velocity upper - lower
        f = law.command([vf[i] + 0.1, vf[i] + 0.1, vr[i] + 0.1, vr[i] + 0.1], [0.1] * 4)
        assert f == pytest.approx([ff[i], ff[i], fr[i], fr[i]])
    mid = (vf[6] + vf[7]) / 2  # piecewise linear between points
    assert law.command([mid, 0, 0, 0], [0] * 4)[0] == pytest.approx((ff[6] + ff[7]) / 2)
    # outside the table the end slopes continue (linear extrapolation, as the YAML states)
    f = law.command([vf[-1] + 0.5, vf[0] - 0.5, vr[-1] + 0.5, vr[0] - 0.5], [0] * 4)
    slope = [(ff[-1] - ff[-2]) / (vf[-1] - vf[-2]), (ff[1] - ff[0]) / (vf[1] - vf[0]),
             (fr[-1] - fr[-2]) / (vr[-1] - vr[-2]), (fr[1] - fr[0]) / (vr[1] - vr[0])]
    assert f == pytest.approx([ff[-1] + 0.5 * slope[0], ff[0] - 0.5 * slope[1],
                               fr[-1] + 0.5 * slope[2], fr[0] - 0.5 * slope[3]])
    # a damper: force opposes the relative velocity, slope at 0 = the linear equivalent c_f, c_r
    up, low = random_velocities()
    for u, lo in zip(up, low, strict=True):
        assert np.all(law.command(u, lo) * (u - lo) <= 0)
    eps = 1e-3
    f = law.command([eps, 0, eps, 0], [0] * 4)
    assert -f[0] / eps == pytest.approx(VEHICLE["cab.c_f"]) and -f[2] / eps == pytest.approx(
        VEHICLE["cab.c_r"])


def test_passive_needs_the_curve():
    vehicle = {k: v for k, v in VEHICLE.items() if not k.startswith("passive_damper.")}
    with pytest.raises(ValueError, match="lacks passive_damper.v_front"):
        make_law("passive", vehicle)
    bad = {**VEHICLE, "passive_damper.v_front": [0.0, 0.0, 1.0]}
    bad["passive_damper.f_front"] = [0.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="strictly increasing"):
        make_law("passive", bad)


# --- LQR -----------------------------------------------------------------------------------------

def test_cab_model_matches_the_thesis_equations_where_they_are_consistent():
    # one k, one c and no stabiliser, as the thesis
    g = CabGeometry(**{**GEOM.__dict__, "k_r": GEOM.k_f, "c_r": GEOM.c_f, "k_arb": 0.0})
    k, c, m, jx, jy = g.k_f, g.c_f, g.m_c, g.J_xx, g.J_yy
    lf, lr, wf, wr = g.l_f, g.l_r, g.w_f, g.w_r
    A, B = lqr_design.cab_model(g)
    stiff = np.array([[-4 * k, 0, -2 * k * (lf - lr)],
                      [0, -2 * k * (wf**2 + wr**2), 0],
                      [-2 * k * (lf - lr), 0, -2 * k * (lf**2 + lr**2)]])
    minv = np.diag([1 / m, 1 / jx, 1 / jy])
    assert A[3:, :3] == pytest.approx(minv @ stiff)  # eq 2.70
    assert A[3:, 3:] == pytest.approx(np.zeros((3, 3))) and A[:3, 3:] == pytest.approx(np.eye(3))
    b = np.array([[1, 1, 1, 1], [-wf, wf, -wr, wr], [lf, lf, -lr, -lr]])  # eq 2.71, w_l -> w_f
    assert B[3:] == pytest.approx(minv @ b) and B[:3] == pytest.approx(np.zeros((3, 4)))
    Ad, _ = lqr_design.cab_model(g, damped=True)
    # eq 2.28's damping block, with row 6's heave term corrected to -2c(l_f - l_r)
    damp = stiff * c / k
    assert Ad[3:, 3:] == pytest.approx(minv @ damp)


def _are_via_hamiltonian(A, B, Q, R):
    """Independent Riccati solution: the stable invariant subspace of the Hamiltonian."""
    n = A.shape[0]
    H = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    w, v = np.linalg.eig(H)
    stable = v[:, w.real < 0]
    assert stable.shape[1] == n
    return np.real(stable[n:] @ np.linalg.inv(stable[:n]))


@pytest.mark.parametrize("name", ["lqr_q1", "lqr_q10", "lqr_q20"])
def test_lqr_gain_is_the_riccati_solution_and_stabilises(name):
    law = make_law(name)
    A, B = law.A, law.B
    Q, R = PRESETS[name].gains["q_scale"] * lqr_design.Q0, lqr_design.R0
    S = law.S
    residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T) @ S + Q
    assert np.abs(residual).max() < 1e-6 * np.abs(Q).max()
    S_ind = _are_via_hamiltonian(A, B, Q, R)
    assert S == pytest.approx(S_ind, rel=1e-6, abs=1e-6 * np.abs(S).max())
    assert law.G == pytest.approx(np.linalg.solve(R, B.T @ S_ind), rel=1e-6,
                                  abs=1e-6 * np.abs(law.G).max())
    assert np.linalg.eigvals(A - B @ law.G).real.max() < -0.1
    # symmetric cab: left and right corners get mirrored gains
    assert law.G[0, [0, 2, 3, 5]] == pytest.approx(law.G[1, [0, 2, 3, 5]])


def test_lqr_command_is_minus_g_times_the_estimated_state():
    law = make_law("lqr_q10")
    n = 800
    t = np.arange(n) * DT
    up = np.column_stack([np.sin(2 * np.pi * f * t) * 0.1 for f in (1.0, 1.3, 2.1, 0.7)])
    low = RNG.normal(0, 0.1, (n, 4))  # the LQR uses the upper velocities only
    got = np.array([law.command(u, lo) for u, lo in zip(up, low, strict=True)])
    # independent: eq 4.3 discretised by scipy.signal.bilinear, filtered with lfilter
    om, z = law.gains["integrator_omega"], law.gains["integrator_zeta"]
    b, a = scipy.signal.bilinear([1.0, 0.0], [1.0, 2 * z * om, om**2], fs=1 / DT)
    pos = scipy.signal.lfilter(b, a, up, axis=0)
    P = GEOM.modal_estimator()
    x = np.hstack([pos @ P.T, up @ P.T])
    assert got == pytest.approx(-x @ law.G.T, rel=1e-7, abs=1e-6)  # N
    law.reset()
    again = np.array([law.command(u, lo) for u, lo in zip(up, low, strict=True)])
    assert again == pytest.approx(got, rel=1e-12, abs=1e-12)


def test_pseudo_integrator_frequency_response_matches_eq_4_3():
    freqs = np.array([0.05, 0.1, 0.3, 1.0, 1.35, 3.0, 8.0, 20.0])  # Hz
    om, zeta = lqr_design.INTEGRATOR_OMEGA, lqr_design.INTEGRATOR_ZETA
    integ = lqr_design.PseudoIntegrator(len(freqs), DT, om, zeta)
    n_settle, n_fit = int(40 / DT), int(20 / DT)  # transient time constant 1/(zeta omega) ~ 5 s
    k = np.arange(n_settle + n_fit)
    w = 2 * np.pi * freqs
    y = np.empty((n_fit, len(freqs)))
    for i in k:
        out = integ.step(np.sin(w * i * DT))
        if i >= n_settle:
            y[i - n_settle] = out
    t = k[n_settle:] * DT
    _, h = scipy.signal.freqs([1.0, 0.0], [1.0, 2 * zeta * om, om**2], worN=w)
    for j in range(len(freqs)):  # least-squares fit of y = a sin + b cos
        basis = np.column_stack([np.sin(w[j] * t), np.cos(w[j] * t)])
        a, b = np.linalg.lstsq(basis, y[:, j], rcond=None)[0]
        measured = complex(a, b)  # response to sin(wt) is Im(H e^{iwt}) -> a + ib = H
        assert abs(measured) == pytest.approx(abs(h[j]), rel=0.01), freqs[j]
        assert np.angle(measured / h[j]) == pytest.approx(0, abs=np.radians(1.0)), freqs[j]


def test_pseudo_integrator_washes_out_a_constant_velocity():
    integ = lqr_design.PseudoIntegrator(1, DT)
    for _ in range(int(40 / DT)):
        y = integ.step([0.01])
    assert abs(y[0]) < 1e-4  # a pure integrator would be at 0.4 m


# --- gains, validation, state --------------------------------------------------------------------

@pytest.mark.parametrize("bad", [{"c_sky": -1.0}, {"c_sky": math.nan}, {"c_sky": math.inf},
                                 {"c_sky": True}, {"c_heave": 1.0}, {"v0": "x"}])
def test_invalid_gain_changes_are_refused_and_the_old_values_stay(bad):
    law = make_law("skyhook_semi_c5")
    before = dict(law.gains)
    with pytest.raises(ValueError):
        law.set_gains(**bad)
    assert law.gains == before


def test_gain_changes_take_effect_and_lqr_re_solves():
    law = make_law("skyhook_active_c10")
    law.set_gains(c_sky=30e3)
    assert law.command([0.1, 0, 0, 0], [0] * 4)[0] == pytest.approx(-3000.0)
    lqr = make_law("lqr_q1")
    g1 = lqr.G.copy()
    with pytest.raises(ValueError, match="q_scale must be > 0"):
        lqr.set_gains(q_scale=0.0)
    assert lqr.G == pytest.approx(g1)
    # numerically no control (the undamped cab stays undamped): now refused by the gain's range
    with pytest.raises(ValueError, match=r"no stabilising Riccati solution|<= 1e\+07"):
        lqr.set_gains(r_scale=1e30)
    assert lqr.check_gain("r_scale", 1e30) and lqr.gains["r_scale"] == 1.0
    assert lqr.G == pytest.approx(g1)
    lqr.set_gains(q_scale=10.0)
    assert lqr.G == pytest.approx(make_law("lqr_q10").G)


def test_invalid_velocities_are_refused_without_touching_the_state():
    law = make_law("lqr_q1")
    first = law.command([0.1, 0.1, 0.1, 0.1], [0] * 4)
    with pytest.raises(ValueError, match="finite"):
        law.command([math.nan, 0, 0, 0], [0] * 4)
    with pytest.raises(ValueError, match="4 upper"):
        law.command([0.1, 0.1, 0.1], [0] * 4)
    law2 = make_law("lqr_q1")
    law2.command([0.1, 0.1, 0.1, 0.1], [0] * 4)
    assert law.command([0.2] * 4, [0] * 4) == pytest.approx(law2.command([0.2] * 4, [0] * 4))
    assert first == pytest.approx(make_law("lqr_q1").command([0.1] * 4, [0] * 4))


def test_law_classes_take_a_geometry_directly():
    assert isinstance(make_law("modal_semi_h10_r5_p5"), ModalSkyhookLaw)
    assert isinstance(make_law("lqr_q1"), LqrLaw) and isinstance(make_law("skyhook_semi_c1"),
                                                                  SkyhookLaw)
    with pytest.raises(ValueError, match="cab.l_f must be"):
        CabGeometry(**{**GEOM.__dict__, "l_f": -1.0})
    with pytest.raises(ValueError, match="lacks cab.m_c"):
        CabGeometry.from_vehicle({k: v for k, v in VEHICLE.items() if k != "cab.m_c"})
