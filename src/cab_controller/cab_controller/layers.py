"""Layers around a law: stroke management and valve-lag compensation (docs/controllers.md).

A layer is itself a Law: its gains are the wrapped law's (validated by it) plus its own
(presets.LAYER_GAINS), so nodes and tuners see one flat set of gains. Layers stack.
"""

import math

import numpy as np

from cabrig_common.names import DT

from .laws import Law, _velocities, check_stroke
from .presets import LAYER_GAINS
from .valve import Valve


def smoothstep(x) -> np.ndarray:
    """3 x^2 - 2 x^3 of x clipped to [0, 1]: 0 -> 1 with zero slope at both ends (C1)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


class Layer(Law):
    """Base of the layers: `parts` are (prefix, law) whose gains it shows as prefix + name."""

    layer = ""  # LAYER_GAINS key
    needs_stroke = False

    def __init__(self, inner: Law, gains: dict):
        self.inner = inner
        self.family, self.semi_active = inner.family, inner.semi_active
        self._own: dict[str, float] = {}
        missing = [n for n in LAYER_GAINS[self.layer] if n not in gains]
        if missing:
            raise ValueError(f"{self.layer} layer lacks the gains {', '.join(missing)}")
        self.set_gains(**gains)

    @property
    def parts(self) -> tuple[tuple[str, Law], ...]:
        return (("", self.inner),)

    @property
    def uses_stroke(self) -> bool:
        return self.needs_stroke or any(law.uses_stroke for _, law in self.parts)

    @property
    def gain_specs(self) -> dict:
        out = {p + n: s for p, law in self.parts for n, s in law.gain_specs.items()}
        return {**out, **LAYER_GAINS[self.layer]}

    @property
    def gain_names(self) -> tuple[str, ...]:
        return tuple(self.gain_specs)

    @property
    def gains(self) -> dict:
        out = {p + n: v for p, law in self.parts for n, v in law.gains.items()}
        return {**out, **self._own}

    def _route(self, name: str) -> tuple[Law | None, str]:
        """The part that takes gain `name` (None: the layer's own) and its name there."""
        if name in LAYER_GAINS[self.layer]:
            return None, name
        for prefix, law in sorted(self.parts, key=lambda p: -len(p[0])):
            if name.startswith(prefix):
                return law, name[len(prefix):]
        return None, name

    def check_gain(self, name: str, value) -> str | None:
        law, inner_name = self._route(name)
        return Law.check_gain(self, name, value) if law is None else law.check_gain(
            inner_name, value)

    def set_gains(self, **gains) -> None:
        problems = [e for n, v in gains.items() if (e := self.check_gain(n, v))]
        if problems:
            raise ValueError("; ".join(problems))
        own = {**self._own, **{n: float(v) for n, v in gains.items()
                               if self._route(n)[0] is None}}
        if len(own) == len(LAYER_GAINS[self.layer]):
            self._check_own(own)
        for _, law in self.parts:
            sub = {k: v for n, v in gains.items() for p, k in [self._route(n)] if p is law}
            if sub:
                law.set_gains(**sub)
        self._own = own
        self._configure(own)

    def _check_own(self, own: dict) -> None:
        """Raise ValueError when the layer's gains do not fit together."""

    def reset(self) -> None:
        for _, law in self.parts:
            law.reset()

    def command(self, upper_v, lower_v) -> np.ndarray:
        if self.uses_stroke:
            raise ValueError("this law needs the strokes: call control(upper_v, lower_v, stroke)")
        return self.control(upper_v, lower_v, None)


class StrokeLayer(Layer):
    """Keeps the cab off its end stops with the corner strokes s (the height sensors):

        w = smoothstep((|s| - s_on) / (s_full - s_on))
        F = (1 - w) F_law - w c_firm v_rel - [active] sign(s) k_barrier max(|s| - s_on, 0)^2

    continuous in s (no force jump; C1 at s_on), the law alone while |s| <= s_on. Semi-active:
    a blend of two dissipative forces dissipates, and k_barrier must be 0."""

    layer = "stroke"
    needs_stroke = True

    def _check_own(self, own: dict) -> None:
        if own["s_full"] <= own["s_on"]:
            raise ValueError(f"s_full ({own['s_full']}) must exceed s_on ({own['s_on']})")
        if self.semi_active and own["k_barrier"] != 0.0:
            raise ValueError("a semi-active law's stroke layer has no potential barrier: "
                             "k_barrier must be 0")

    def control(self, upper_v, lower_v, stroke) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        s, g = check_stroke(stroke), self._own
        f = self.inner.control(u, lo, s)
        excess = np.maximum(np.abs(s) - g["s_on"], 0.0)
        w = smoothstep(excess / (g["s_full"] - g["s_on"]))
        f = (1.0 - w) * f - w * g["c_firm"] * (u - lo)
        if not self.semi_active:
            f = f - np.sign(s) * g["k_barrier"] * excess**2
        return f


class ValveLagLayer(Layer):
    """Valve-lag compensation of a semi-active law: the valve's c follows its command through
    the first-order lag tau (as the plant's hardware `semi_active`), so over one step of dt the
    mean coefficient is c_cmd + (c_hat - c_cmd) m, m = tau/dt (1 - e^(-dt/tau)). The layer keeps
    the model's c_hat, asks for the c_cmd whose step mean is the law's wanted coefficient
    (clipped to the valve's range) and predicts the c the valve reaches by the next step."""

    layer = "valve_lag"

    def __init__(self, inner: Law, valve: Valve, c_start, gains: dict, dt: float = DT):
        if not inner.semi_active:
            raise ValueError("valve-lag compensation is for semi-active laws")
        self.valve, self.dt = valve, dt
        self._c_start = np.clip(np.asarray(c_start, dtype=float), valve.c_min, valve.c_max)
        self.c_hat = self._c_start.copy()
        super().__init__(inner, gains)

    def _configure(self, own: dict) -> None:
        e = math.exp(-self.dt / own["tau_valve"])
        self._e, self._m = e, own["tau_valve"] / self.dt * (1.0 - e)

    def reset(self) -> None:
        super().reset()
        self.c_hat = self._c_start.copy()

    def lead(self, c_want) -> np.ndarray:
        """The command for c_want (one step), and the valve's predicted c updated."""
        v = self.valve
        c = np.clip((c_want - self._m * self.c_hat) / (1.0 - self._m), v.c_min, v.c_max)
        self.c_hat = c + (self.c_hat - c) * self._e
        return c

    def control(self, upper_v, lower_v, stroke) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        f = self.inner.control(u, lo, stroke)
        return -self.lead(self.valve.coefficient(f, u - lo)) * (u - lo)
