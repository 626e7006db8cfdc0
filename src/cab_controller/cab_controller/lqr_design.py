"""LQR design on the 3-DOF cab model (thesis sections 2.4, 2.6.3, 4.3.5) and the pseudo-integrator.

State x = (z, th_x, th_y, z', th_x', th_y') in the thesis frame (see geometry.py; th_x = -REP
roll, th_y = -REP pitch), input u = the four actuator forces (fl, fr, rl, rr), N, + up.

The model is built from the kinematics of eq 2.21 instead of copying the printed matrices, so it
is consistent by construction: M q'' = -T' K T q - T' C T q' + T' u, with T of eq 2.21, K and C
the corner stiffnesses and dampers. This corrects three misprints of eqs 2.28, 2.29, 2.71 and
Table 2.2: the roll row of B uses w_l/w_r where eq 2.21 has w_f (front corners) and w_r (rear);
row 6 of eq 2.28 has the heave-damping term -2c(l_f^2 - l_r^2) where T'CT gives -2c(l_f - l_r)
(the stiffness term beside it is right); Table 2.2 swaps the labels of J_x (roll) and J_y (pitch).
It also allows different front and rear stiffnesses (k_f, k_r) where the thesis has one k, and
the optional cab stabiliser `cab.k_arb` (a roll spring). As in eq 2.70 the design model has no
dampers (active hardware) and the chassis is taken as ground.
"""

import numpy as np

from .geometry import CabGeometry

# Eqs 4.1-4.2: R0 = 1e-4 I (1/N^2), Q0 = diag(2, 1, 1, 2, 1, 1) 1e4 (on z m, th_x rad, th_y rad and
# their rates).
R0 = 1e-4 * np.eye(4)
Q0 = 1e4 * np.diag([2.0, 1.0, 1.0, 2.0, 1.0, 1.0])

# Eq 4.3 pseudo-integrator I(s) = s / (s^2 + 2 zeta omega s + omega^2). The thesis gives
# "omega = 0.1 Hz = 0.12 rad/s", which disagree (0.1 Hz = 0.628 rad/s); we take 0.1 Hz.
INTEGRATOR_OMEGA = 2 * np.pi * 0.1  # rad/s
INTEGRATOR_ZETA = 0.3


def cab_model(geom: CabGeometry, damped: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(A 6x6, B 6x4) of the cab on ground, eqs 2.26, 2.27, 2.28, 2.29, 2.30, 2.31 restricted to
    the actuator inputs (eq 2.71). `damped=False` is the LQR design model of eq 2.70 (c = 0)."""
    T = geom.kinematics()
    K = T.T @ np.diag(geom.corner_stiffness) @ T
    K[1, 1] += geom.k_arb  # optional cab stabiliser, a roll spring against the chassis (ground)
    C = T.T @ np.diag([geom.c_f, geom.c_f, geom.c_r, geom.c_r]) @ T if damped else np.zeros((3, 3))
    Minv = np.linalg.inv(geom.mass_matrix)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ K, -Minv @ C]])
    B = np.vstack([np.zeros((3, 4)), Minv @ T.T])
    return A, B


def lqr_gain(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """G = R^-1 B' S (eq 2.67) with S the stabilising solution of the Riccati equation 2.68."""
    import scipy.linalg  # here: scipy's import (~0.3 s) only where an LQR is designed

    S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    G = np.linalg.solve(R, B.T @ S)
    return G, S


class PseudoIntegrator:
    """Eq 4.3 for several channels at once, discretised with the bilinear (Tustin) transform.

    Tustin maps the integrator-like band (well above omega) to the trapezoidal rule, so the
    position it returns is the trapezoidal integral of the velocity, with the drift and the
    static offset washed out below omega.
    """

    def __init__(self, n: int, dt: float, omega: float = INTEGRATOR_OMEGA,
                 zeta: float = INTEGRATOR_ZETA):
        if not (dt > 0 and omega > 0 and zeta > 0):
            raise ValueError(f"pseudo-integrator needs dt, omega, zeta > 0: {dt}, {omega}, {zeta}")
        # Controllable canonical form of eq 4.3, then the bilinear transform:
        # Ad = (I - A h/2)^-1 (I + A h/2), Bd = (I - A h/2)^-1 B h, y = C x + D u with
        # C -> C (I - A h/2)^-1, D -> C (I - A h/2)^-1 B h/2 (as scipy.signal.cont2discrete).
        a = np.array([[-2 * zeta * omega, -(omega**2)], [1.0, 0.0]])
        b, c = np.array([1.0, 0.0]), np.array([1.0, 0.0])
        inv = np.linalg.inv(np.eye(2) - a * dt / 2)
        self._a = inv @ (np.eye(2) + a * dt / 2)
        self._b = inv @ b * dt
        self._c = c @ inv
        self._d = float(c @ inv @ b * dt / 2)
        self._x = np.zeros((2, n))

    def reset(self) -> None:
        self._x[:] = 0.0

    def step(self, v) -> np.ndarray:
        """Feed one sample of each channel's velocity (m/s); returns the positions (m)."""
        v = np.asarray(v, dtype=float)
        y = self._c @ self._x + self._d * v
        self._x = self._a @ self._x + np.outer(self._b, v)
        return y
