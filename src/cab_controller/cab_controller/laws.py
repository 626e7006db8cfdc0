"""The control laws: corner velocities in, corner forces out (thesis sections 2.6-2.8, 4.3).

Every law has `command(upper_v, lower_v) -> forces`: the vertical velocities (m/s, + up) of the
upper (cab side) and lower (chassis side) points of the four suspensions fl, fr, rl, rr, and the
four force commands (N, + pushes the cab up, away from the chassis). The relative velocity is
v_rel = upper - lower (+ extension). Stateful laws (LQR) keep their state between calls;
`reset()` clears it. `set_gains(**gains)` changes gains atomically (all valid, or none changed).

Sign of the skyhook. Eq 2.58 as printed, F = c_sky x1', would push the cab along its own velocity
with the force convention of eq 2.25 (F + up, added to the spring and damper forces): it would
inject energy. A damper to the sky opposes the cab's absolute velocity, so F = -c_sky v_upper;
likewise eqs 2.75, 2.76 (the high-state condition v_upper * v_rel >= 0 is unchanged). The modal
laws (eqs 2.59, 2.60, 2.61) already carry the minus sign.
"""

import math

import numpy as np

from cabrig_common.damper_curve import check_curve, extend_curve
from cabrig_common.names import DT
from cabrig_common.vehicle import load_vehicle

from . import lqr_design, semiactive
from .geometry import CabGeometry
from .presets import GAINS, get_preset


def _velocities(upper_v, lower_v) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(upper_v, dtype=float)
    lo = np.asarray(lower_v, dtype=float)
    if u.shape != (4,) or lo.shape != (4,):
        raise ValueError(f"need 4 upper and 4 lower velocities, got shapes {u.shape}, {lo.shape}")
    if not (np.isfinite(u).all() and np.isfinite(lo).all()):
        raise ValueError(f"velocities must be finite, got upper {u}, lower {lo}")
    return u, lo


def check_stroke(stroke) -> np.ndarray:
    """The four corner strokes (m, upper - lower position, + extension), checked."""
    s = np.asarray(stroke, dtype=float)
    if s.shape != (4,) or not np.isfinite(s).all():
        raise ValueError(f"need 4 finite strokes (m), got {stroke!r}")
    return s


class Law:
    """Base of the laws: the gains of a family, validated."""

    family = ""
    semi_active = False
    uses_stroke = False  # True: control() needs the strokes (the node reads the positions)

    @property
    def gain_names(self) -> tuple[str, ...]:
        """The gains this law takes (v0 only for the semi-active laws)."""
        return tuple(n for n in GAINS[self.family] if n != "v0" or self.semi_active)

    def __init__(self, gains: dict):
        self.gains: dict[str, float] = {}
        self.set_gains(**gains)

    @property
    def gain_specs(self) -> dict:
        """name -> presets.GainSpec of every gain this law takes."""
        return {n: GAINS[self.family][n] for n in self.gain_names}

    def check_gain(self, name: str, value) -> str | None:
        """Why `value` is not a valid `name` for this law, or None when it is."""
        if name not in self.gain_names:
            return f"unknown gain {name!r}; valid: {', '.join(self.gain_names) or 'none'}"
        spec = self.gain_specs[name]
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number and math.isfinite(value)):
            return f"{name} must be a finite number, got {value!r}"
        if value < 0 or (spec.positive and value == 0) or value > spec.hi:
            return (f"{name} must be {'> 0' if spec.positive else '>= 0'} and <= {spec.hi:g}, "
                    f"got {value!r}")
        return None

    def set_gains(self, **gains) -> None:
        """Change gains; ValueError (with every reason) leaves all of them unchanged."""
        problems = [e for n, v in gains.items() if (e := self.check_gain(n, v))]
        if problems:
            raise ValueError("; ".join(problems))
        new = {**self.gains, **{n: float(v) for n, v in gains.items()}}
        self._configure(new)
        self.gains = new

    def _configure(self, gains: dict) -> None:
        """Prepare for the new gains (raise ValueError to refuse them)."""

    def reset(self) -> None:
        """Clear the law's state (none for the static laws)."""

    def command(self, upper_v, lower_v) -> np.ndarray:
        raise NotImplementedError

    def control(self, upper_v, lower_v, stroke) -> np.ndarray:
        """One step with every measurement of the suspension state: the velocities and the
        corner strokes (m, upper - lower position, + extension: the height sensors). The
        thesis's laws use the velocities alone; the laws beyond it (cab_controller.beyond) the
        strokes too."""
        return self.command(upper_v, lower_v)


