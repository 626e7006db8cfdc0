"""The linear part of the truck model: mass, stiffness and damping, state space, discretisation.

Coordinates and generalised velocities: cab_plant.kinematics (q (15), w = [dq/dt, v_y, r]
(17)). State x = [q, w, psi] (33), psi = heading. Inputs u = [z_post (4), zdot_post (4),
steering-wheel angle, F (4)]: post heights/velocities fl fr rl rr, and the cab corner forces
not in the linear part (+ up on the cab, - on the frame).

Assembly (Kane's method on the small-motion maps of cab_plant.kinematics): the mass matrix is
the sum over the rigid bodies of m V'V + W' I W (V the CoG map, W the rate map), plus the modal
masses of the frame's bending and torsion; every spring and damper adds k d'd with d the map of
its deflection; gravity adds the geometric stiffness of the loads carried above or below the
points the bodies rotate about; the forward speed v adds the centripetal m v r of every body.
"""

import numpy as np
from scipy.linalg import expm

from cab_plant.kinematics import NQ, NW, PHI_C, Q_B, Q_T, TH_C, VY, Kinematics, R, e
from cab_plant.params import G, TruckParams

NX = NQ + NW + 1
NU_ROAD = 9     # post z (4), post zdot (4), steering (1): first-order hold
NU_F = 4        # corner forces: zero-order hold
NU = NU_ROAD + NU_F
IDX_PSI = NX - 1


def mount_deflections(kin: Kinematics) -> np.ndarray:
    """(3, 4, NW): x, y, z deflection maps (upper minus lower mount) of the four cab corners."""
    out = np.empty((3, 4, NW))
    for i in range(4):
        upper, lower = kin.mount(i)
        out[:, i] = upper - lower
    return out


def mass_matrix(p: TruckParams, kin: Kinematics | None = None) -> np.ndarray:
    """(NW, NW) generalised mass, symmetric positive definite."""
    kin = kin or Kinematics(p)
    M = np.zeros((NW, NW))
    for m, inertia, V, W in kin.bodies():
        M += m * V.T @ V + W.T @ (inertia[:, None] * W)
    M[Q_B, Q_B] += p.frame["m_bend"]
    M[Q_T, Q_T] += p.frame["J_tors"]
    return M


def _geometric_stiffness(p: TruckParams, kin: Kinematics) -> np.ndarray:
    """(NQ, NQ) gravity's first-order effect (second-order potential) of the vertical loads on
    the cab and the frame: a load F_z (+ up) at a point p_z above the point its body rotates
    about adds F_z p_z to the body's roll and pitch stiffness (the cab hangs its weight on mounts
    h_c below its CoG: -m_c g h_c; the frame carries its own weight and the cab's relative to its
    roll axis and pitch centre). The axles' loads act at the roll and pitch centres (Segel's
    single-track model)."""
    c, fr = p.cab, p.frame_body
    K = np.zeros((NQ, NQ))
    for angle in (PHI_C, TH_C):
        K[angle, angle] -= c["m_c"] * G * c["h_c"]
    share = np.array([p.cab["l_r"]] * 2 + [p.cab["l_f"]] * 2) / (2 * (c["l_f"] + c["l_r"]))
    loads = [(-fr["m"] * G, fr["x"], p.h_cg + fr["z"], False)]
    loads += [(-c["m_c"] * G * share[i], p.x_c + p.corner_xy[i, 0], c["z_mount"], True)
              for i in range(4)]
    for f_z, X, Z, flex in loads:
        roll = kin.frame_roll(X, flex)[:NQ]
        pitch = kin.frame_pitch(X, flex)[:NQ]
        K += f_z * (Z - kin.h_ra) * np.outer(roll, roll)
        K += f_z * (Z - p.h_pitch) * np.outer(pitch, pitch)
    return K


