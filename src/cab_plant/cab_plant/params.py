"""Truck parameters read and checked from the flat vehicle dict (`cabrig_common.vehicle`).

Every value is SI, REP-103 (x forward, y left, z up). Derived geometry (cab CoG in chassis
coordinates, the frame-only mass and inertias) is computed here once, so the linear model and
the sensor kinematics use the same numbers.

Two configurations of the same truck (vehicle.yaml): `rig` (the four-post rig with the
fifth-wheel ballast: the `chassis` keys) for the comfort runs, and `driving` (the semitrailer's
fifth-wheel share rolling with the tractor at its laden height: `driving.*` overrides) for the
lane changes.
"""

from dataclasses import dataclass

import numpy as np

from cabrig_common import names

G = 9.80665  # m/s^2, standard gravity

CORNERS = ("fl", "fr", "rl", "rr")
IMU_NAMES = ("b_pillar", "floor_front_right", "cab_cog", "chassis_cog", "front_axle")
CONFIGURATIONS = ("rig", "driving")
# model IMU key -> (topic, frame_id). Each frame is fixed to its body (cab or chassis) at the
# sensor's mounting point, axes parallel to the body's REP-103 axes (x forward, y left, z up).
IMUS = {
    "b_pillar": (names.IMU_B_PILLAR, "cab_imu_b_pillar"),
    "floor_front_right": (names.IMU_FLOOR_FRONT_RIGHT, "cab_imu_floor_front_right"),
    "cab_cog": (names.IMU_CAB_COG, "cab_imu_cog"),
    "chassis_cog": (names.IMU_CHASSIS_COG, "chassis_imu_cog"),
    "front_axle": (names.IMU_FRONT_AXLE, "chassis_imu_front_axle"),
}
STATE_FRAME = "cab_suspension"  # frame_id of the three JointState streams (joint space)

# key: (check, meaning); check "pos" > 0, "nonneg" >= 0, "finite" any finite number
_SCALARS = {
    "cab.m_c": "pos", "cab.J_xx": "pos", "cab.J_yy": "pos", "cab.J_zz": "pos", "cab.h_c": "nonneg",
    "cab.l_f": "pos", "cab.l_r": "pos", "cab.w_f": "pos", "cab.w_r": "pos",
    "cab.k_f": "pos", "cab.k_r": "pos", "cab.c_f": "nonneg", "cab.c_r": "nonneg",
    "cab.k_arb": "nonneg", "cab.z_mount": "pos", "cab.x_mount_front": "finite",
    "cab.stop_clearance": "pos", "cab.k_stop": "nonneg", "cab.stop_progression": "pos",
    "cab.c_stop": "nonneg",
    "cab.c_res_front": "nonneg", "cab.c_res_rear": "nonneg",
    "cab.k_x_front": "nonneg", "cab.c_x_front": "nonneg", "cab.k_y_front": "nonneg",
    "cab.c_y_front": "nonneg", "cab.k_y_rear": "nonneg", "cab.c_y_rear": "nonneg",
    "frame.front": "finite", "frame.length": "pos", "frame.f_bend": "pos",
    "frame.zeta_bend": "nonneg", "frame.m_bend": "pos", "frame.f_tors": "pos",
    "frame.zeta_tors": "nonneg", "frame.J_tors": "pos",
    "passive_damper.f_friction_front": "nonneg", "passive_damper.f_friction_rear": "nonneg",
    "passive_damper.v_friction": "pos",
    "chassis.m_s": "pos", "chassis.I_xx": "pos", "chassis.I_yy": "pos", "chassis.I_zz": "pos",
    "chassis.a": "pos", "chassis.b": "pos", "chassis.h_cg": "pos", "chassis.h_s": "nonneg",
    "chassis.h_pitch": "nonneg",
    "handling.steering_ratio": "pos", "handling.C_f": "nonneg", "handling.C_r": "nonneg",
    "hardware.semi_active.c_min": "nonneg", "hardware.semi_active.c_max": "pos",
    "hardware.semi_active.tau_valve": "pos", "hardware.semi_active.f_friction": "nonneg",
    "hardware.semi_active.c_failsafe_front": "nonneg",
    "hardware.semi_active.c_failsafe_rear": "nonneg",
    "hardware.semi_active_ideal.c_failsafe_front": "nonneg",
    "hardware.semi_active_ideal.c_failsafe_rear": "nonneg",
    "hardware.active.f_max": "pos", "hardware.active.bandwidth": "pos",
    "hardware.active.c_parallel": "nonneg", "hardware.active.f_friction": "nonneg",
}
for _ax in ("axle_front", "axle_rear"):
    _SCALARS.update({f"{_ax}.{k}": c for k, c in (
        ("m", "pos"), ("J_xx", "pos"), ("k_s", "pos"), ("s", "pos"), ("c_s", "nonneg"),
        ("d", "pos"), ("k_arb", "nonneg"), ("k_t", "pos"), ("c_t", "nonneg"), ("track", "pos"))})


