"""Semi-active laws beyond the thesis: SH-ADD and the hybrid skyhook-groundhook, per corner.

SH-ADD (Savaresi & Spelta 2007, "Mixed sky-hook and ADD: approaching the filtering limits of a
semi-active suspension", ASME J. Dyn. Syst. Meas. Control 129(4)): with the cab's corner
acceleration a, velocity v (absolute, + up) and the relative velocity v_rel,

    c = c_max  if a^2 - alpha^2 v^2 <= 0 and v v_rel > 0   (skyhook)
             or a^2 - alpha^2 v^2 > 0 and a v_rel > 0    (ADD)
    c = c_min  otherwise,

skyhook below the crossover frequency alpha, acceleration-driven damping (ADD) above it. The
acceleration comes from the velocity through a filtered differentiator s w / (s + w),
w = 2 pi acc_hz (the state topic carries velocities; Tustin at the control period).

Hybrid (Goncalves & Ahmadian 2003, "A hybrid control policy for semi-active vehicle
suspensions", Shock and Vibration 10(1)): F = mix F_sky + (1 - mix) F_gnd with the skyhook
force -c_sky v_upper where it dissipates (v_upper v_rel >= 0) and the groundhook force
+c_gnd v_lower (the reaction of -c_gnd v_lower on the chassis) where it dissipates
(v_lower v_rel <= 0), 0 elsewhere (the gating of eqs 2.76, 2.77, 2.78 for each part).

Both end in Valve.clip: what the valve can do, never putting power in.
"""

import numpy as np

from cabrig_common.names import DT

from .laws import Law, _velocities
from .semiactive import gate
from .valve import Valve


class FilteredDerivative:
    """d/dt of n channels through s w / (s + w), bilinear transform at dt."""

    def __init__(self, n: int, hz: float, dt: float = DT):
        w = 2 * np.pi * hz
        k = 2 / dt
        self._b, self._a = w * k / (k + w), (k - w) / (k + w)  # y = b (u - u1) + a y1
        self._u1, self._y1 = np.zeros(n), np.zeros(n)
        self._started = False

    def reset(self) -> None:
        self._u1[:], self._y1[:] = 0.0, 0.0
        self._started = False

    def step(self, u) -> np.ndarray:
        if not self._started:  # no step from 0 to the first sample
            self._u1[:], self._started = u, True
        y = self._b * (u - self._u1) + self._a * self._y1
        self._u1, self._y1 = np.array(u, dtype=float), y
        return y


class ShAddLaw(Law):
    family = "sh_add"
    semi_active = True

    def __init__(self, valve: Valve, dt: float = DT, **gains):
        self.valve, self.dt = valve, dt
        self.diff = None
        super().__init__(gains)

    def _configure(self, g: dict) -> None:
        if self.diff is None or g["acc_hz"] != self.gains.get("acc_hz"):
            self.diff = FilteredDerivative(4, g["acc_hz"], self.dt)

    def reset(self) -> None:
        self.diff.reset()

    def coefficient(self, a, v, v_rel) -> np.ndarray:
        """The SH-ADD damping coefficient per corner (module docstring), N s/m."""
        sky = a * a - self.gains["alpha"] ** 2 * v * v <= 0.0
        high = np.where(sky, v * v_rel > 0.0, a * v_rel > 0.0)
        return np.where(high, self.valve.c_max, self.valve.c_min)

    def command(self, upper_v, lower_v) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        return -self.coefficient(self.diff.step(u), u, u - lo) * (u - lo)


class HybridLaw(Law):
    family = "hybrid"
    semi_active = True

    def __init__(self, valve: Valve, **gains):
        self.valve = valve
        super().__init__(gains)

    def command(self, upper_v, lower_v) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        v_rel, g = u - lo, self.gains
        f = (g["mix"] * gate(-g["c_sky"] * u, v_rel)
             + (1.0 - g["mix"]) * gate(g["c_gnd"] * lo, v_rel))
        return self.valve.clip(f, v_rel)
