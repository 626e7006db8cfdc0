"""An independent assembly of the linearised truck, for the cab_plant tests.

Written from the physical description in docs/cab_plant.md, not from cab_plant.kinematics or
cab_plant.linear: point positions from exact rotations (rotation matrices about the stated
centres), kinetic energy from the point velocities (numerical Jacobians of those positions) and
the bodies' rates, potential energy from exactly deflected springs (the cab springs carrying
their static preload, gravity on the frame), Rayleigh dissipation from the element velocities;
the matrices are the Hessians of these functions at rest (exact for quadratic forms, by
polarisation). The single-track forces are typed in from the reference's equations
(vehicle_params sec 6). Coordinates as in cab_plant.kinematics.
"""

import numpy as np

G = 9.80665
NQ, NW = 15, 17
VY, R = 15, 16
BETA, SIGMA = 4.730041, 0.982502


def rot(phi: float, th: float, psi: float = 0.0) -> np.ndarray:
    """Rotation Rz(psi) Ry(th) Rx(phi) (REP-103 roll about x, pitch about y, yaw about z)."""
    cx, sx, cy, sy, cz, sz = (np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi),
                              np.sin(psi))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def hessian(f, n: int) -> np.ndarray:
    """Hessian at 0 of a function quadratic near 0, by central differences of size eps."""
    eps = 1e-4
    H = np.zeros((n, n))
    E = np.eye(n) * eps
    for i in range(n):
        for j in range(i, n):
            H[i, j] = H[j, i] = (f(E[i] + E[j]) - f(E[i] - E[j]) - f(-E[i] + E[j])
                                 + f(-E[i] - E[j])) / (4 * eps * eps)
    return H


def jacobian(f, n: int) -> np.ndarray:
    """(3, n) derivative at 0 of a point function f(q), central differences."""
    eps = 1e-6
    return np.column_stack([(f(eps * e) - f(-eps * e)) / (2 * eps) for e in np.eye(n)])