class PassiveLaw(Law):
    """The plant's passive damper curve F(v_rel) (force on the cab, N, + up), evaluated as the
    vehicle YAML documents it: piecewise linear through the points (np.interp), the end slopes
    continued outside the table (linear extrapolation)."""

    family = "passive"

    def __init__(self, curve_front: tuple, curve_rear: tuple):
        self.curves = [self._check_curve("front", *curve_front),
                       self._check_curve("rear", *curve_rear)]
        super().__init__({})

    @staticmethod
    def _check_curve(where: str, v, f) -> tuple[np.ndarray, np.ndarray]:
        return extend_curve(*check_curve(where, v, f))

    @classmethod
    def from_vehicle(cls, vehicle: dict) -> "PassiveLaw":
        keys = [f"passive_damper.{k}" for k in ("v_front", "f_front", "v_rear", "f_rear")]
        missing = [k for k in keys if k not in vehicle]
        if missing:
            raise ValueError(f"vehicle description lacks {', '.join(missing)}")
        vf, ff, vr, fr = (vehicle[k] for k in keys)
        return cls((vf, ff), (vr, fr))

    def command(self, upper_v, lower_v) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        v_rel = u - lo
        (vf, ff), (vr, fr) = self.curves
        return np.concatenate([np.interp(v_rel[:2], vf, ff), np.interp(v_rel[2:], vr, fr)])


class SkyhookLaw(Law):
    """Individual skyhook, active F = -c_sky v_upper (eq 2.58, sign corrected) or semi-active
    (eqs 2.76, 2.77, 2.78) with the no-jerk factor (eqs 2.80, 2.81); the same c_sky at every
    corner."""

    family = "skyhook"

    def __init__(self, semi_active: bool, c_sky: float, v0: float = 0.0):
        self.semi_active = bool(semi_active)
        super().__init__({"c_sky": c_sky, **({"v0": v0} if semi_active else {})})

    def command(self, upper_v, lower_v) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        f = -self.gains["c_sky"] * u
        return semiactive.semi_active(f, u - lo, self.gains["v0"]) if self.semi_active else f


class ModalSkyhookLaw(Law):
    """Modal skyhook: modal velocities from the upper corner velocities (eqs 2.37, 2.38, 2.39),
    desired F_heave = -c_heave z', M_roll = -c_roll th_x', M_pitch = -c_pitch th_y' (eqs 2.59,
    2.60, 2.61), the zero-warp distribution to the corners (eq 2.45); semi-active: gated per
    corner (eq 2.79) and shaped by the no-jerk factor."""

    family = "modal_skyhook"

    def __init__(self, geom: CabGeometry, semi_active: bool, c_heave: float, c_roll: float,
                 c_pitch: float, v0: float = 0.0):
        self.geom = geom
        self.semi_active = bool(semi_active)
        self._p = geom.modal_estimator()
        self._d = geom.force_distribution()
        super().__init__({"c_heave": c_heave, "c_roll": c_roll, "c_pitch": c_pitch,
                          **({"v0": v0} if semi_active else {})})

    def _configure(self, gains: dict) -> None:
        c = np.array([gains["c_heave"], gains["c_roll"], gains["c_pitch"]])
        self._gain = -self._d @ np.diag(c) @ self._p  # corner forces = _gain @ upper velocities

    def modal_command(self, upper_v) -> np.ndarray:
        """(F_heave N, M_roll N m, M_pitch N m) wanted, thesis frame."""
        c = np.array([self.gains["c_heave"], self.gains["c_roll"], self.gains["c_pitch"]])
        return -c * (self._p @ np.asarray(upper_v, dtype=float))

    def command(self, upper_v, lower_v) -> np.ndarray:
        u, lo = _velocities(upper_v, lower_v)
        f = self._gain @ u
        return semiactive.semi_active(f, u - lo, self.gains["v0"]) if self.semi_active else f


