"""Design of the LQG laws (cab_controller.lqg): the cab on its suspensions with the chassis
motion at the mounts, an LQR on it, and the steady-state Kalman filter for the noisy sensors.

The thesis's LQR (eqs 2.66, 2.67, 2.68, 2.69, 2.70, 2.71) takes the chassis as ground and its
state from a pseudo-integrator; its sec 7 proposes a model with the chassis motion. Here, in the
thesis's modal coordinates (geometry.py, P and T of eqs 2.21, 2.34, 2.35, 2.36, 2.37, 2.38,
2.39), the state is

    x = (q_s, w, w_c): q_s = P stroke (relative heave, roll, pitch), w = P v_upper (the cab's
        modal velocities), w_c = P v_lower (the chassis's at the mounts), 9 states,

    q_s' = w - w_c
    M w' = -K q_s - C0 (w - w_c) + T' u          (eqs 2.26, 2.27, 2.28, 2.29, 2.30, 2.31,
                                                  the chassis moving)
    w_c' = -a w_c + noise                         (first-order Gauss-Markov, a = 2 pi chassis_hz)

K = T' diag(k) T (+ the stabiliser in roll), C0 = T' diag(c0) T the damping that is there
whatever the command (residual, and the actuator's own), u the four corner forces. The LQR
weights the corner accelerations a = T w', velocities T w, strokes T q_s and forces u,

    J = int q_acc |a / 1 m/s^2|^2 + q_vel |T w / 0.1 m/s|^2 + q_stroke |T q_s / 40 mm|^2
            + r_force |u / 1 kN|^2 dt,

a cost with a cross term (a depends on u), solved with scipy's continuous Riccati solver. The
measurements are the three modal triples of the sensors (y = x + v, noise covariances
sigma^2 P P'); the filter is the discrete steady-state Kalman filter at the control period.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .geometry import CabGeometry

A_REF, V_REF, S_REF, F_REF = 1.0, 0.1, 0.04, 1000.0  # m/s^2, m/s, m, N: the cost's scales


def modal_stiffness(geom: CabGeometry) -> np.ndarray:
    """K (3x3) = T' diag(k) T plus the cab stabiliser on roll (the stiffness of eqs 2.26, 2.27,
    2.28)."""
    T = geom.kinematics()
    K = T.T @ np.diag(geom.corner_stiffness) @ T
    K[1, 1] += geom.k_arb
    return K


@dataclass(frozen=True)
class DesignModel:
    A: np.ndarray   # (9, 9)
    B: np.ndarray   # (9, 4)
    Ca: np.ndarray  # (4, 9) corner accelerations = Ca x + Da u
    Da: np.ndarray  # (4, 4)


def design_model(geom: CabGeometry, c0, chassis_hz: float) -> DesignModel:
    """The 9-state model of the module docstring; c0 (4,) N s/m the command-free damping."""
    T, Minv = geom.kinematics(), np.linalg.inv(geom.mass_matrix)
    K, C0 = modal_stiffness(geom), T.T @ np.diag(np.asarray(c0, dtype=float)) @ T
    Z, eye = np.zeros((3, 3)), np.eye(3)
    a = 2 * np.pi * chassis_hz
    A = np.block([[Z, eye, -eye], [-Minv @ K, -Minv @ C0, Minv @ C0], [Z, Z, -a * eye]])
    B = np.vstack([np.zeros((3, 4)), Minv @ T.T, np.zeros((3, 4))])
    return DesignModel(A, B, T @ A[3:6], T @ B[3:6])


def lqr_gain(m: DesignModel, geom: CabGeometry, q_acc: float, q_vel: float, q_stroke: float,
             r_force: float) -> np.ndarray:
    """G (4x9) of u = -G x minimising J (module docstring)."""
    T = geom.kinematics()
    Z = np.zeros((4, 3))
    Cv, Cs = np.hstack([Z, T, Z]), np.hstack([T, Z, Z])
    Wa = q_acc / A_REF**2
    Q = Wa * m.Ca.T @ m.Ca + q_vel / V_REF**2 * Cv.T @ Cv + q_stroke / S_REF**2 * Cs.T @ Cs
    N = Wa * m.Ca.T @ m.Da
    R = r_force / F_REF**2 * np.eye(4) + Wa * m.Da.T @ m.Da
    S = scipy.linalg.solve_continuous_are(m.A, m.B, Q, R, s=N)
    return np.linalg.solve(R, m.B.T @ S + N.T)


def discretise(m: DesignModel, dt: float, w_cab: float, w_chassis: float):
    """(Ad, Bd, Qd): zero-order-hold input, process noise by Van Loan's method; w_cab drives the
    cab's modal accelerations, w_chassis the chassis velocity (intensities w^2, white)."""
    n = m.A.shape[0]
    Qc = np.diag([0.0] * 3 + [w_cab**2] * 3 + [w_chassis**2] * 3)
    E = scipy.linalg.expm(np.block([[m.A, m.B], [np.zeros((4, n + 4))]]) * dt)
    Ad, Bd = E[:n, :n], E[:n, n:]
    F = scipy.linalg.expm(np.block([[-m.A, Qc], [np.zeros((n, n)), m.A.T]]) * dt)
    Qd = F[n:, n:].T @ F[:n, n:]
    return Ad, Bd, (Qd + Qd.T) / 2


def measurement_noise(geom: CabGeometry, sigma_stroke: float, sigma_vel: float) -> np.ndarray:
    """R (9x9) of the modal measurements P stroke, P v_upper, P v_lower (independent corners)."""
    P = geom.modal_estimator()
    PP = P @ P.T
    return scipy.linalg.block_diag(sigma_stroke**2 * PP, sigma_vel**2 * PP, sigma_vel**2 * PP)


def kalman_gain(Ad, Qd, R) -> np.ndarray:
    """Steady-state gain L (x+ = x- + L (y - x-)) of the filter with C = I."""
    Pp = scipy.linalg.solve_discrete_are(Ad.T, np.eye(Ad.shape[0]), Qd, R)
    return Pp @ np.linalg.inv(Pp + R)
