"""What the realistic semi-active valve can do (cab_plant.hardware `semi_active`): a damping
coefficient c in [c_min, c_max], reached through a first-order lag tau_valve.

The plant turns a force command F into the coefficient c = -F / v_rel (its eq. of hardware.py)
clipped to the valve's range, so a semi-active law's command is best given as -c v_rel with c
in range: `clip` does that, and its result never puts power in (F v_rel <= 0).
"""

from dataclasses import dataclass

import numpy as np

V_EPS = 1e-4  # m/s, below this |v_rel| the coefficient of a force is taken as c_min


@dataclass(frozen=True)
class Valve:
    c_min: float  # N s/m, open valve
    c_max: float  # N s/m, closed valve
    tau: float    # s, first-order valve time constant

    def __post_init__(self):
        if not (0 <= self.c_min < self.c_max and np.isfinite(self.c_max) and self.tau > 0):
            raise ValueError(f"valve needs 0 <= c_min < c_max (finite), tau > 0: {self}")

    @classmethod
    def from_vehicle(cls, vehicle: dict) -> "Valve":
        keys = [f"hardware.semi_active.{k}" for k in ("c_min", "c_max", "tau_valve")]
        missing = [k for k in keys if k not in vehicle]
        if missing:
            raise ValueError(f"vehicle description lacks {', '.join(missing)}")
        return cls(*(float(vehicle[k]) for k in keys))

    def coefficient(self, f, v_rel) -> np.ndarray:
        """The valve coefficient that best realises the forces f at v_rel: -f / v_rel clipped to
        [c_min, c_max] (c_min where f would put power in or |v_rel| < V_EPS)."""
        f, v = np.asarray(f, dtype=float), np.asarray(v_rel, dtype=float)
        c = np.where(np.abs(v) >= V_EPS, -f * v / np.maximum(v * v, V_EPS**2), self.c_min)
        return np.clip(c, self.c_min, self.c_max)

    def clip(self, f, v_rel) -> np.ndarray:
        """The forces -c v_rel the valve can produce nearest to f (dissipative, N)."""
        return -self.coefficient(f, v_rel) * np.asarray(v_rel, dtype=float)
