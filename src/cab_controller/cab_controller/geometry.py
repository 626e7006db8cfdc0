"""Cab geometry and the modal transforms of the thesis (Ekberg & Hansson 2015, sections 2.4-2.4.2).

Frames. The thesis has x rearward, y right, z up; its modal coordinates are the heave z, th_x and
th_y with the kinematics of eq 2.21, z_fl = z - w_f th_x + l_f th_y. In REP-103 terms (see
docs/architecture.md) th_x = -phi (REP roll, left side up +) and th_y = -theta (REP pitch, nose
down +); l_f, l_r, w_f, w_r are positive distances from the cab CoG. Everything here works in the
thesis coordinates, so its equations and gains apply unchanged; only per-corner values (velocities,
forces, + up) cross the ROS interface, and those are the same in both frames.

Corner order everywhere: fl, fr, rl, rr.
"""

from dataclasses import dataclass

import numpy as np

from cabrig_common.vehicle import load_vehicle

CAB_KEYS = ("m_c", "J_xx", "J_yy", "l_f", "l_r", "w_f", "w_r", "k_f", "k_r", "c_f", "c_r")


@dataclass(frozen=True)
class CabGeometry:
    """The rigid 3-DOF cab on four corner suspensions (vehicle YAML keys `cab.*`, SI units)."""

    m_c: float  # kg, cab mass on the cab suspension
    J_xx: float  # kg m^2, roll inertia about the CoG (Table 2.2 labels it J_y: swapped there)
    J_yy: float  # kg m^2, pitch inertia about the CoG (Table 2.2: J_x)
    l_f: float  # m, CoG to the front mounts along x
    l_r: float  # m, CoG to the rear mounts along x
    w_f: float  # m, half track of the front mounts
    w_r: float  # m, half track of the rear mounts
    k_f: float  # N/m, front corner spring (linearised)
    k_r: float  # N/m, rear corner spring (linearised)
    c_f: float  # N s/m, front passive damper, linear equivalent
    c_r: float  # N s/m, rear passive damper, linear equivalent
    k_arb: float = 0.0  # N m/rad, optional front cab stabiliser (roll spring), `cab.k_arb`

    def __post_init__(self):
        if not (np.isfinite(self.k_arb) and self.k_arb >= 0):
            raise ValueError(f"cab.k_arb must be a finite number >= 0, got {self.k_arb!r}")
        for key in CAB_KEYS:
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"cab.{key} must be a finite number > 0, got {value!r}")

    @classmethod
    def from_vehicle(cls, vehicle: dict | None = None) -> "CabGeometry":
        """From a flat vehicle dict (`load_vehicle()`, `declare_vehicle()`); None: packaged file."""
        vehicle = load_vehicle() if vehicle is None else vehicle
        missing = [f"cab.{k}" for k in CAB_KEYS if f"cab.{k}" not in vehicle]
        if missing:
            raise ValueError(f"vehicle description lacks {', '.join(missing)}")
        return cls(**{k: float(vehicle[f"cab.{k}"]) for k in CAB_KEYS},
                   k_arb=float(vehicle.get("cab.k_arb", 0.0)))

    @property
    def L(self) -> float:
        """m, wheelbase of the cab mounts, l_f + l_r."""
        return self.l_f + self.l_r

    @property
    def corner_stiffness(self) -> np.ndarray:
        """N/m per corner (fl, fr, rl, rr)."""
        return np.array([self.k_f, self.k_f, self.k_r, self.k_r])

    @property
    def mass_matrix(self) -> np.ndarray:
        """diag(m_c, J_xx, J_yy) of the modal coordinates (z, th_x, th_y)."""
        return np.diag([self.m_c, self.J_xx, self.J_yy])

    def kinematics(self) -> np.ndarray:
        """T (4x3) of eq 2.21: corner heights = T @ (z, th_x, th_y). Its transpose maps corner
        forces to the heave force and the roll and pitch moments (eqs 2.22, 2.23, 2.24, 2.40,
        2.41, 2.42)."""
        return np.array(
            [
                [1.0, -self.w_f, self.l_f],
                [1.0, self.w_f, self.l_f],
                [1.0, -self.w_r, -self.l_r],
                [1.0, self.w_r, -self.l_r],
            ]
        )

    def modal_estimator(self) -> np.ndarray:
        """P (3x4) of eqs 2.34, 2.35, 2.36, 2.37, 2.38, 2.39: (z, th_x, th_y) = P @ corner values
        (positions or velocities).

        P is a left inverse of T (P @ T = I): a rigid motion of the cab is recovered exactly. The
        fourth, non-rigid corner pattern it ignores is (1, -1, -c, c), c = l_r w_r / (l_f w_f).
        """
        L, lf, lr, wf, wr = self.L, self.l_f, self.l_r, self.w_f, self.w_r
        return np.array(
            [
                [lr / (2 * L), lr / (2 * L), lf / (2 * L), lf / (2 * L)],
                [-lr / (2 * wf * L), lr / (2 * wf * L), -lf / (2 * wr * L), lf / (2 * wr * L)],
                [1 / (2 * L), 1 / (2 * L), -1 / (2 * L), -1 / (2 * L)],
            ]
        )

    def distribution_matrix(self) -> np.ndarray:
        """The 4x4 matrix of eq 2.45: rows heave (2.40), roll (2.41), pitch (2.42), warp (2.44)."""
        wf, wr = self.w_f, self.w_r
        return np.vstack([self.kinematics().T, [wf, -wf, -wr, wr]])

    def force_distribution(self) -> np.ndarray:
        """D (4x3): corner forces = D @ (F_heave, M_roll, M_pitch), the unique zero-warp solution
        of eq 2.45 (N, N m in the thesis frame)."""
        return np.linalg.inv(self.distribution_matrix())[:, :3]
