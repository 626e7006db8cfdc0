"""Small-motion kinematics of the truck's bodies: linear maps from the generalised velocities to
point velocities and body rates (docs/cab_plant.md, "Degrees of freedom").

Coordinates q (REP-103, from static equilibrium), index:
  0 z_c, 1 phi_c, 2 theta_c  cab heave at its CoG, roll and pitch about its CoG (absolute)
  3 z_s, 4 phi_s, 5 theta_s  sprung frame: heave at the sprung CoG, roll about the roll axis
                             (h_s below the CoG), pitch about the pitch centre (h_pitch above
                             ground under the sprung CoG: the frame point with no fore-aft
                             motion)
  6 z_f, 7 phi_f             front axle heave and roll
  8 z_r, 9 phi_r             rear axle heave and roll
  10 x_c, 11 y_c, 12 psi_c   cab CoG longitudinal and lateral displacement and yaw, relative to
                             the frame (on the front bushings and rear lateral links)
  13 q_b                     frame first vertical bending, m at the frame's front end
  14 q_t                     frame first torsion, rad of twist at the frame's front end
Generalised velocities w = [dq/dt (15), v_y, r]: the lateral velocity of the roll axis under
the sprung CoG and the yaw rate (single-track model). The vehicle's own lateral position and
heading are not coordinates (relative motions do not depend on them).

A map is a (3, NW) matrix: point velocity [x, y, z] (heading frame) = map @ w; the same map on
the q columns gives the point's displacement. A point's acceleration is map @ dw/dt plus the
centripetal v r of the forward speed on y: the second derivative of its position, levers
included, for every body (tested against a reference integrator).
"""

import numpy as np

Z_C, PHI_C, TH_C, Z_S, PHI_S, TH_S, Z_F, PHI_F, Z_R, PHI_R, X_C, Y_C, PSI_C, Q_B, Q_T = range(15)
NQ = 15
VY, R = NQ, NQ + 1
NW = NQ + 2
_BETA, _SIGMA = 4.730041, 0.982502  # first free-free bending mode of a uniform beam


def e(i: int) -> np.ndarray:
    """Unit row over w."""
    v = np.zeros(NW)
    v[i] = 1.0
    return v


def bending_shape(xi):
    """First free-free bending mode of a uniform beam at xi = 0 (front end) ... 1 (rear end),
    normalised to 1 at the ends (vehicle_params sec 2, after Rideout 2012), and d/dxi."""
    b = _BETA
    xi = np.asarray(xi, dtype=float)
    phi = (np.cosh(b * xi) + np.cos(b * xi) - _SIGMA * (np.sinh(b * xi) + np.sin(b * xi))) / 2
    dphi = b * (np.sinh(b * xi) - np.sin(b * xi) - _SIGMA * (np.cosh(b * xi) + np.cos(b * xi)))
    return phi, dphi / 2


def torsion_shape(xi):
    """First free-free torsion mode of a uniform shaft: cos(pi xi), 1 at the front end."""
    return np.cos(np.pi * np.asarray(xi, dtype=float))


