"""LQG: the LQR of lqg_design on the Kalman filter's estimate, active or clipped-optimal
semi-active.

Each step: the filter's update with the measurements (which are `latency_steps` old), the
prediction of the state to now with the model and the commands given since (a Smith-predictor
for the sensor delay), u = -G x plus the seal friction's compensation f_fric tanh(v_rel /
v_fric) on the estimated relative velocity (the friction model of cab_plant.hardware;
semi-active: the valve is asked for that much less), then the hardware's limits: active,
|u| <= f_limit; semi-active, the clipped-optimal force (Valve.clip: the valve's c_min..c_max,
never putting power in). The filter is told the force commanded after that clip.
"""

from collections import deque

import numpy as np

from cabrig_common.names import DT

from . import lqg_design
from .geometry import CabGeometry
from .laws import Law, _velocities, check_stroke
from .valve import Valve


class LqgLaw(Law):
    family = "lqg"
    uses_stroke = True

    def __init__(self, geom: CabGeometry, semi_active: bool, c0, valve: Valve | None = None,
                 dt: float = DT, **gains):
        if semi_active and valve is None:
            raise ValueError("the semi-active LQG needs the valve's range")
        self.geom, self.semi_active, self.valve, self.dt = geom, bool(semi_active), valve, dt
        self.c0 = np.asarray(c0, dtype=float)
        self._P, self._T = geom.modal_estimator(), geom.kinematics()
        self._x = np.zeros(9)
        self._u = deque()
        self.x_now = np.zeros(9)  # the last estimate of the present state
        super().__init__(gains)

    @property
    def gain_names(self) -> tuple[str, ...]:
        return tuple(n for n in super().gain_names if n != "f_limit" or not self.semi_active)

    def check_gain(self, name: str, value) -> str | None:
        err = super().check_gain(name, value)
        if err is None and name == "latency_steps" and value != int(value):
            err = f"latency_steps must be a whole number, got {value!r}"
        return err

    def _configure(self, g: dict) -> None:
        try:
            m = lqg_design.design_model(self.geom, self.c0, g["chassis_hz"])
            self.G = lqg_design.lqr_gain(m, self.geom, g["q_acc"], g["q_vel"], g["q_stroke"],
                                         g["r_force"])
            self.Ad, self.Bd, Qd = lqg_design.discretise(m, self.dt, g["w_cab"], g["w_chassis"])
            R = lqg_design.measurement_noise(self.geom, g["sigma_stroke"], g["sigma_vel"])
            self.L = lqg_design.kalman_gain(self.Ad, Qd, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"no LQG design for these gains: {exc}") from exc
        self.delay = int(g["latency_steps"])
        self.f_limit = g.get("f_limit", np.inf)
        self.reset()

    def reset(self) -> None:
        self._x[:] = 0.0  # static equilibrium
        self._u = deque([np.zeros(4)] * self.delay, maxlen=max(self.delay, 1))

    def estimate(self, upper_v, lower_v, stroke) -> np.ndarray:
        """The filter's update with one measurement, predicted over the delay: x now (9,)."""
        P = self._P
        y = np.concatenate([P @ stroke, P @ upper_v, P @ lower_v])
        self._xu = self._x + self.L @ (y - self._x)
        x = self._xu
        for u in self._u if self.delay else ():
            x = self.Ad @ x + self.Bd @ u
        return x

    def control(self, upper_v, lower_v, stroke) -> np.ndarray:
        u_v, lo_v = _velocities(upper_v, lower_v)
        x = self.x_now = self.estimate(u_v, lo_v, check_stroke(stroke))
        # seal friction -f_fric tanh(v_rel / v_fric) on the estimated v_rel, compensated
        v_rel = self._T @ (x[3:6] - x[6:9])
        f = -self.G @ x + self.gains["f_fric"] * np.tanh(v_rel / self.gains["v_fric"])
        if self.semi_active:
            f = self.valve.clip(f, u_v - lo_v)
        else:
            f = np.clip(f, -self.f_limit, self.f_limit)
        # the filter's own prediction to the next measurement's time (one step after this one's)
        oldest = self._u[0] if self.delay else f
        self._x = self.Ad @ self._xu + self.Bd @ oldest
        if self.delay:
            self._u.append(f)
        return f

    def command(self, upper_v, lower_v) -> np.ndarray:
        raise ValueError("the LQG law needs the strokes: call control(upper_v, lower_v, stroke)")
