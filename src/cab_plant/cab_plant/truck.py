"""The truck on the four-post rig: cab on four corner suspensions, sprung chassis with the
fifth-wheel load, two solid axles, tyres on the posts, single-track lateral model with roll.

Public API (plant_node and offline tools code against it): RoadInput, ImuSample, SensorFrame,
TruckModel. See docs/cab_plant.md for the equations and the parameters.
"""

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from cab_plant import kernel
from cab_plant.core import COLUMNS, DT, IMU_COLUMNS, Core, channels
from cab_plant.hardware import check_kind
from cab_plant.params import IMUS, truck_params


@dataclass
class RoadInput:
    """Rig input at one instant."""

    z: np.ndarray        # (4,) post heights fl, fr, rl, rr, m (+ up, from static)
    zdot: np.ndarray     # (4,) post velocities, m/s
    steering: float      # steering-wheel angle, rad (+ = left, REP-103)

    def vector(self) -> np.ndarray:
        """(9,) [z, zdot, steering], checked."""
        u = np.empty(9)
        try:
            u[0:4] = self.z
            u[4:8] = self.zdot
            u[8] = self.steering
        except (ValueError, TypeError) as exc:
            raise ValueError(f"RoadInput: z and zdot need 4 numbers (fl fr rl rr), steering "
                             f"one ({exc})") from exc
        if not math.isfinite(np.add.reduce(u)):      # NaN or inf anywhere (fast check)
            raise ValueError(f"RoadInput: non-finite value in z={self.z}, zdot={self.zdot}, "
                             f"steering={self.steering}")
        return u


@dataclass(slots=True)
class ImuSample:
    linear_acceleration: np.ndarray  # (3,) m/s^2, sensor frame, includes gravity (REP-145)
    angular_velocity: np.ndarray     # (3,) rad/s, sensor frame
    orientation: np.ndarray          # (4,) quaternion x, y, z, w (global roll, pitch, heading)


@dataclass(slots=True)
class SensorFrame:
    t: float
    upper_z: np.ndarray   # (4,) cab-side mount position, m
    upper_v: np.ndarray   # (4,) m/s
    lower_z: np.ndarray   # (4,) chassis-side mount position, m
    lower_v: np.ndarray   # (4,) m/s
    stroke: np.ndarray    # (4,) upper - lower, m
    rel_v: np.ndarray     # (4,) m/s
    damper_force: np.ndarray    # (4,) N actually produced (+ pushes the cab up)
    end_stop_force: np.ndarray  # (4,) N, bump (+) / rebound (-)
    imu: dict             # name -> ImuSample; names b_pillar, floor_front_right, cab_cog,
    #                       chassis_cog, front_axle


# noise standard deviations per unit of `sensor_noise` (which is the accelerometer sigma, m/s^2);
# the ratios make REALISTIC_SENSORS' 0.05 m/s^2 the sourced values of docs/cab_plant.md#sensors:
# gyro 5e-4 rad/s, mount heights 0.5 mm (the height sensor), velocities 5 mm/s, forces 0.5 N.
NOISE_SCALE = {"acc": 1.0, "gyro": 0.01, "pos": 1e-2, "vel": 1e-1, "force": 10.0}
# The realistic sensor condition (accelerometer sigma m/s^2, delay in 2.5 ms steps); sources and
# confidence in docs/cab_plant.md#sensors.
REALISTIC_SENSORS = {"sensor_noise": 0.05, "sensor_latency_steps": 2}


def imu_covariance(sensor_noise: float) -> dict:
    """Covariances (row-major 3x3) of each IMU's fields as sensor_msgs/Imu carries them: the
    variance of the white noise the truck model adds (accelerometer sigma = sensor_noise m/s^2,
    gyro sigma scaled by cab_plant.truck.NOISE_SCALE) on the diagonal, independent axes. The
    orientation is exact (variance 0); with sensor_noise = 0 every signal is exact."""
    var_a = (sensor_noise * NOISE_SCALE["acc"]) ** 2
    var_w = (sensor_noise * NOISE_SCALE["gyro"]) ** 2
    cov = {"orientation": [0.0] * 9,
           "angular_velocity": [var_w, 0.0, 0.0, 0.0, var_w, 0.0, 0.0, 0.0, var_w],
           "linear_acceleration": [var_a, 0.0, 0.0, 0.0, var_a, 0.0, 0.0, 0.0, var_a]}
    return dict.fromkeys(IMUS, cov)