class Kinematics:
    """Point and body maps of one parameter set (cab_plant.params.TruckParams)."""

    def __init__(self, p):
        self.p = p
        self.h_ra = p.h_cg - p.h_s   # m, roll axis above ground
        self.cab_z = p.cab["z_mount"] + p.cab["h_c"]   # m, cab CoG above ground

    # ------------------------------------------------------------------ frame
    def _xi(self, X: float) -> float:
        p = self.p
        return (p.a + p.frame["front"] - X) / p.frame["length"]

    def frame_roll(self, X: float, flex: bool = True) -> np.ndarray:
        """Row over w: the frame's local roll at X (m ahead of the sprung CoG)."""
        r = e(PHI_S)
        if flex:
            r[Q_T] = torsion_shape(self._xi(X))
        return r

    def frame_pitch(self, X: float, flex: bool = True) -> np.ndarray:
        """Row over w: the frame's local pitch (nose down +) at X: theta_s - dw_b/dX."""
        t = e(TH_S)
        if flex:
            _, dphi = bending_shape(self._xi(X))
            t[Q_B] = dphi / self.p.frame["length"]   # dxi/dX = -1/L
        return t

    def frame_point(self, X: float, Y: float, Z: float, flex: bool = True) -> np.ndarray:
        """(3, NW) map of the frame point at X (ahead of the sprung CoG), Y, Z (above ground):
        heave + roll about the roll axis + pitch about the pitch centre (+ the frame's bending
        and torsion modes), and the single-track lateral motion."""
        p = self.p
        roll, pitch = self.frame_roll(X, flex), self.frame_pitch(X, flex)
        V = np.zeros((3, NW))
        V[2] = e(Z_S) + Y * roll - X * e(TH_S)
        if flex:
            V[2, Q_B] = bending_shape(self._xi(X))[0]
        V[1] = -(Z - self.h_ra) * roll + e(VY) + X * e(R)
        V[0] = (Z - p.h_pitch) * pitch - Y * e(R)
        return V

    # ------------------------------------------------------------------ cab
    def cab_point(self, pc) -> np.ndarray:
        """(3, NW) map of the cab point at pc = (x, y, z) from the cab CoG: the frame point at
        the cab CoG, the cab's displacement relative to it, and the cab's rotation (absolute
        roll and pitch, yaw relative to the frame) about its CoG."""
        px, py, pz = pc
        V = self.frame_point(self.p.x_c, 0.0, self.cab_z).copy()
        V[2] = e(Z_C) + py * e(PHI_C) - px * e(TH_C)
        V[1] += e(Y_C) + px * (e(PSI_C) + e(R)) - pz * e(PHI_C)
        V[0] += e(X_C) - py * (e(PSI_C) + e(R)) + pz * e(TH_C)
        return V

    def mount(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(3, NW) maps of cab corner i (fl fr rl rr): its upper (cab) and lower (frame)
        mount point, which coincide at rest on the mount plane."""
        p = self.p
        x, y = p.corner_xy[i]
        upper = self.cab_point((x, y, -p.cab["h_c"]))
        lower = self.frame_point(p.x_c + x, y, p.cab["z_mount"])
        return upper, lower

    # ------------------------------------------------------------------ axles
    @staticmethod
    def axle_point(X: float, Y: float, iz: int, dz: float = 0.0) -> np.ndarray:
        """(3, NW) map of a point of the axle (heave index iz, roll iz + 1) at X, Y, dz above
        its centre; it moves laterally with the roll axis and the yaw."""
        V = np.zeros((3, NW))
        V[2] = e(iz) + Y * e(iz + 1)
        V[1] = e(VY) + X * e(R) - dz * e(iz + 1)
        V[0] = -Y * e(R)
        return V

    # ------------------------------------------------------------------ bodies
    def bodies(self):
        """(mass, inertia (3,) about the body's CoG, CoG map (3, NW), rate map (3, NW)) of the
        rigid bodies: cab, frame (the sprung mass without the cab; its bending and torsion are
        modal coordinates of their own), front and rear axle."""
        p, c = self.p, self.p.cab
        fr = p.frame_body
        cab_rates = np.array([e(PHI_C), e(TH_C), e(PSI_C) + e(R)])
        frame_rates = np.array([e(PHI_S), e(TH_S), e(R)])
        out = [(c["m_c"], np.array([c["J_xx"], c["J_yy"], c["J_zz"]]), self.cab_point((0, 0, 0)),
                cab_rates),
               (fr["m"], fr["I"], self.frame_point(fr["x"], 0.0, p.h_cg + fr["z"], flex=False),
                frame_rates)]
        for ax, iz in ((p.front, Z_F), (p.rear, Z_R)):
            out.append((ax.m, np.array([ax.J_xx, 0.0, 0.0]), self.axle_point(ax.x, 0.0, iz),
                        np.array([e(iz + 1), np.zeros(NW), e(R)])))
        return out