def stiffness_damping(p: TruckParams, c_nom: np.ndarray, kin: Kinematics | None = None):
    """Kq (NQ, NQ), Cq (NQ, NQ) and the road input matrices Kr (NQ, 4), Cr (NQ, 4) from the
    springs and dampers (c_nom (4,): the linear part of each cab damper's hardware)."""
    kin = kin or Kinematics(p)
    Kq, Cq = np.zeros((NQ, NQ)), np.zeros((NQ, NQ))
    Kr, Cr = np.zeros((NQ, 4)), np.zeros((NQ, 4))
    c = p.cab

    def element(d: np.ndarray, k: float, damping: float) -> None:
        d = d[:NQ]
        Kq[:] += k * np.outer(d, d)
        Cq[:] += damping * np.outer(d, d)

    dx, dy, dz = mount_deflections(kin)
    for i in range(4):
        side = "front" if i < 2 else "rear"
        element(dz[i], c[f"k_{side[0]}"], c_nom[i] + c[f"c_res_{side}"])
        element(dy[i], c[f"k_y_{side}"], c[f"c_y_{side}"])
        if side == "front":
            element(dx[i], c["k_x_front"], c["c_x_front"])
    x_front = p.x_c + c["l_f"]
    element(e(PHI_C) - kin.frame_roll(x_front), c["k_arb"], 0.0)
    for ax, iz, posts in ((p.front, 6, (0, 1)), (p.rear, 8, (2, 3))):
        for side, post in zip((1.0, -1.0), posts, strict=True):
            for k, damping, y in ((ax.k_s, 0.0, ax.s), (0.0, ax.c_s, ax.d)):
                frame = kin.frame_point(ax.x, side * y, kin.h_ra)[2]
                element(frame - kin.axle_point(ax.x, side * y, iz)[2], k, damping)
            d = kin.axle_point(ax.x, side * 0.5 * ax.track, iz)[2][:NQ]
            element(d, ax.k_t, ax.c_t)
            Kr[:, post] += ax.k_t * d
            Cr[:, post] += ax.c_t * d
        element(kin.frame_roll(ax.x) - e(iz + 1), ax.k_arb, 0.0)
    fm = p.frame
    for iq, mass, f, zeta in ((Q_B, fm["m_bend"], fm["f_bend"], fm["zeta_bend"]),
                              (Q_T, fm["J_tors"], fm["f_tors"], fm["zeta_tors"])):
        omega = 2 * np.pi * f
        Kq[iq, iq] += mass * omega**2
        Cq[iq, iq] += 2 * zeta * mass * omega
    Kq += _geometric_stiffness(p, kin)
    return Kq, Cq, Kr, Cr


def continuous(p: TruckParams, c_nom: np.ndarray, speed: float):
    """A (NX, NX), B (NX, NU) of dx/dt = A x + B u."""
    if not (np.isfinite(speed) and speed > 0.5):
        raise ValueError(f"speed = {speed} m/s must be finite and > 0.5 (single-track model)")
    kin = Kinematics(p)
    Kq, Cq, Kr, Cr = stiffness_damping(p, c_nom, kin)
    M = mass_matrix(p, kin)
    v = speed
    # generalised forces Q = -Kq q - D w + Bw u
    D = np.zeros((NW, NW))
    D[:NQ, :NQ] = Cq
    a, b, C_f, C_r = p.a, p.b, p.C_f, p.C_r
    # tyre side forces F_yf = C_f (delta - (v_y + a r)/v), F_yr = -C_r (v_y - b r)/v on the
    # generalised velocities v_y (lateral) and r (yaw)
    D[VY, VY] = (C_f + C_r) / v
    D[VY, R] = (a * C_f - b * C_r) / v
    D[R, VY] = (a * C_f - b * C_r) / v
    D[R, R] = (a * a * C_f + b * b * C_r) / v
    for m, _, V, _ in kin.bodies():
        D[:, R] += m * v * V[1]          # centripetal: every body's lateral acceleration + v r
    Bw = np.zeros((NW, NU))
    Bw[:NQ, 0:4] = Kr
    Bw[:NQ, 4:8] = Cr
    Bw[VY, 8] = C_f / p.i_s
    Bw[R, 8] = a * C_f / p.i_s
    Bw[:, 9:13] = mount_deflections(kin)[2].T
    Minv = np.linalg.inv(M)
    A = np.zeros((NX, NX))
    A[:NQ, NQ:2 * NQ] = np.eye(NQ)
    A[NQ:NQ + NW, :NQ] = -Minv[:, :NQ] @ Kq
    A[NQ:NQ + NW, NQ:NQ + NW] = -Minv @ D
    A[IDX_PSI, NQ + R] = 1.0
    B = np.zeros((NX, NU))
    B[NQ:NQ + NW] = Minv @ Bw
    return A, B


def discretise(A: np.ndarray, B: np.ndarray, h: float) -> np.ndarray:
    """Exact discretisation over h with first-order hold on the road inputs and zero-order hold
    on the forces: x1 = T @ [x0, u_road0, u_road1, F] -> returns T (NX, NX + 9 + 9 + 4)."""
    n, m1, m2 = NX, NU_ROAD, NU_F
    B1, B2 = B[:, :m1], B[:, m1:]
    size = n + m1 + m1 + m1 + m2        # x, u0, ramp, slope, F
    Z = np.zeros((size, size))
    Z[:n, :n] = A
    Z[:n, n:n + m1] = B1                      # u0
    Z[:n, n + m1:n + 2 * m1] = B1             # ramp p(t) = slope * t
    Z[n + m1:n + 2 * m1, n + 2 * m1:n + 3 * m1] = np.eye(m1)
    Z[:n, n + 3 * m1:] = B2
    E = expm(Z * h)
    Phi = E[:n, :n]
    Gu0 = E[:n, n:n + m1]
    Gs = E[:n, n + 2 * m1:n + 3 * m1]         # response to the slope (u1 - u0) / h
    GF = E[:n, n + 3 * m1:]
    return np.hstack([Phi, Gu0 - Gs / h, Gs / h, GF])