def _noise_sigmas() -> np.ndarray:
    """(NOUT,) noise sigma per sensor output column per unit of sensor_noise (stroke and
    relative velocity follow from the noisy mount values; orientation exact)."""
    kinds = {"upper_z": "pos", "lower_z": "pos", "upper_v": "vel", "lower_v": "vel",
             "damper_force": "force", "end_stop_force": "force"}
    sig = np.zeros(kernel.NOUT)
    for key, kind in kinds.items():
        sig[COLUMNS[key]] = NOISE_SCALE[kind]
    for b in IMU_COLUMNS.values():
        sig[b:b + 3], sig[b + 3:b + 6] = NOISE_SCALE["acc"], NOISE_SCALE["gyro"]
    return sig


NOISE_SIGMAS = _noise_sigmas()


class TruckModel:
    """One truck. `vehicle`: flat dict from cabrig_common.vehicle.load_vehicle().

    hardware_front / hardware_rear: one of cab_plant.hardware.KINDS (rear defaults to front).
    speed: m/s, forward speed of the single-track model. sensor_noise: accelerometer white-noise
    sigma in m/s^2 (other channels scaled by NOISE_SCALE), 0 = off. sensor_latency_steps: the
    sensor values returned are that many steps old (stamp t stays current). substeps /
    stop_substeps: integration substeps per 2.5 ms step (normal / near an end stop).
    configuration: `rig` (the four-post rig with the fifth-wheel ballast) or `driving` (the
    semitrailer's share rolling with the tractor), cab_plant.params.CONFIGURATIONS.
    """

    def __init__(self, vehicle: dict, hardware_front: str = "passive",
                 hardware_rear: str | None = None, *, speed: float = 70 / 3.6,
                 sensor_noise: float = 0.0, sensor_latency_steps: int = 0, seed: int = 0,
                 substeps: int = 1, stop_substeps: int = 8, configuration: str = "rig"):
        if not isinstance(vehicle, dict):
            raise ValueError("vehicle must be the flat dict of cabrig_common.vehicle"
                             ".load_vehicle()")
        hardware_rear = hardware_front if hardware_rear is None else hardware_rear
        check_kind(hardware_front, "front")
        check_kind(hardware_rear, "rear")
        if not (np.isfinite(sensor_noise) and sensor_noise >= 0):
            raise ValueError(f"sensor_noise = {sensor_noise!r} must be finite and >= 0")
        if not isinstance(sensor_latency_steps, (int, np.integer)) or sensor_latency_steps < 0:
            raise ValueError(f"sensor_latency_steps = {sensor_latency_steps!r} must be an "
                             "integer >= 0")
        self.params = truck_params(vehicle, configuration)
        self.hardware = (hardware_front, hardware_rear)
        self._core = Core([self.params], hardware_front, hardware_rear, speed, substeps,
                          stop_substeps)
        self.dt = DT
        self.speed = float(speed)
        self.sensor_noise = float(sensor_noise)
        self.sensor_latency_steps = int(sensor_latency_steps)
        self._seed = seed
        self._cmd = np.zeros((1, 4))
        self.reset()

    @property
    def t(self) -> float:
        return self._core.t

    @property
    def state(self) -> np.ndarray:
        """(33,) the model state (layout in cab_plant.linear), a copy."""
        return self._core.x[0].copy()

    def reset(self) -> None:
        """Static equilibrium at t = 0 (all coordinates, hardware states and buffers)."""
        self._core.reset()
        self._rng = np.random.default_rng(self._seed)
        self._history: deque = deque(maxlen=self.sensor_latency_steps + 1)
        self._road_cache: tuple = (None, None)

    def step(self, command: np.ndarray, road0: RoadInput, road1: RoadInput,
             failsafe: bool = False) -> None:
        """Integrate from t to t + dt with `command` (4,) N (+ up) held and the road linearly
        interpolated from road0 (at t) to road1 (at t + dt). failsafe: hardware fail-safe.
        RoadInput objects are read, not copied: do not change one after passing it."""
        cmd = np.asarray(command, dtype=float)
        if cmd.shape != (4,):
            raise ValueError(f"command must have 4 forces (fl fr rl rr), got shape {cmd.shape}")
        if not math.isfinite(np.add.reduce(cmd)):
            raise ValueError(f"command contains non-finite forces: {cmd}")
        if self.sensor_latency_steps and not self._history:
            self._history.append(self._measure())
        # road1 of a step is usually road0 of the next: its checked vector is reused
        u0 = self._road_cache[1] if road0 is self._road_cache[0] else road0.vector()[None, :]
        u1 = road1.vector()[None, :]
        self._road_cache = (road1, u1)
        self._cmd[0] = cmd   # one writable C array: the kernels see one call signature
        self._core.step(self._cmd, u0, u1, bool(failsafe))
        if self.sensor_latency_steps:
            self._history.append(self._measure())

    def run(self, commands: np.ndarray, roads: np.ndarray, failsafe=None) -> dict:
        """Open-loop run of K steps from the current state (fast offline path): commands (K, 4)
        N, roads (K + 1, 9) [z (4), zdot (4), steering] at t, t + dt, ..., failsafe (K,) bool
        or None. Returns the sensor channels of SensorFrame stacked over the K + 1 instants
        (first = now), "imu" as name -> (specific force, angular velocity, quaternion) arrays,
        and "t" (K + 1,). Exact values: sensor noise and latency are not applied."""
        # fresh C-contiguous arrays: the kernels see one call signature whatever the input
        cmds = np.array(commands, dtype=float, order="C")
        u = np.array(roads, dtype=float, order="C")
        k = cmds.shape[0] if cmds.ndim == 2 else -1
        if cmds.shape != (k, 4) or u.shape != (k + 1, 9):
            raise ValueError(f"run: commands must be (K, 4) and roads (K + 1, 9), got "
                             f"{cmds.shape} and {u.shape}")
        if not (np.isfinite(cmds).all() and np.isfinite(u).all()):
            raise ValueError("run: non-finite command or road value")
        fs = np.zeros(k, bool) if failsafe is None else np.array(failsafe, bool, order="C")
        if fs.shape != (k,):
            raise ValueError(f"run: failsafe must be (K,) booleans, got {fs.shape}")
        core = self._core
        out = channels(core.outputs(core.run(cmds, u, fs)))
        self._road_cache = (None, None)
        out["t"] = (core.k - k + np.arange(k + 1)) * self.dt
        return out

    def _measure(self) -> np.ndarray:
        return self._core.outputs()[0]

    def sensors(self, exact: bool = False) -> SensorFrame:
        """The sensor values at the current t (delayed by sensor_latency_steps, with noise);
        exact: the true values now (no delay, no noise; for evaluations)."""
        late = self.sensor_latency_steps and self._history and not exact
        o = self._history[0] if late else self._measure()
        c = COLUMNS
        if self.sensor_noise > 0 and not exact:
            o = o + self._rng.normal(0.0, self.sensor_noise * NOISE_SIGMAS)
            o[c["stroke"]] = o[c["upper_z"]] - o[c["lower_z"]]
            o[c["rel_v"]] = o[c["upper_v"]] - o[c["lower_v"]]
        imu = {n: ImuSample(o[b:b + 3], o[b + 3:b + 6], o[b + 6:b + 10])
               for n, b in IMU_COLUMNS.items()}
        return SensorFrame(t=self.t, imu=imu, **{key: o[cols] for key, cols in c.items()})