@dataclass(frozen=True)
class Axle:
    """A solid axle: mass m (kg), roll inertia J_xx (kg m^2), springs k_s (N/m per side) at +-s
    (m), dampers c_s (N s/m per side) at +-d (m), anti-roll bar k_arb (N m/rad), tyres k_t, c_t
    per side (N/m, N s/m; the rear twin pair of a side counts as one) at +-track/2 (m), and x
    (m, + forward) of the axle from the sprung CoG."""

    m: float
    J_xx: float
    k_s: float
    s: float
    c_s: float
    d: float
    k_arb: float
    k_t: float
    c_t: float
    track: float
    x: float


@dataclass(frozen=True)
class TruckParams:
    """All model parameters (see docs/cab_plant.md for the symbols)."""

    cab: dict            # the cab.* keys without prefix
    m_s: float           # kg, sprung mass incl. cab
    I_xx: float          # kg m^2, sprung roll inertia about the sprung CoG
    I_yy: float          # kg m^2, sprung pitch inertia about the sprung CoG
    I_zz: float          # kg m^2, yaw inertia of the truck about the sprung CoG
    h_cg: float          # m, sprung CoG above ground
    h_s: float           # m, sprung CoG above the roll axis
    h_pitch: float       # m, the frame's pitch centre above ground
    a: float             # m, front axle ahead of the sprung CoG
    b: float             # m, rear axle behind the sprung CoG
    C_f: float           # N/rad, front cornering stiffness
    C_r: float           # N/rad, rear cornering stiffness
    i_s: float           # -, steering ratio
    front: Axle
    rear: Axle
    x_c: float           # m, cab CoG ahead of the sprung CoG
    corner_xy: np.ndarray  # (4, 2) cab corner (x, y) relative to the cab CoG
    frame: dict          # the frame.* keys without prefix (flexible modes)
    frame_body: dict     # the frame without the cab: m (kg), I (3,) about its CoG, x, z of its
    #                      CoG from the sprung CoG (m)
    hw: dict             # the hardware.* keys without prefix
    damper_curves: tuple  # ((v_front, f_front), (v_rear, f_rear)) arrays
    friction: tuple      # passive damper seal friction (front, rear) N, and v_friction m/s
    sensor_pos: dict     # IMU name -> (3,) position relative to its body
    configuration: str   # rig or driving

    @property
    def z_cc(self) -> float:
        """m, cab CoG above the sprung CoG."""
        return self.cab["z_mount"] + self.cab["h_c"] - self.h_cg

    @property
    def m_tot(self) -> float:
        """kg, the truck's mass (sprung + axles)."""
        return self.m_s + self.front.m + self.rear.m


def configure(vehicle: dict, configuration: str = "rig") -> dict:
    """The flat vehicle dict of one configuration: `rig` as it is, `driving` with every
    `driving.<key>` value put in place of `<key>`."""
    if configuration not in CONFIGURATIONS:
        raise ValueError(f"unknown vehicle configuration {configuration!r}; valid: "
                         + ", ".join(CONFIGURATIONS))
    out = {k: v for k, v in vehicle.items() if not k.startswith("driving.")}
    if configuration == "driving":
        for key, value in vehicle.items():
            if key.startswith("driving."):
                if key[8:] not in out:
                    raise ValueError(f"{key} overrides no vehicle key")
                out[key[8:]] = value
    return out


