"""Many cases at once: one cab_plant.core.Core of N variants stepped in closed loop with the
laws compiled (engine.kernel), the same lockstep order as `loop.run_case` (sensor frame k, the
law's command for it, the step to k + 1 with it); what the plant publishes of the dampers,
end stops and IMUs at every instant after (cab_plant.core.Core.readings, a variant's instants at
once).

For cases with one controller, no switches, no sensor noise or latency (the mux then forwards
the law's command unchanged, and the sensor frame is the model's output): grouped by what a
Core shares (hardware, plant speed, vehicle, configuration, duration) and by the preset's
family. Within a group the seeds, scenarios, road options and gains vary. The numbers are those
of `run_case` up to the last bits of a sum's order (a 4x4 @ 4 product).
"""

import threading

import numpy as np

from cab_controller.laws import make_law
from cab_controller.presets import PRESETS
from cab_plant.core import READING_COLUMNS, READING_IMU, Core
from cab_plant.linear import NX
from cab_plant.params import IMUS, truck_params
from cabrig_common import names as N

from .case import Case
from .kernel import closed_loop, pack
from .loop import road_samples

_IMU = [(IMUS[key][0], b) for key, b in READING_IMU.items()]


# the families engine.kernel.pack has in array form (the thesis's laws, without layers); the
# others (cab_controller.beyond) run through the protocol loop
BATCH_FAMILIES = ("passive", "skyhook", "modal_skyhook", "lqr")


def batchable(case: Case) -> bool:
    p = PRESETS[case.preset]
    return (len(case.candidates) == 1 and not case.switches and case.sensor_noise == 0
            and case.sensor_latency_steps == 0 and p.family in BATCH_FAMILIES and not p.layers)


def group_key(case: Case) -> tuple:
    p = PRESETS[case.preset]
    return (case.hardware_pair, case.plant_speed, case.steps, case.vehicle_configuration,
            tuple(sorted(case.vehicle.items())), p.family, p.semi_active)


class Roads:
    """The road rig's samples of each road realisation, built once however many variants (and
    threads) drive it: key (scenario, seed, speed, options, vehicle, steps)."""

    def __init__(self):
        self._built: dict = {}
        self._lock = threading.Lock()

    def samples(self, case: Case, vehicle: dict) -> tuple:
        key = (case.scenario, case.seed, case.speed, tuple(sorted(case.road.items())),
               tuple(sorted(case.vehicle.items())), case.steps)
        with self._lock:
            if key not in self._built:
                self._built[key] = road_samples(case.road_scenario(vehicle), case.steps)
            return self._built[key]


def run_batch(cases: list[Case], roads: Roads | None = None):
    """The decoded topics comfort_eval evaluates (evaluate.run_from_arrays) of each case of
    one group (group_key), one case after the other (a generator: each case's readings are
    computed when asked for, to be evaluated while in the cache). The compiled parts release
    the GIL: threads may run other groups meanwhile."""
    roads = Roads() if roads is None else roads
    vehicle = cases[0].vehicle_dict()
    front, rear = cases[0].hardware_pair
    n_var, steps = len(cases), cases[0].steps
    params = truck_params(vehicle, cases[0].vehicle_configuration)
    core = Core([params] * n_var, front, rear, cases[0].plant_speed, shared=True)
    laws = pack([make_law(c.preset, vehicle, **c.gains) for c in cases])
    u = np.empty((steps + 1, n_var, 9))
    for i, c in enumerate(cases):
        z, zdot, steer = roads.samples(c, vehicle)
        u[:, i, :4], u[:, i, 4:8], u[:, i, 8] = z, zdot, steer
    X = np.empty((n_var, steps + 1, NX))
    SS = np.empty((n_var, steps + 1, 4, 3))
    closed_loop(*core.kernel_arrays(), u, core.mount_velocity_matrix(), *laws,
                core.substeps, core.stop_substeps, core.dt, X, SS)
    stamps = np.arange(steps + 1, dtype=np.int64) * N.DT_NS
    exact = np.zeros((1, steps + 1), bool)
    c = READING_COLUMNS
    for i in range(n_var):
        road = u[:, i:i + 1].transpose(1, 0, 2).copy()
        road[:, 0] = 0.0   # the readings at t = 0 see the road of no step yet (Core.reset)
        r = core.readings(X[i:i + 1], road, SS[i:i + 1], exact, first=i)[0]
        d = {N.DAMPER_APPLIED: {"stamp_ns": stamps, "position": r[:, c["stroke"]],
                                "velocity": r[:, c["rel_v"]], "effort": r[:, c["damper_force"]]},
             N.END_STOPS: {"stamp_ns": stamps, "effort": r[:, c["end_stop_force"]]},
             N.STEERING: {"stamp_ns": stamps, "position": u[:, i, 8:9]}}
        for topic, b in _IMU:
            d[topic] = {"stamp_ns": stamps, "linear_acceleration": r[:, b:b + 3],
                        "orientation": r[:, b + 3:b + 7]}
        yield d