class LqrLaw(Law):
    """Active LQR u = -G x (eq 2.66) with G from the Riccati equation (2.67, 2.68) on the cab
    model of eqs 2.70, 2.71 (see lqr_design), Q = q_scale Q0, R = r_scale R0 (eqs 4.1, 4.2). The
    state comes from the upper velocities: positions through the pseudo-integrator of eq 4.3,
    both mapped to modal coordinates by eqs 2.34, 2.35, 2.36, 2.37, 2.38, 2.39. G is solved
    again when a gain changes; a change of the integrator's omega or zeta restarts the
    integrator."""

    family = "lqr"

    def __init__(self, geom: CabGeometry, q_scale: float = 1.0, r_scale: float = 1.0,
                 integrator_omega: float = lqr_design.INTEGRATOR_OMEGA,
                 integrator_zeta: float = lqr_design.INTEGRATOR_ZETA, dt: float = DT):
        self.geom, self.dt = geom, dt
        self.A, self.B = lqr_design.cab_model(geom)
        self._p = geom.modal_estimator()
        self.integrator = None
        super().__init__({"q_scale": q_scale, "r_scale": r_scale,
                          "integrator_omega": integrator_omega, "integrator_zeta": integrator_zeta})

    def _design(self, q_scale: float, r_scale: float) -> tuple[np.ndarray, np.ndarray]:
        try:
            return lqr_design.lqr_gain(self.A, self.B, q_scale * lqr_design.Q0,
                                       r_scale * lqr_design.R0)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"no stabilising Riccati solution for these weights: {exc}") from exc

    def check_gain(self, name: str, value) -> str | None:
        """As Law.check_gain; a weight is also refused when the Riccati equation fails with it."""
        err = super().check_gain(name, value)
        if err is None and name in ("q_scale", "r_scale") and self.gains:
            try:
                self._design(**{**{k: self.gains[k] for k in ("q_scale", "r_scale")},
                                name: float(value)})
            except ValueError as exc:
                return str(exc)
        return err

    def _configure(self, gains: dict) -> None:
        self.G, self.S = self._design(gains["q_scale"], gains["r_scale"])
        # Corner positions and velocities -> modal state -> forces, in one matrix each.
        self._gp, self._gv = -self.G[:, :3] @ self._p, -self.G[:, 3:] @ self._p
        old = self.gains
        if self.integrator is None or any(
            gains[k] != old.get(k) for k in ("integrator_omega", "integrator_zeta")
        ):
            self.integrator = lqr_design.PseudoIntegrator(
                4, self.dt, gains["integrator_omega"], gains["integrator_zeta"])

    def reset(self) -> None:
        self.integrator.reset()

    def command(self, upper_v, lower_v) -> np.ndarray:
        u, _ = _velocities(upper_v, lower_v)
        return self._gp @ self.integrator.step(u) + self._gv @ u


def make_law(preset_name: str, vehicle: dict | None = None, **gain_overrides) -> Law:
    """The law of a preset (PRESETS), its gains overridden by keyword (SI units, GAINS names).

    `vehicle` is a flat vehicle description (`load_vehicle()`, the default, or `declare_vehicle`);
    the passive law takes its `passive_damper.*` curve, the modal and LQR laws its `cab.*` keys,
    the laws beyond the thesis also `hardware.*` (cab_controller.beyond). A preset's layers
    wrap the law (innermost first). ValueError names the problem (unknown preset or gain,
    invalid value, missing key).
    """
    from . import beyond

    preset = get_preset(preset_name)
    vehicle = load_vehicle() if vehicle is None else vehicle
    if "adaptive" in preset.layers[1:]:
        raise ValueError(f"preset {preset_name}: the adaptive layer must be the innermost")

    def bare(gains: dict) -> Law:
        if preset.family == "passive":
            return PassiveLaw.from_vehicle(vehicle)
        if preset.family == "skyhook":
            return SkyhookLaw(preset.semi_active, **gains)
        if preset.family == "modal_skyhook":
            return ModalSkyhookLaw(CabGeometry.from_vehicle(vehicle), preset.semi_active, **gains)
        if preset.family == "lqr":
            return LqrLaw(CabGeometry.from_vehicle(vehicle), **gains)
        return beyond.base_law(preset.family, preset.semi_active, gains, vehicle)

    law = beyond.layered(preset, vehicle, bare)
    if gain_overrides:
        law.set_gains(**gain_overrides)
    return law