def _number(vehicle: dict, key: str, check: str, problems: list) -> float:
    if key not in vehicle:
        problems.append(f"missing key {key}")
        return float("nan")
    value = vehicle[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        problems.append(f"{key} = {value!r} is not a number")
        return float("nan")
    value = float(value)
    if not np.isfinite(value):
        problems.append(f"{key} = {value} is not finite")
    elif check == "pos" and value <= 0.0:
        problems.append(f"{key} = {value} must be > 0")
    elif check == "nonneg" and value < 0.0:
        problems.append(f"{key} = {value} must be >= 0")
    return value


def _curve(vehicle: dict, side: str, problems: list) -> tuple[np.ndarray, np.ndarray]:
    kv, kf = f"passive_damper.v_{side}", f"passive_damper.f_{side}"
    try:
        v = np.asarray(vehicle[kv], dtype=float)
        f = np.asarray(vehicle[kf], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        problems.append(f"{kv}/{kf}: missing or not lists of numbers ({exc})")
        return np.array([-1.0, 1.0]), np.array([0.0, 0.0])
    if v.ndim != 1 or v.shape != f.shape or v.size < 2:
        problems.append(f"{kv} and {kf} must be lists of the same length >= 2")
    elif not (np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
        problems.append(f"{kv}/{kf} contain non-finite values")
    elif np.any(np.diff(v) <= 0):
        problems.append(f"{kv} must be strictly increasing")
    elif np.any(np.diff(f) > 0):
        problems.append(f"{kf} must be monotonically non-increasing (force opposes velocity)")
    return v, f


def truck_params(vehicle: dict, configuration: str = "rig") -> TruckParams:
    """Read and check the parameters of one configuration; ValueError listing every problem."""
    vehicle = configure(vehicle, configuration)
    problems: list[str] = []
    val = {k: _number(vehicle, k, c, problems) for k, c in _SCALARS.items()}
    curves = (_curve(vehicle, "front", problems), _curve(vehicle, "rear", problems))
    sensor_pos = {}
    for name in IMU_NAMES:
        key = f"sensors.{name}"
        try:
            pos = np.asarray(vehicle[key], dtype=float)
            if pos.shape != (3,) or not np.all(np.isfinite(pos)):
                raise ValueError("need 3 finite numbers")
        except (KeyError, TypeError, ValueError) as exc:
            problems.append(f"{key}: sensor position x, y, z in m ({exc})")
            pos = np.zeros(3)
        sensor_pos[name] = pos
    if not problems and val["hardware.semi_active.c_min"] > val["hardware.semi_active.c_max"]:
        problems.append("hardware.semi_active.c_min must be <= c_max")
    if not problems and val["chassis.h_s"] >= val["chassis.h_cg"]:
        problems.append("chassis.h_s must be < chassis.h_cg (roll axis above ground)")
    if problems:
        raise ValueError("invalid vehicle parameters: " + "; ".join(problems))

    def section(prefix: str) -> dict:
        return {k[len(prefix):]: v for k, v in val.items() if k.startswith(prefix)}

    def axle(name: str, x: float) -> Axle:
        return Axle(**{k: val[f"{name}.{k}"] for k in (
            "m", "J_xx", "k_s", "s", "c_s", "d", "k_arb", "k_t", "c_t", "track")}, x=x)

    cab = section("cab.")
    a, b = val["chassis.a"], val["chassis.b"]
    l_f, l_r, w_f, w_r = cab["l_f"], cab["l_r"], cab["w_f"], cab["w_r"]
    front, rear = axle("axle_front", a), axle("axle_rear", -b)
    x_c = a + cab["x_mount_front"] - l_f
    z_cc = cab["z_mount"] + cab["h_c"] - val["chassis.h_cg"]
    params = TruckParams(
        cab=cab, m_s=val["chassis.m_s"], I_xx=val["chassis.I_xx"], I_yy=val["chassis.I_yy"],
        I_zz=val["chassis.I_zz"], h_cg=val["chassis.h_cg"], h_s=val["chassis.h_s"],
        h_pitch=val["chassis.h_pitch"],
        a=a, b=b, C_f=val["handling.C_f"], C_r=val["handling.C_r"],
        i_s=val["handling.steering_ratio"], front=front, rear=rear, x_c=x_c,
        corner_xy=np.array([[l_f, w_f], [l_f, -w_f], [-l_r, w_r], [-l_r, -w_r]]),
        frame=section("frame."),
        frame_body=_frame_body(val, cab, x_c, z_cc, front, rear),
        hw=section("hardware."), damper_curves=curves,
        friction=(val["passive_damper.f_friction_front"], val["passive_damper.f_friction_rear"],
                  val["passive_damper.v_friction"]),
        sensor_pos=sensor_pos, configuration=configuration)
    return params


def _frame_body(val: dict, cab: dict, x_c: float, z_cc: float, front: Axle, rear: Axle) -> dict:
    """The frame without the cab: the sprung values (about the sprung CoG) minus the cab as a
    rigid body at its CoG (x_c, z_cc from the sprung CoG); the yaw inertia also without the
    axles. ValueError when a mass or inertia would not be positive."""
    m_c = cab["m_c"]
    m = val["chassis.m_s"] - m_c
    if m <= 0.0:
        raise ValueError("invalid vehicle parameters: chassis.m_s must exceed cab.m_c")
    x, z = -m_c * x_c / m, -m_c * z_cc / m          # frame CoG from the sprung CoG
    inertia = np.array([
        val["chassis.I_xx"] - cab["J_xx"] - m_c * z_cc**2 - m * z**2,
        val["chassis.I_yy"] - cab["J_yy"] - m_c * (x_c**2 + z_cc**2) - m * (x**2 + z**2),
        val["chassis.I_zz"] - cab["J_zz"] - m_c * x_c**2 - m * x**2 - front.m * front.x**2
        - rear.m * rear.x**2])
    bad = [n for n, v in zip(("roll", "pitch", "yaw"), inertia, strict=True) if v <= 0.0]
    if bad:
        raise ValueError("invalid vehicle parameters: the frame's " + ", ".join(bad)
                         + " inertia without the cab (and axles) is not positive")
    return {"m": m, "I": inertia, "x": x, "z": z}
