"""Truck model core (cab_plant.truck / core / linear) against independent answers."""

import numpy as np
import pytest
from plant_reference import Reference
from scipy import signal

from cab_plant.batch import TruckBatch
from cab_plant.hardware import KINDS
from cab_plant.params import CONFIGURATIONS, configure
from cab_plant.truck import RoadInput, TruckModel
from cabrig_common.vehicle import load_vehicle

G = 9.80665
V70 = 70 / 3.6


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def still(steer=0.0):
    return RoadInput(np.zeros(4), np.zeros(4), steer)


def c_lin(v):
    return np.array([v["cab.c_f"]] * 2 + [v["cab.c_r"]] * 2)


def modes(A):
    ev = np.linalg.eigvals(A)
    ev = ev[np.imag(ev) > 1e-9]
    order = np.argsort(np.abs(ev))
    return ev[order]


@pytest.mark.parametrize("kind", KINDS)
def test_static_equilibrium(vehicle, kind):
    m = TruckModel(vehicle, kind)
    for _ in range(400):
        m.step(np.zeros(4), still(), still())
    s = m.sensors()
    assert m.t == pytest.approx(1.0)
    for arr in (s.upper_z, s.upper_v, s.lower_z, s.lower_v, s.stroke, s.rel_v, s.damper_force,
                s.end_stop_force):
        assert np.all(arr == 0.0)
    for imu in s.imu.values():
        np.testing.assert_allclose(imu.linear_acceleration, [0, 0, G], atol=1e-12)
        np.testing.assert_allclose(imu.orientation, [0, 0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(imu.angular_velocity, 0.0, atol=1e-12)


def test_eigenvalues_match_independent_assembly(vehicle):
    for cfg in CONFIGURATIONS:
        m = TruckModel(vehicle, "passive_linear", configuration=cfg)
        A_ref, _ = Reference(configure(vehicle, cfg), c_lin(vehicle), V70).state_space()
        ours = modes(m._core.A[0])
        ref = modes(A_ref)
        assert len(ours) == len(ref) == 16
        np.testing.assert_allclose(ours, ref, rtol=1e-6)


def test_input_matrices_match_independent_assembly(vehicle):
    m = TruckModel(vehicle, "passive_linear")
    _, B_ref = Reference(vehicle, c_lin(vehicle), V70).state_space()
    np.testing.assert_allclose(m._core.B[0][:-1], B_ref, rtol=1e-6, atol=1e-9 * np.abs(B_ref).max())


def undamped(v: dict) -> dict:
    """v without any damping and without tyre side forces (a conservative system)."""
    zero = ["cab.c_f", "cab.c_r", "cab.c_stop", "cab.c_res_front", "cab.c_res_rear",
            "cab.c_x_front", "cab.c_y_front", "cab.c_y_rear", "axle_front.c_s", "axle_rear.c_s",
            "axle_front.c_t", "axle_rear.c_t", "handling.C_f", "handling.C_r",
            "frame.zeta_bend", "frame.zeta_tors"]
    return dict(v, **dict.fromkeys(zero, 0.0))


def test_mode_shapes_match_independent_assembly(vehicle):
    """Undamped modes: eigenvectors of (K, M) of the independent assembly (scipy.linalg.eig)
    satisfy the model's q_dd = -w^2 q (no damping; a huge yaw inertia keeps r ~ 0, so the
    centripetal v r and the single-track forces drop out)."""
    from scipy.linalg import eig

    v = dict(undamped(vehicle), **{"chassis.I_zz": 1e12})
    M, K, _ = Reference(v, np.zeros(4), V70).matrices()
    keep = list(range(15)) + [15]                 # q and v_y (r frozen by the yaw inertia)
    Mq = M[np.ix_(keep, keep)]
    Kq = np.zeros((16, 16))
    Kq[:15, :15] = K
    w2, vecs = eig(Kq[:15, :15], Mq[:15, :15] - np.outer(Mq[:15, 15], Mq[15, :15]) / Mq[15, 15])
    A = TruckModel(v, "passive_linear")._core.A[0]
    checked = 0
    for i in range(15):
        if np.real(w2[i]) < 1.0:
            continue
        phi = np.real(vecs[:, i])
        x = np.zeros(33)
        x[:15] = phi
        acc = (A @ x)[15:30]
        # a mode shape satisfies q_dd = -w^2 q
        np.testing.assert_allclose(acc, -np.real(w2[i]) * phi, atol=1e-6 * np.abs(w2[i]))
        checked += 1
    assert checked >= 12


def test_reference_sanity_frequencies(vehicle):
    """Cab on a (practically) rigid frame, without its horizontal links' lever (h_c = 0) and
    without the stabiliser: the reference's pure 3-DOF frequencies (sec 4); with the mount plane
    h_c below the CoG and the stabiliser: its rotation about the mount plane + gravity +
    stabiliser (roll 0.76, pitch 0.75 Hz); the coupled truck: wheel hop and axle tramp near the
    reference's 10-DOF table."""
    rigid = {"chassis.m_s": 1e9, "chassis.I_xx": 1e12, "chassis.I_yy": 1e12,
             "chassis.I_zz": 1e12, "chassis.h_s": 0.0, "frame.f_bend": 500.0,
             "frame.f_tors": 500.0, "cab.k_y_front": 1e9, "cab.k_y_rear": 1e9,
             "cab.k_x_front": 1e9, "cab.c_res_front": 0.0, "cab.c_res_rear": 0.0}
    for extra, want in (({"cab.h_c": 0.0, "cab.k_arb": 0.0}, [0.76, 1.20, 1.35]),
                        ({}, [0.75, 0.76, 1.35])):
        f = np.abs(modes(TruckModel(dict(vehicle, **rigid, **extra),
                                    "passive_linear")._core.A[0])) / 2 / np.pi
        cab = sorted(x for x in f if 0.5 < x < 2.0)
        np.testing.assert_allclose(cab, want, rtol=0.03)
    f = np.abs(modes(TruckModel(vehicle, "passive_linear")._core.A[0])) / 2 / np.pi
    for target in (9.2, 9.7, 11.6, 13.0, 1.16):
        assert np.min(np.abs(f - target)) / target < 0.05, (target, f)


def test_frame_modes_are_the_modal_data(vehicle):
    """The frame alone (nothing attached: no springs, no cab, no tyres): its free-free bending
    and torsion modes at exactly the given frequencies and damping."""
    free = {k: 1e-6 for k in ("cab.k_f", "cab.k_r", "cab.k_arb", "cab.k_x_front",
                             "cab.k_y_front", "cab.k_y_rear", "axle_front.k_s",
                             "axle_rear.k_s", "axle_front.k_arb", "axle_rear.k_arb",
                             "axle_front.k_t", "axle_rear.k_t", "cab.h_c", "chassis.h_s")}
    # (1 uN/m: attached, but nothing to a frame mode of MN/m)
    # the cab's weight on mounts at the pitch and roll centre's height: no gravity stiffness
    v = dict(undamped(vehicle), **free, **{"frame.zeta_bend": 0.03, "frame.zeta_tors": 0.02,
                                           "cab.z_mount": vehicle["chassis.h_cg"],
                                           "chassis.h_pitch": vehicle["chassis.h_cg"]})
    ev = modes(TruckModel(v, "passive_linear")._core.A[0])
    for f, zeta in ((v["frame.f_bend"], 0.03), (v["frame.f_tors"], 0.02)):
        hit = ev[np.argmin(np.abs(np.abs(ev) / 2 / np.pi - f))]
        assert abs(hit) / 2 / np.pi == pytest.approx(f, rel=1e-6)
        assert -hit.real / abs(hit) == pytest.approx(zeta, rel=1e-6)


def test_mount_stiffness_hand_calculation(vehicle):
    """The stiffness the cab sees relative to the frame, entry by entry by hand: lateral
    (front bushings + rear links), longitudinal (front bushings), yaw (the lateral elements at
    l_f, l_r and the longitudinal ones at +-w_f), and roll (corner springs on the half tracks,
    the stabiliser, the lateral elements on the lever h_c, less gravity m_c g h_c)."""
    from cab_plant.kinematics import PHI_C, PSI_C, TH_C, X_C, Y_C
    from cab_plant.linear import stiffness_damping

    c = {k[4:]: val for k, val in vehicle.items() if k.startswith("cab.")}
    p = TruckModel(vehicle, "passive_linear").params
    K, _, _, _ = stiffness_damping(p, np.zeros(4))
    ky = 2 * c["k_y_front"] + 2 * c["k_y_rear"]
    assert K[Y_C, Y_C] == pytest.approx(ky)
    assert K[X_C, X_C] == pytest.approx(2 * c["k_x_front"])
    assert K[PSI_C, PSI_C] == pytest.approx(2 * c["k_y_front"] * c["l_f"] ** 2 + 2 * c["k_y_rear"]
                                           * c["l_r"] ** 2 + 2 * c["k_x_front"] * c["w_f"] ** 2)
    k_roll = 2 * (c["k_f"] * c["w_f"] ** 2 + c["k_r"] * c["w_r"] ** 2) + c["k_arb"]
    g_term = c["m_c"] * G * c["h_c"]
    assert K[PHI_C, PHI_C] == pytest.approx(k_roll + ky * c["h_c"] ** 2 - g_term)
    k_pitch = 2 * (c["k_f"] * c["l_f"] ** 2 + c["k_r"] * c["l_r"] ** 2)
    assert K[TH_C, TH_C] == pytest.approx(k_pitch + 2 * c["k_x_front"] * c["h_c"] ** 2 - g_term)
    # the lateral elements couple the lateral displacement and the roll over the lever h_c
    assert K[Y_C, PHI_C] == pytest.approx(ky * c["h_c"])


def test_energy_conserved_without_damping(vehicle):
    """No damping anywhere and no tyre side forces, a huge yaw inertia (so the centripetal v r,
    which does work through the fixed forward speed, stays off): the independent energy
    1/2 w'Mw + 1/2 q'Kq stays constant over 5 s of free vibration of every coordinate."""
    v = dict(undamped(vehicle), **{"chassis.I_zz": 1e12})
    m = TruckModel(v, "passive_linear")
    M, K, _ = Reference(v, np.zeros(4), V70).matrices()
    x = m._core.x
    x[0, :15] = [0.005, 0.002, -0.002, 0.004, 0.0015, 0.001, 0.002, 0.001, -0.0015, 0.0005,
                 0.001, -0.001, 0.002, 0.0005, 0.0002]
    x[0, 15:32] = [0.02, -0.01, 0.005, 0.0, 0.005, 0.0, 0.05, 0.0, 0.0, 0.02, 0.01, 0.0, -0.01,
                   0.0, 0.01, 0.0, 0.0]

    def energy():
        q, w = m.state[:15], m.state[15:32]
        return 0.5 * w @ M @ w + 0.5 * q @ K @ q

    e0 = energy()
    es, strokes = [], []
    for _ in range(2000):
        m.step(np.zeros(4), still(), still())
        es.append(energy())
        strokes.append(m.sensors().stroke)
    assert np.max(np.abs(strokes)) < v["cab.stop_clearance"]   # linear throughout
    assert np.max(np.abs(np.array(es) - e0)) / e0 < 1e-6


def _sine_amp(y, t, w):
    X = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(X, y, rcond=None)
    return c[0] + 1j * c[1]   # y ~ Im(A e^{iwt}) with A = c0 + i c1


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # ss2tf of a 32-state model
@pytest.mark.parametrize("freq", [0.9, 1.6, 4.0, 9.5])
def test_frequency_response_sine_dwell(vehicle, freq):
    """Sine on post fl through the real integrator against the independent linear model's
    response (scipy.signal), to the B-pillar vertical acceleration and the fl/rr strokes."""
    amp = 0.002
    ref = Reference(vehicle, c_lin(vehicle), V70)
    A, B = ref.state_space()
    m = TruckModel(vehicle, "passive_linear")
    p = m.params
    xb, yb = p.sensor_pos["b_pillar"][:2]
    # outputs: B-pillar a_z = z_c_dd + y phi_c_dd - x theta_c_dd; strokes fl, rr
    # outputs: B-pillar a_z = z_c_dd + y phi_c_dd - x theta_c_dd (rows 15-17 of A are the cab's
    # accelerations); strokes fl, rr from the independent assembly's mount points
    from plant_reference import jacobian
    C = np.zeros((3, 32))
    C[0] = A[15] + yb * A[16] - xb * A[17]
    for row, i in ((1, 0), (2, 3)):
        C[row, :15] = jacobian(lambda q, i=i: np.subtract(*ref.mount(q, i)), 15)[2]
    D = np.zeros((3, 2))
    D[0] = [B[15, 0] + yb * B[16, 0] - xb * B[17, 0], B[15, 4] + yb * B[16, 4] - xb * B[17, 4]]
    # input post fl height z with zdot = s z: two-input system evaluated at s = jw
    w = 2 * np.pi * freq
    Hz = C @ np.linalg.solve(1j * w * np.eye(32) - A, B[:, 0] + 1j * w * B[:, 4]) + D[:, 0] \
        + 1j * w * D[:, 1]
    # the same through scipy.signal for the z channel alone (a check of the algebra above)
    _, Hs = signal.freqresp(signal.StateSpace(A, B[:, [0]], C[[1]], np.zeros((1, 1))), w=[w])
    Hz1 = C[1] @ np.linalg.solve(1j * w * np.eye(32) - A, B[:, 0])
    assert Hs[0] == pytest.approx(Hz1, rel=1e-6)
    # simulate: settle (lowest damping ~0.15 at 1.2 Hz) then fit over whole periods
    n_settle, n_per = int(8.0 / m.dt), max(1, int(round(2.0 * freq)))
    n_fit = int(round(n_per / freq / m.dt))
    k_tot = n_settle + n_fit
    t = np.arange(k_tot + 1) * m.dt
    u = np.zeros((k_tot + 1, 9))
    u[:, 0], u[:, 4] = amp * np.sin(w * t), amp * w * np.cos(w * t)
    out = m.run(np.zeros((k_tot, 4)), u)         # the real step(), all outputs (tested equal)
    ys = np.column_stack([out["imu"]["b_pillar"][0][n_settle + 1:, 2] - G,
                          out["stroke"][n_settle + 1:, 0], out["stroke"][n_settle + 1:, 3]])
    tf = t[n_settle + 1:]
    for j in range(3):
        got = _sine_amp(ys[:, j], tf, w) / amp
        want = Hz[j]
        assert abs(got - want) / abs(want) < 0.02, (j, got, want)


def _rough_road(n, seed=3):
    """A band-limited random road (0.5-20 Hz, ~5 mm r.m.s.), left/right/rear delayed."""
    rng = np.random.default_rng(seed)
    dt = 0.0025
    sos = signal.butter(2, [0.5, 20.0], btype="bandpass", fs=1 / dt, output="sos")
    base = signal.sosfilt(sos, rng.normal(size=(n + 200, 2)), axis=0)
    base *= 0.005 / base.std()
    lag = int(round(3.7 / V70 / dt))
    z = np.zeros((n + 1, 4))
    z[:, 0], z[:, 1] = base[lag:lag + n + 1, 0], base[lag:lag + n + 1, 1]
    z[:, 2], z[:, 3] = base[:n + 1, 0], base[:n + 1, 1]
    zd = np.gradient(z, dt, axis=0)
    return z, zd


def test_step_halving_changes_rms_little(vehicle):
    """20 s rough road, nonlinear passive dampers: the ISO 2631-1 Wk-weighted r.m.s.
    (comfort_eval.iso2631) and the plain r.m.s. of the B-pillar vertical acceleration with 1 and
    2 substeps per 2.5 ms step differ by < 0.5 %."""
    from comfort_eval.iso2631 import weight

    n = 8000
    z, zd = _rough_road(n)
    u = np.column_stack([z, zd, np.zeros(n + 1)])
    plain, wk = [], []
    for sub in (1, 2):
        m = TruckModel(vehicle, "passive", substeps=sub, stop_substeps=8 * sub)
        a = m.run(np.zeros((n, 4)), u)["imu"]["b_pillar"][0][1:, 2] - G
        plain.append(np.sqrt(np.mean(a**2)))
        wk.append(np.sqrt(np.mean(weight(a, 1 / m.dt, "k") ** 2)))
    assert plain[0] > 0.05 and wk[0] > 0.05
    assert abs(plain[0] - plain[1]) / plain[1] < 0.005
    assert abs(wk[0] - wk[1]) / wk[1] < 0.005


def test_lane_change_steady_state(vehicle):
    """Constant steering (driving configuration, a torsionally stiff frame): yaw rate, lateral
    acceleration, chassis and cab roll against the steady state of the equations solved by
    hand: the single track about the truck's CoG, and the cab's roll moment balance about its
    CoG, k_roll (phi_c - phi_s) = m_c h_c (a_y + g phi_c) (the lateral links carry m_c a_y at
    the mount plane, h_c below the CoG; gravity acts on the tilted cab)."""
    v = dict(vehicle, **{"frame.f_tors": 200.0, "frame.f_bend": 200.0})
    delta_sw = np.radians(15.0)   # 30 deg would put the cab on its roll stops
    m = TruckModel(v, "passive_linear", configuration="driving")
    for _ in range(int(8 / m.dt)):
        m.step(np.zeros(4), still(delta_sw), still(delta_sw))
    s, x = m.sensors(), m.state
    U, a, b = V70, v["chassis.a"], v["chassis.b"]
    m_f, m_r = v["axle_front.m"], v["axle_rear.m"]
    mass = v["chassis.m_s"] + m_f + m_r
    x_g = (m_f * a - m_r * b) / mass          # the truck's CoG ahead of the sprung CoG
    a_g, b_g, L = a - x_g, b + x_g, a + b
    Cf, Cr = v["handling.C_f"], v["handling.C_r"]
    delta = delta_sw / v["handling.steering_ratio"]
    K_us = mass / L * (b_g / Cf - a_g / Cr)       # rad / (m/s^2)
    r = U * delta / (L + K_us * U**2)
    ay = U * r
    assert x[31] == pytest.approx(r, rel=1e-3)
    # the front axle has no roll-induced lateral motion: it reads a_y (tilted by the axle roll)
    f_ax = s.imu["front_axle"].linear_acceleration
    assert f_ax[1] == pytest.approx(ay + G * np.sin(x[7]), rel=1e-3)
    c = v
    k_roll = 2 * (c["cab.k_f"] * c["cab.w_f"] ** 2 + c["cab.k_r"] * c["cab.w_r"] ** 2) \
        + c["cab.k_arb"]
    want = c["cab.m_c"] * c["cab.h_c"] * (ay + G * x[1]) / k_roll
    assert x[1] - x[4] == pytest.approx(want, rel=2e-3)
    # the lateral links carry the cab's lateral inertia force: their deflections at the mount
    # plane, y_c + psi_c x_i + h_c (phi_c - phi_s), times their rates sum to -m_c a_y
    k_i = [c["cab.k_y_front"]] * 2 + [c["cab.k_y_rear"]] * 2
    x_i = [c["cab.l_f"]] * 2 + [-c["cab.l_r"]] * 2
    force = sum(k * (x[11] + x[12] * xi + c["cab.h_c"] * (x[1] - x[4]))
                for k, xi in zip(k_i, x_i, strict=True))
    assert force == pytest.approx(-c["cab.m_c"] * ay, rel=2e-3)
    # chassis rolls outward (left turn -> left side up, REP-103), a few degrees per g
    grad = np.degrees(x[4]) / (ay / G)
    assert 4.0 < grad < 10.0


def test_imu_specific_force_tilt(vehicle):
    """A static roll/pitch of the cab (set as the state) tilts gravity in the sensor frame."""
    m = TruckModel(vehicle, "passive_linear")
    # free the dynamics: look at the accelerometer reading only through specific_force
    from cab_plant.core import quaternion, specific_force
    phi, th = np.array([0.1]), np.array([-0.05])
    f = specific_force(np.zeros(1), np.zeros(1), np.zeros(1), phi, th)[0]
    R = np.array([[np.cos(th[0]), 0, np.sin(th[0])], [0, 1, 0],
                  [-np.sin(th[0]), 0, np.cos(th[0])]]) @ np.array(
        [[1, 0, 0], [0, np.cos(phi[0]), -np.sin(phi[0])], [0, np.sin(phi[0]), np.cos(phi[0])]])
    np.testing.assert_allclose(f, R.T @ [0, 0, G], atol=1e-12)
    q = quaternion(phi, th, np.array([0.3]))[0]
    x, y, z, w = q
    Rq = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    Rz = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    np.testing.assert_allclose(Rq, Rz @ R, atol=1e-12)
    assert m.sensors().imu["b_pillar"].orientation[3] == 1.0


def test_imu_kinematics_against_scipy_rotations():
    """Several rows and IMUs at once (the gather's indexing): specific force R^T (a + g e_z) and
    quaternion of Rz(psi) Ry(th) Rx(phi) against scipy's rotations."""
    from scipy.spatial.transform import Rotation

    from cab_plant.core import imu_kinematics
    rng = np.random.default_rng(7)
    n, k = 6, 5
    acc = rng.normal(0.0, 3.0, (n, 3, k))
    phi, th, psi = rng.uniform(-0.6, 0.6, (3, n, k))
    out = imu_kinematics(acc, np.stack([phi, th, phi / 2, th / 2, psi / 2], axis=1))
    for i in range(n):
        for j in range(k):
            rot = Rotation.from_euler("ZYX", [psi[i, j], th[i, j], phi[i, j]])
            q = rot.as_quat()                      # x y z w
            q = q if q[3] * out[i, 6, j] >= 0 else -q
            np.testing.assert_allclose(out[i, 3:7, j], q, atol=1e-12)
            tilt = Rotation.from_euler("ZYX", [0.0, th[i, j], phi[i, j]])
            f = tilt.inv().apply(acc[i, :, j] + [0.0, 0.0, G])
            np.testing.assert_allclose(out[i, 0:3, j], f, atol=1e-12)


def test_batch_matches_single_model(vehicle):
    n = 200
    z, zd = _rough_road(n, seed=5)
    cf = [2000.0, 3000.0, 6000.0]
    b = TruckBatch.variants(vehicle, {"cab.c_f": cf}, hardware_front="semi_active",
                            hardware_rear="passive")
    rng = np.random.default_rng(1)
    cmds = rng.normal(0, 500, size=(n, 3, 4))
    singles = [TruckModel(dict(vehicle, **{"cab.c_f": c}), "semi_active", "passive") for c in cf]
    for k in range(n):
        r0, r1 = np.r_[z[k], zd[k], 0.0], np.r_[z[k + 1], zd[k + 1], 0.0]
        b.step(cmds[k], r0, r1)
        for i, s in enumerate(singles):
            s.step(cmds[k, i], RoadInput(z[k], zd[k], 0.0), RoadInput(z[k + 1], zd[k + 1], 0.0))
    out = b.outputs()
    for i, s in enumerate(singles):
        np.testing.assert_allclose(b.state[i], s.state, atol=1e-12)
        np.testing.assert_allclose(out["imu"]["b_pillar"][0][i],
                                   s.sensors().imu["b_pillar"].linear_acceleration, atol=1e-9)


def test_sensor_latency_and_noise(vehicle):
    z, zd = _rough_road(60, seed=2)
    exact = TruckModel(vehicle)
    late = TruckModel(vehicle, sensor_latency_steps=3)
    noisy = TruckModel(vehicle, sensor_noise=0.05, seed=4)
    hist = []
    for k in range(60):
        r0, r1 = RoadInput(z[k], zd[k], 0.0), RoadInput(z[k + 1], zd[k + 1], 0.0)
        for m in (exact, late, noisy):
            m.step(np.zeros(4), r0, r1)
        hist.append(exact.sensors())
        if k >= 3:
            np.testing.assert_allclose(late.sensors().stroke, hist[k - 3].stroke, atol=1e-15)
            assert late.sensors().t == exact.t
    d = [noisy.sensors().imu["cab_cog"].linear_acceleration
         - exact.sensors().imu["cab_cog"].linear_acceleration for _ in range(150)]
    assert np.std(d) == pytest.approx(0.05, rel=0.2)


@pytest.mark.parametrize("kind", ["semi_active_ideal", "active"])
def test_run_equals_step_and_sensors(vehicle, kind):
    """The fast open-loop run() gives the same samples as step() + sensors()."""
    n = 300
    z, zd = _rough_road(n, seed=8)
    u = np.column_stack([z, zd, np.full(n + 1, 0.2)])
    rng = np.random.default_rng(2)
    cmd = rng.normal(0, 1500, (n, 4))
    fs = np.zeros(n, bool)
    fs[100:150] = True
    a, b = TruckModel(vehicle, kind), TruckModel(vehicle, kind)
    out = a.run(cmd, u, fs)
    frames = [b.sensors()]
    for k in range(n):
        b.step(cmd[k], RoadInput(z[k], zd[k], 0.2), RoadInput(z[k + 1], zd[k + 1], 0.2), fs[k])
        frames.append(b.sensors())
    assert out["t"][-1] == pytest.approx(b.t)
    for i in (0, 1, 120, 200, n):
        f = frames[i]
        np.testing.assert_allclose(out["damper_force"][i], f.damper_force, atol=1e-9)
        np.testing.assert_allclose(out["stroke"][i], f.stroke, atol=1e-15)
        for name, s in f.imu.items():
            np.testing.assert_allclose(out["imu"][name][0][i], s.linear_acceleration, atol=1e-12)
            np.testing.assert_allclose(out["imu"][name][2][i], s.orientation, atol=1e-15)


def test_large_batch_shared_among_cores_matches_single_models(vehicle):
    """A batch large enough for the parallel kernel, on a road that reaches the end stops:
    each variant is stepped on its own (its own substeps near a stop), so it is bit-identical
    to the single model with its parameters."""
    n, cf = 400, np.linspace(1500.0, 8000.0, 80)
    z, zd = _rough_road(n, seed=6)
    z, zd = 8 * z, 8 * zd
    b = TruckBatch.variants(vehicle, {"cab.c_f": cf}, hardware_front="active")
    picks = (0, 41, 79)
    singles = [TruckModel(dict(vehicle, **{"cab.c_f": cf[i]}), "active") for i in picks]
    for k in range(n):
        cmd = np.full(4, 800.0 * np.sin(0.05 * k))
        b.step(cmd, np.r_[z[k], zd[k], 0.0], np.r_[z[k + 1], zd[k + 1], 0.0])
        for s in singles:
            s.step(cmd, RoadInput(z[k], zd[k], 0.0), RoadInput(z[k + 1], zd[k + 1], 0.0))
    assert b._core.contact_substeps > 0
    out = b.outputs()
    for i, s in zip(picks, singles, strict=True):
        np.testing.assert_array_equal(b.state[i], s.state)
        np.testing.assert_array_equal(out["damper_force"][i], s.sensors().damper_force)
