"""Roll layer: a roll-damping moment while the cab rolls fast (a lane change), from the cab's own
sensors, for any law (docs/controllers.md#the-layers).

The cab's roll rate p comes from the four upper mount velocities (the modal estimator P of
eqs 2.34-2.39, row th_x); p_f is p low-passed at roll_hz (first order, exact discretisation:
p_f <- p_f + (1 - e^(-2 pi roll_hz dt)) (p - p_f)), which keeps the road's faster roll motion
out of the trigger. With the roll skyhook moment M = -roll_c p (eq 2.60) spread over the corners
without warp (D of eq 2.45, column M_roll):

    w = smoothstep((|p_f| - roll_on) / roll_band)
    F = F_law + w M D_roll          [semi-active: then Valve.clip, the nearest dissipative force]

w is continuous in p_f, and p_f in time, so the moment fades in and out without a force jump;
while |p_f| <= roll_on the law acts alone (semi-active too: the clip of a clipped force is
itself).
"""

import math

import numpy as np

from cabrig_common.names import DT

from .geometry import CabGeometry
from .laws import Law, _velocities
from .layers import Layer, smoothstep
from .valve import Valve


class RollLayer(Layer):
    layer = "roll"

    def __init__(self, inner: Law, geom: CabGeometry, valve: Valve, gains: dict, dt: float = DT):
        self.valve, self.dt = valve, dt
        self._p_row = geom.modal_estimator()[1]        # th_x' from the upper velocities
        self._d_roll = geom.force_distribution()[:, 1]  # corner forces per N m of roll moment
        self.p_f, self.w = 0.0, 0.0
        super().__init__(inner, gains)

    def _configure(self, own: dict) -> None:
        self._a = 1.0 - math.exp(-2.0 * math.pi * own["roll_hz"] * self.dt)

    def reset(self) -> None:
        super().reset()
        self.p_f, self.w = 0.0, 0.0

    def control(self, upper_v, lower_v, stroke) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        f = self.inner.control(u, lo, stroke)
        g = self._own
        p = float(self._p_row @ u)
        self.p_f += self._a * (p - self.p_f)
        self.w = float(smoothstep((abs(self.p_f) - g["roll_on"]) / g["roll_band"]))
        f = f + self.w * (-g["roll_c"] * p) * self._d_roll
        return self.valve.clip(f, u - lo) if self.semi_active else f
