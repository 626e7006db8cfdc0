"""Gains scheduled on the road roughness the controller estimates from its own sensors.

Estimator: the road's roughness shows in the chassis motion at the cab mounts, which the lower
mount velocities measure (they do not depend on the road topics). rho is the r.m.s. of the four
lower velocities, exponentially weighted over rho_tau:

    m_k = b m_(k-1) + (1 - b) mean(v_lower^2),  b = exp(-dt / rho_tau),  rho = sqrt(m_k / (1 - b^k))

(the division removes the start-up bias of the average, so rho is the r.m.s. of the samples so
far during the first rho_tau). For a stationary random road rho is proportional to
sqrt(Gd(n0)) at a given speed (a linear path from the road to the mounts).

Schedule: two instances of the same law, one with the smooth-road gains (its own names), one
with the rough-road gains (`rough_<name>`), both fed every step; the command is
F = (1 - lam) F_smooth + lam F_rough with lam = smoothstep((rho - rho_lo) / (rho_hi - rho_lo)).
For a law linear in its gains (skyhook, hybrid) this is the gain interpolation itself; a blend
of two semi-active commands (each dissipative, within the valve's range) is one too.
"""

import math

import numpy as np

from cabrig_common.names import DT

from .laws import Law, _velocities
from .layers import Layer, smoothstep


class RoughnessEstimator:
    """rho (m/s) of the module docstring, one update per control step."""

    def __init__(self, tau: float, dt: float = DT):
        if not tau > 0:
            raise ValueError(f"rho_tau must be > 0, got {tau!r}")
        self.b = math.exp(-dt / tau)
        self.reset()

    def reset(self) -> None:
        self._m, self._bk = 0.0, 1.0

    def step(self, lower_v) -> float:
        self._m = self.b * self._m + (1.0 - self.b) * float(np.mean(np.square(lower_v)))
        self._bk *= self.b
        return math.sqrt(self._m / (1.0 - self._bk))


class AdaptiveLayer(Layer):
    layer = "adaptive"

    def __init__(self, smooth: Law, rough: Law, gains: dict, dt: float = DT):
        if type(smooth) is not type(rough):
            raise ValueError("the adaptive layer schedules two instances of one law")
        self.rough, self.dt = rough, dt
        self.estimator = None
        self.rho, self.lam = 0.0, 0.0
        super().__init__(smooth, gains)

    @property
    def parts(self):
        return (("", self.inner), ("rough_", self.rough))

    def _check_own(self, own: dict) -> None:
        if own["rho_hi"] <= own["rho_lo"]:
            raise ValueError(f"rho_hi ({own['rho_hi']}) must exceed rho_lo ({own['rho_lo']})")

    def _configure(self, own: dict) -> None:
        if self.estimator is None or own["rho_tau"] != getattr(self, "_tau", None):
            self.estimator, self._tau = RoughnessEstimator(own["rho_tau"], self.dt), own["rho_tau"]

    def reset(self) -> None:
        super().reset()
        self.estimator.reset()

    def control(self, upper_v, lower_v, stroke) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        self.rho = self.estimator.step(lo)
        g = self._own
        self.lam = float(smoothstep((self.rho - g["rho_lo"]) / (g["rho_hi"] - g["rho_lo"])))
        f_s, f_r = self.inner.control(u, lo, stroke), self.rough.control(u, lo, stroke)
        return (1.0 - self.lam) * f_s + self.lam * f_r
