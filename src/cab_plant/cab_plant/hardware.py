"""Cab damper / actuator hardware: parameters and state per (variant, corner); the laws are
cab_plant.kernel's (as are the end stops).

Every model splits its force into a linear part -c_nom * v_rel (exact in the discretised linear
model) and the rest, which is held over each (sub)step from the state at its start.
Sign: force + pushes the cab up; v_rel = upper - lower velocity (+ = extension).

Kinds (selectable per run and per axle of the cab, front/rear):
  passive            tabulated nonlinear curve (passive_damper.v_/f_front/rear); ignores commands
  passive_linear     linear c_f / c_r (the thesis benchmark damper); ignores commands
  semi_active        F = -c v_rel with c in [c_min, c_max] tracking the commanded force through
                     a first-order valve lag tau_valve; can only dissipate
  semi_active_ideal  the thesis's ideal semi-active damper: F = command if it dissipates, else 0
                     (c_min = 0, no c_max, no lag)
  active             F = actuator force (command limited to +-f_max, first-order lag at the
                     bandwidth) + c_parallel damping
  active_ideal       the thesis's ideal actuator: F = command (no limit, no lag, no damping)
passive, semi_active and active also have seal friction -f_friction tanh(v_rel / v_friction)
(the low-speed characteristic); the ideal kinds have none.
Fail-safe (stale or invalid commands, `failsafe=True`):
  passive, passive_linear  unchanged
  semi_active        valve de-energised: c -> c_failsafe_front/rear (firm), through the valve lag
  semi_active_ideal  fixed linear damping c_failsafe_front/rear
  active             the actuator tracks the passive-curve force of the current velocity
  active_ideal       the passive-curve force of the current velocity
"""

import numpy as np

from cab_plant import kernel
from cab_plant.params import TruckParams
from cabrig_common.damper_curve import extend_curve

KINDS = ("passive", "passive_linear", "semi_active", "semi_active_ideal", "active", "active_ideal")
# the seal friction of each kind (hardware key, or None for the passive damper's own per side)
_FRICTION = {"passive": None, "semi_active": "semi_active.f_friction",
             "active": "active.f_friction"}
# the hardware parameter columns of cab_plant.kernel, from the vehicle description ({s} = side)
_PARAM_KEYS = {
    kernel.C_MIN: "semi_active.c_min", kernel.C_MAX: "semi_active.c_max",
    kernel.TAU_VALVE: "semi_active.tau_valve", kernel.C_FS: "semi_active.c_failsafe_{s}",
    kernel.C_FS_IDEAL: "semi_active_ideal.c_failsafe_{s}", kernel.F_MAX: "active.f_max",
    kernel.C_PAR: "active.c_parallel",
}


def check_kind(kind: str, what: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"unknown {what} hardware {kind!r}; valid: {', '.join(KINDS)}")
    return kind


class Hardware:
    """The hardware of the four cab corners (fl, fr, rl, rr: `front` kind on the front ones,
    `rear` on the rear ones, each with its side's parameters) for N variants. Per-corner arrays
    are (N, 4); the laws themselves are cab_plant.kernel.hold / applied."""

    def __init__(self, params: list[TruckParams], front: str, rear: str | None = None):
        rear = front if rear is None else rear
        check_kind(front, "front")
        check_kind(rear, "rear")
        sides = ("front", "front", "rear", "rear")
        self.kinds = np.array([KINDS.index(k) for k in (front, front, rear, rear)])
        n = len(params)
        self.P = np.zeros((n, 4, kernel.NPAR))
        curves = []
        for i, p in enumerate(params):
            for c, side in enumerate(sides):
                row = self.P[i, c]
                row[kernel.C_LIN] = p.cab["c_r" if side == "rear" else "c_f"]
                for col, key in _PARAM_KEYS.items():
                    row[col] = p.hw[key.format(s=side)]
                row[kernel.TAU_ACT] = 1.0 / (2.0 * np.pi * p.hw["active.bandwidth"])
                row[kernel.V_FRIC] = p.friction[2]
                kind = (front, front, rear, rear)[c]
                if kind in _FRICTION:
                    key = _FRICTION[kind]
                    row[kernel.F_FRIC] = p.friction[c >= 2] if key is None else p.hw[key]
            curves.append([extend_curve(*p.damper_curves[c >= 2]) for c in range(4)])
        length = max(len(v) for row in curves for v, _ in row)
        self.TX, self.TF = np.zeros((2, n, 4, length))
        self.TN = np.zeros((n, 4), dtype=np.int64)
        for i, row in enumerate(curves):
            for c, (v, f) in enumerate(row):
                self.TX[i, c, :len(v)], self.TF[i, c, :len(v)], self.TN[i, c] = v, f, len(v)
        nominal = {"passive": kernel.C_LIN, "passive_linear": kernel.C_LIN,
                   "semi_active": kernel.C_LIN, "active": kernel.C_PAR}
        for c, kind in enumerate((front, front, rear, rear)):
            self.P[:, c, kernel.C_NOM] = (self.P[:, c, nominal[kind]] if kind in nominal
                                          else 0.0)
        self.S = np.zeros((n, 4, 3))
        self.reset()

    @property
    def c_nom(self) -> np.ndarray:
        """(N, 4) N s/m, the damping handled in the linear model."""
        return self.P[..., kernel.C_NOM]

    @property
    def c(self) -> np.ndarray:
        """(N, 4) N s/m, the semi-active valve's damping (a view)."""
        return self.S[..., kernel.ST_C]

    def reset(self) -> None:
        """Static state: valve at the passive linear equivalent, actuator force 0."""
        P = self.P
        self.S[..., kernel.ST_C] = np.clip(P[..., kernel.C_LIN], P[..., kernel.C_MIN],
                                           P[..., kernel.C_MAX])
        self.S[..., kernel.ST_F_ACT] = 0.0
        self.S[..., kernel.ST_F_CMD] = 0.0
        self.failsafe = False

    def _rows(self, *arrays) -> range:
        """The variant indices, once every array is (N, 4) (the kernels do not check bounds)."""
        for a in arrays:
            if np.shape(a) != self.S.shape[:2]:
                raise ValueError(f"need {self.S.shape[:2]} arrays (variants, corners), got "
                                 f"{np.shape(a)}")
        return range(self.S.shape[0])

    def passive_force(self, v: np.ndarray) -> np.ndarray:
        """(N, 4) N, the passive curve force at relative velocity v (N, 4)."""
        return np.array([[kernel.curve(float(v[i, c]), self.TX[i, c], self.TF[i, c], n)
                          for c, n in enumerate(self.TN[i])] for i in self._rows(v)])

    def hold(self, cmd: np.ndarray, v0: np.ndarray, failsafe: bool, h: float) -> np.ndarray:
        """Advance every corner by h under cmd (N, 4) at v0 (N, 4); the forces beyond
        -c_nom v_rel to hold over the step."""
        rows = self._rows(cmd, v0)
        self.failsafe = bool(failsafe)
        return np.array([[kernel.hold(self.kinds[c], self.P, self.S, self.TX, self.TF, self.TN,
                                      i, c, float(cmd[i, c]), float(v0[i, c]), self.failsafe, h)
                          for c in range(4)] for i in rows])

    def applied(self, v: np.ndarray) -> np.ndarray:
        """(N, 4) N, the force the hardware produces now at relative velocity v (N, 4)."""
        return np.array([[kernel.applied(self.kinds[c], self.P, self.TX, self.TF, self.TN, i,
                                         self.S, i, c, self.failsafe, float(v[i, c]))
                          for c in range(4)] for i in self._rows(v)])
