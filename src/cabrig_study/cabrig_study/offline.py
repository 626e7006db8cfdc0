"""One closed-loop case in process (no ROS): the truck model, the road and a controller law,
with the lockstep protocol of the node graph (the command answering the state at t_k acts in
step k to t_k+1), and the ISO 2631-1 comfort value of the run.

For quick offline studies: the road calibration (bench/road_rig_calibration.py), the
sensitivity table (bench/sensitivity.py) and the tuning of the laws beyond the thesis. It
evaluates the whole run from t = 0, as `comfort_eval report` evaluates a recorded bag; the
comfort and forces come from the exact values, the controller sees the sensors (exact or
realistic). Without the mux, it is not the node graph's twin to the last digit.
"""

import argparse
from dataclasses import dataclass

import numpy as np

from cab_controller.laws import make_law
from cab_plant.truck import RoadInput, TruckModel
from cabrig_common.names import DT
from cabrig_common.vehicle import load_vehicle
from comfort_eval.iso2631 import AXIS_WEIGHTING, combined, weight
from comfort_eval.metrics import AXES
from comfort_eval.metrics_handling import peak, roll_pitch


@dataclass(frozen=True)
class CaseResult:
    av: float             # m/s^2, ISO 2631-1 total value at the B-pillar (k = 1, 1, 1)
    aw: dict              # m/s^2 per axis x, y, z
    max_force_n: float    # largest |damper force| of any corner after the first second
    max_stop_force_n: float  # largest |end-stop force|
    stop_contact_s: float    # s, time any corner touched a stop
    max_roll_rad: float = 0.0  # largest |global roll| of the cab (cab_cog orientation)
    stop_trace: np.ndarray | None = None  # (K + 1,) N, largest |end-stop force| per step


def run_case(preset: str, scenario, hardware: str, duration: float, vehicle: dict | None = None,
             configuration: str = "rig", sensors: dict | None = None, gains: dict | None = None,
             noise_seed: int = 0) -> CaseResult:
    """Run `preset` (cab_controller.presets, its gains overridden by `gains`) on `hardware` over
    the built road_rig `scenario` for `duration` s; vehicle: flat vehicle dict (default: the
    packaged one); sensors: TruckModel's sensor_noise / sensor_latency_steps (default exact,
    cab_plant.truck.REALISTIC_SENSORS the realistic condition), noise_seed their seed."""
    if not (np.isfinite(duration) and DT <= duration <= 3600.0):
        raise ValueError(f"duration = {duration!r} s must be between {DT} and 3600")
    vehicle = load_vehicle() if vehicle is None else vehicle
    truck = TruckModel(vehicle, hardware, speed=scenario.speed, configuration=configuration,
                       seed=noise_seed, **(sensors or {}))
    law = make_law(preset, vehicle, **(gains or {}))
    n = int(round(duration / DT))
    t = np.arange(n + 1) * DT
    z, zd = scenario.posts(t)
    steer = scenario.steering(t)
    roads = [RoadInput(z[k], zd[k], steer[k]) for k in range(n + 1)]
    acc, quat = np.empty((n + 1, 3)), np.empty((n + 1, 4))
    force, stop = np.zeros(n + 1), np.zeros(n + 1)
    for k in range(n + 1):
        s, true = truck.sensors(), truck.sensors(exact=True)
        acc[k] = true.imu["b_pillar"].linear_acceleration
        quat[k] = true.imu["cab_cog"].orientation
        force[k] = np.abs(true.damper_force).max()
        stop[k] = np.abs(true.end_stop_force).max()
        if k < n:
            truck.step(law.control(s.upper_v, s.lower_v, s.stroke), roads[k], roads[k + 1])
    fs = 1.0 / DT
    aw = {a: float(np.sqrt(np.mean(weight(acc[:, i], fs, AXIS_WEIGHTING[a]) ** 2)))
          for i, a in enumerate(AXES)}
    return CaseResult(combined(aw), aw, float(force[t >= 1.0].max(initial=0.0)),
                      float(stop.max()), float(np.count_nonzero(stop > 0) * DT),
                      peak(roll_pitch(quat)[0]), stop)


def at_least_one(text: str) -> int:
    """argparse type of the offline study scripts' counts (seeds, jobs): an integer >= 1."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"need an integer >= 1, got {text!r}")
    return n