class Reference:
    """Geometry and matrices of the linear truck from the flat vehicle dict `v` (one
    configuration's keys, cab_plant.params.configure)."""

    def __init__(self, v: dict, c_cab: np.ndarray, speed: float):
        self.v, self.c_cab, self.speed = v, np.asarray(c_cab, float), speed
        g = v.get
        self.m_c, self.h_c = g("cab.m_c"), g("cab.h_c")
        self.l_f, self.l_r, self.w_f, self.w_r = (g("cab.l_f"), g("cab.l_r"), g("cab.w_f"),
                                                  g("cab.w_r"))
        self.a, self.b = g("chassis.a"), g("chassis.b")
        self.h_cg, self.h_s = g("chassis.h_cg"), g("chassis.h_s")
        self.h_p = g("chassis.h_pitch")                       # pitch centre above ground
        self.h_ra = self.h_cg - self.h_s                      # roll axis above ground
        self.z_m = g("cab.z_mount")
        # cab CoG in ground coordinates (x from the sprung CoG, z above ground)
        self.cab_x = self.a + g("cab.x_mount_front") - self.l_f
        self.cab_z = self.z_m + self.h_c
        self.corners = np.array([[self.l_f, self.w_f], [self.l_f, -self.w_f],
                                 [-self.l_r, self.w_r], [-self.l_r, -self.w_r]])
        self.m_fr = g("chassis.m_s") - self.m_c
        # frame CoG: the sprung CoG with the cab taken out
        self.fr_x = -self.m_c * self.cab_x / self.m_fr
        self.fr_z = self.h_cg - self.m_c * (self.cab_z - self.h_cg) / self.m_fr
        # static corner loads of the cab (statics of the 4 mounts, symmetric left/right)
        share = np.array([self.l_r] * 2 + [self.l_f] * 2) / (2 * (self.l_f + self.l_r))
        self.preload = self.m_c * G * share

    # ---- frame shapes -----------------------------------------------------------------
    def _xi(self, X):
        return (self.a + self.v["frame.front"] - X) / self.v["frame.length"]

    def bend(self, X):
        x = BETA * self._xi(X)
        return (np.cosh(x) + np.cos(x) - SIGMA * (np.sinh(x) + np.sin(x))) / 2

    def twist(self, X):
        return np.cos(np.pi * self._xi(X))

    # ---- kinematics: displacement (3,) of points from q ------------------------------
    def frame_point(self, q, P, flex=True):
        """Displacement of the frame point P = (x from the sprung CoG, y, z above ground): the
        frame's deformation in its own axes first (the local twist about the roll axis, the
        bending's section rotation about the pitch-centre height and its deflection), then the
        rigid roll about the roll axis, pitch about the pitch centre and heave."""
        P = np.asarray(P, float)
        X = P[0]
        pt = P.copy()
        if flex:
            c_roll = np.array([X, 0, self.h_ra])
            pt = c_roll + rot(q[14] * self.twist(X), 0.0) @ (pt - c_roll)
            eps = 1e-6
            slope = -(self.bend(X + eps) - self.bend(X - eps)) / (2 * eps) * q[13]
            sec = np.array([X, 0, self.h_p])
            pt = sec + rot(0.0, slope) @ (pt - sec) + np.array([0, 0, self.bend(X) * q[13]])
        c_roll = np.array([0, 0, self.h_ra])
        pt = c_roll + rot(q[4], 0.0) @ (pt - c_roll)
        c_pitch = np.array([0, 0, self.h_p])
        pt = c_pitch + rot(0.0, q[5]) @ (pt - c_pitch)
        return np.array([0, 0, q[3]]) + pt - P

    def cab_point(self, q, p):
        """Displacement of the cab point p (relative to the cab CoG): the frame point at the cab
        CoG carries it horizontally, plus the cab's own x_c, y_c; absolute heave; rotation
        Rz(psi_c) Ry(theta_c) Rx(phi_c) about the CoG."""
        f = self.frame_point(q, [self.cab_x, 0, self.cab_z])
        cg = np.array([f[0] + q[10], f[1] + q[11], q[0]])
        return cg + rot(q[1], q[2], q[12]) @ p - p

    def axle_point(self, q, iz, y):
        return np.array([0.0, 0.0, q[iz] + y * np.sin(q[iz + 1])])

    def mount(self, q, i):
        """(upper, lower) displacement of cab corner i."""
        x, y = self.corners[i]
        up = self.cab_point(q, np.array([x, y, -self.h_c]))
        lo = self.frame_point(q, [self.cab_x + x, y, self.z_m])
        return up, lo

    # ---- energies -------------------------------------------------------------------
    def potential(self, q):
        v, V = self.v, 0.0
        k = [v["cab.k_f"]] * 2 + [v["cab.k_r"]] * 2
        for i in range(4):
            up, lo = self.mount(q, i)
            d = up - lo
            V += 0.5 * k[i] * d[2] ** 2 - self.preload[i] * d[2]   # preloaded air spring
            side = "front" if i < 2 else "rear"
            V += 0.5 * v[f"cab.k_y_{side}"] * d[1] ** 2
            if side == "front":
                V += 0.5 * v["cab.k_x_front"] * d[0] ** 2
        front_x = self.cab_x + self.l_f
        V += 0.5 * v["cab.k_arb"] * (q[1] - q[4] - q[14] * self.twist(front_x)) ** 2
        V += self.m_c * G * q[0]            # the cab CoG's height (linear: no stiffness)
        # the frame's weight at its CoG (roll about the roll axis, pitch about the pitch centre)
        V += self.m_fr * G * self.frame_point(q, [self.fr_x, 0, self.fr_z], flex=False)[2]
        for ax, x, iz in (("axle_front", self.a, 6), ("axle_rear", -self.b, 8)):
            s, ks, kt, tr = (v[f"{ax}.{k}"] for k in ("s", "k_s", "k_t", "track"))
            for side in (1, -1):
                ch = self.frame_point(q, [x, side * s, self.h_ra])[2]
                V += 0.5 * ks * (ch - self.axle_point(q, iz, side * s)[2]) ** 2
                V += 0.5 * kt * self.axle_point(q, iz, side * tr / 2)[2] ** 2
            V += 0.5 * v[f"{ax}.k_arb"] * (q[4] + q[14] * self.twist(x) - q[iz + 1]) ** 2
        for iq, mass, f in ((13, "frame.m_bend", "frame.f_bend"),
                            (14, "frame.J_tors", "frame.f_tors")):
            V += 0.5 * v[mass] * (2 * np.pi * v[f]) ** 2 * q[iq] ** 2
        return V

    def dissipation(self, qd):
        v, R_ = self.v, 0.0
        for i in range(4):
            up, lo = self.mount(qd, i)
            d = up - lo
            side = "front" if i < 2 else "rear"
            R_ += 0.5 * (self.c_cab[i] + v[f"cab.c_res_{side}"]) * d[2] ** 2
            R_ += 0.5 * v[f"cab.c_y_{side}"] * d[1] ** 2
            if side == "front":
                R_ += 0.5 * v["cab.c_x_front"] * d[0] ** 2
        for ax, x, iz in (("axle_front", self.a, 6), ("axle_rear", -self.b, 8)):
            d, cs, ct, tr = (v[f"{ax}.{k}"] for k in ("d", "c_s", "c_t", "track"))
            for side in (1, -1):
                ch = self.frame_point(qd, [x, side * d, self.h_ra])[2]
                R_ += 0.5 * cs * (ch - self.axle_point(qd, iz, side * d)[2]) ** 2
                R_ += 0.5 * ct * self.axle_point(qd, iz, side * tr / 2)[2] ** 2
        for iq, mass, f, z in ((13, "frame.m_bend", "frame.f_bend", "frame.zeta_bend"),
                               (14, "frame.J_tors", "frame.f_tors", "frame.zeta_tors")):
            R_ += 0.5 * 2 * v[z] * v[mass] * 2 * np.pi * v[f] * qd[iq] ** 2
        return R_

    def bodies(self):
        """(mass, inertia (3,), CoG velocity function of w, rate function of w)."""
        v = self.v

        def moving(point_fn, X, Y):
            J = jacobian(point_fn, NQ)
            return lambda w: J @ w[:NQ] + np.array([-Y * w[R], w[VY] + X * w[R], 0.0])

        I_s = np.array([v["chassis.I_xx"], v["chassis.I_yy"], v["chassis.I_zz"]])
        J_c = np.array([v["cab.J_xx"], v["cab.J_yy"], v["cab.J_zz"]])
        dz_c = self.cab_z - self.h_cg
        dz_f = self.fr_z - self.h_cg
        axles = (("axle_front", self.a, 6), ("axle_rear", -self.b, 8))
        # the frame's own inertia about its CoG (parallel axes, sprung minus cab)
        I_fr = I_s - J_c - np.array([
            self.m_c * dz_c**2 + self.m_fr * dz_f**2,
            self.m_c * (self.cab_x**2 + dz_c**2) + self.m_fr * (self.fr_x**2 + dz_f**2),
            self.m_c * self.cab_x**2 + self.m_fr * self.fr_x**2
            + sum(v[f"{ax}.m"] * x * x for ax, x, _ in axles)])
        out = [(self.m_c, J_c, moving(lambda q: self.cab_point(q, np.zeros(3)), self.cab_x, 0),
                lambda w: np.array([w[1], w[2], w[12] + w[R]])),
               (self.m_fr, I_fr,
                moving(lambda q: self.frame_point(q, [self.fr_x, 0, self.fr_z], flex=False),
                       self.fr_x, 0),
                lambda w: np.array([w[4], w[5], w[R]]))]
        for ax, x, iz in axles:
            out.append((v[f"{ax}.m"], np.array([v[f"{ax}.J_xx"], 0, 0]),
                        moving(lambda q, iz=iz: self.axle_point(q, iz, 0.0), x, 0),
                        lambda w, iz=iz: np.array([w[iz + 1], 0, w[R]])))
        return out

    def kinetic(self, w):
        T = 0.5 * (self.v["frame.m_bend"] * w[13] ** 2 + self.v["frame.J_tors"] * w[14] ** 2)
        for m, inertia, vel, rate in self._bodies:
            vc, om = vel(w), rate(w)
            T += 0.5 * m * vc @ vc + 0.5 * om @ (inertia * om)
        return T

    # ---- the system -------------------------------------------------------------------
    def matrices(self):
        """M (17, 17), K (15, 15), C (15, 15)."""
        self._bodies = self.bodies()
        return hessian(self.kinetic, NW), hessian(self.potential, NQ), \
            hessian(self.dissipation, NQ)

    def state_space(self):
        """A (32, 32) of [q, w] without the heading, and B (32, 13) of the road and the corner
        forces."""
        v, U = self.v, self.speed
        M, K, C = self.matrices()
        D = np.zeros((NW, NW))
        D[:NQ, :NQ] = C
        Cf, Cr, a, b = v["handling.C_f"], v["handling.C_r"], self.a, self.b
        # F_yf = C_f (delta - (vy + a r)/U), F_yr = -C_r (vy - b r)/U on v_y and r
        D[VY, VY], D[VY, R] = (Cf + Cr) / U, (a * Cf - b * Cr) / U
        D[R, VY], D[R, R] = (a * Cf - b * Cr) / U, (a * a * Cf + b * b * Cr) / U
        # every body's lateral acceleration has the centripetal U r: generalised force
        # sum m U r d(v_lat)/dw
        for m, _, vel, _ in self._bodies:
            D[:, R] += m * U * np.array([vel(e)[1] for e in np.eye(NW)])
        Mi = np.linalg.inv(M)
        A = np.zeros((NQ + NW, NQ + NW))
        A[:NQ, NQ:2 * NQ] = np.eye(NQ)
        A[NQ:, :NQ] = -Mi[:, :NQ] @ K
        A[NQ:, NQ:] = -Mi @ D
        Bw = np.zeros((NW, 13))
        for ax, iz, posts in (("axle_front", 6, (0, 1)), ("axle_rear", 8, (2, 3))):
            kt, ct, tr = v[f"{ax}.k_t"], v[f"{ax}.c_t"], v[f"{ax}.track"]
            for side, post in zip((1, -1), posts, strict=True):
                Bw[iz, post] += kt
                Bw[iz + 1, post] += kt * side * tr / 2
                Bw[iz, 4 + post] += ct
                Bw[iz + 1, 4 + post] += ct * side * tr / 2
        Bw[VY, 8], Bw[R, 8] = Cf / v["handling.steering_ratio"], a * Cf / v[
            "handling.steering_ratio"]
        for i in range(4):   # corner force F_i (+ up on the cab) on the stroke's gradient
            Bw[:NQ, 9 + i] = jacobian(lambda q, i=i: np.subtract(*self.mount(q, i)), NQ)[2]
        B = np.zeros((NQ + NW, 13))
        B[NQ:] = Mi @ Bw
        return A, B
