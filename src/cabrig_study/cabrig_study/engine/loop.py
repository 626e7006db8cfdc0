"""The node graph's lockstep protocol in one process: plant, road rig, controllers and mux.

Step k (docs/architecture.md, lockstep): the plant publishes its sensor frame stamped k DT_NS
(plant_node._publish: TruckModel.sensors(), with its noise and latency); every controller node
answers it with its law's forces for the state's velocities and strokes (upper - lower
position; nodes.ControllerNode._on_state);
the mux (cab_controller.mux.DamperMux, the node's own core) forwards the active one's, with
its switch requests, cross-fade and fallback; the plant integrates to t_k+1 with that command
held and the road rig's samples k and k+1 (road_rig.scenarios.Scenario.block, the node's
blocks), and publishes frame k + 1. The run ends after publishing frame `steps`. What the graph
puts on its topics is kept as arrays (`Recording`), float64 as in the messages.
"""

from dataclasses import dataclass, field

import numpy as np

from cab_controller.laws import make_law
from cab_controller.mux import DamperMux
from cab_plant.truck import RoadInput, TruckModel
from cabrig_common.names import DT, DT_NS
from road_rig.scenarios import SAMPLE_BLOCK

from .case import Case


@dataclass
class Recording:
    """The signals of one run, per step k = 0 ... steps (stamps k DT_NS)."""

    case: Case
    frames: dict          # SensorFrame field -> (K, 4); imu name -> (acc (K, 3), gyro, quat)
    commands: dict        # controller -> (K, 4) N, its answer to each state
    damper_command: np.ndarray   # (K, 4) N, what the mux forwarded
    posts: tuple          # (z (K, 4), zdot (K, 4)) the road rig's samples
    steering: np.ndarray  # (K,) rad
    active: list = field(default_factory=list)  # [(stamp_ns, name)] on /cab/controller/active

    @property
    def stamps(self) -> np.ndarray:
        return np.arange(self.damper_command.shape[0], dtype=np.int64) * DT_NS


def road_samples(scenario, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The road rig's samples of steps 0 ... steps, computed in its blocks."""
    blocks = [scenario.block(s) for s in range(0, steps + 1, SAMPLE_BLOCK)]
    z, zdot, steer = (np.concatenate(parts)[: steps + 1] for parts in zip(*blocks, strict=True))
    return z, zdot, steer


FRAME_FIELDS = ("upper_z", "upper_v", "lower_z", "lower_v", "stroke", "rel_v", "damper_force",
                "end_stop_force")


def run_case(case: Case) -> Recording:
    """Run `case` through the lockstep protocol; the recorded signals."""
    vehicle = case.vehicle_dict()
    front, rear = case.hardware_pair
    truck = TruckModel(vehicle, front, rear, speed=case.plant_speed,
                       sensor_noise=case.sensor_noise,
                       sensor_latency_steps=case.sensor_latency_steps, seed=case.noise_seed,
                       configuration=case.vehicle_configuration)
    laws = {n: make_law(n, vehicle, **(case.gains if n == case.preset else {}))
            for n in case.candidates}
    n = case.steps
    z, zdot, steer = road_samples(case.road_scenario(vehicle), n)
    roads = [RoadInput(z[k].copy(), zdot[k].copy(), float(steer[k])) for k in range(n + 1)]
    rec = Recording(case, {f: np.empty((n + 1, 4)) for f in FRAME_FIELDS},
                    {c: np.empty((n + 1, 4)) for c in laws}, np.empty((n + 1, 4)), (z, zdot),
                    steer)
    imu = {}
    out = []
    mux = DamperMux(case.candidates, case.preset, case.fallback_name,
                    crossfade_time=case.crossfade_time, shape="smooth", command_timeout=1.0,
                    stale_after=0.01, realtime=False,
                    forward=lambda stamp, effort: out.append(np.array(effort)),
                    announce=lambda name: rec.active.append((len(out) * DT_NS, name)),
                    report=lambda *a, **kw: None, has_publisher=lambda name: True)
    mux.start(0.0)
    requests = case.switch_requests()
    for k in range(n + 1):
        s = truck.sensors()
        for f in FRAME_FIELDS:
            rec.frames[f][k] = getattr(s, f)
        for name, sample in s.imu.items():
            imu.setdefault(name, [])
            imu[name].append((sample.linear_acceleration, sample.angular_velocity,
                              sample.orientation))
        stamp, now = k * DT_NS, k * DT
        if requests and mux.request is None:
            mux.select(requests.pop(0)[1], now)  # controller_select: the next once settled
        mux.state(stamp, now)
        v = np.concatenate([s.upper_v, s.lower_v])
        for name, law in laws.items():
            forces = law.control(v[:4], v[4:], s.upper_z - s.lower_z)
            rec.commands[name][k] = forces
            mux.command(name, stamp, forces.tolist(), "", now)
        if len(out) != k + 1:
            raise RuntimeError(f"{case.label}: the mux forwarded no command for step {k}")
        rec.damper_command[k] = out[k]
        if k < n:
            truck.step(out[k], roads[k], roads[k + 1])
    rec.frames["imu"] = {name: tuple(np.array(col) for col in zip(*rows, strict=True))
                         for name, rows in imu.items()}
    return rec
