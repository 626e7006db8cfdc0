"""Many cases at once: one cab_plant.core.Core of N variants stepped in closed loop with the
laws compiled (engine.kernel), the same lockstep order as `loop.run_case` (sensor frame k, the
law's command for it, the step to k + 1 with it); the sensor outputs of every instant after.

For cases with one controller, no switches, no sensor noise or latency (the mux then forwards
the law's command unchanged, and the sensor frame is the model's output): grouped by what a
Core shares (hardware, plant speed, vehicle, configuration, duration) and by the preset's
family. Within a group the seeds, scenarios, road options and gains vary. The numbers are those
of `run_case` up to the last bits of a sum's order (a 4x4 @ 4 product).
"""

import numpy as np

from cab_controller.laws import make_law
from cab_controller.presets import PRESETS
from cab_plant.core import COLUMNS, IMU_COLUMNS, Core
from cab_plant.linear import NX
from cab_plant.params import IMUS, truck_params
from cabrig_common import names as N

from .case import Case
from .kernel import closed_loop, pack
from .loop import road_samples

_IMU = [(IMUS[key][0], b) for key, b in IMU_COLUMNS.items()]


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


def run_batch(cases: list[Case]) -> list[dict]:
    """The decoded topics comfort_eval evaluates (evaluate.run_from_arrays) of each case of
    one group (group_key)."""
    vehicle = cases[0].vehicle_dict()
    front, rear = cases[0].hardware_pair
    n_var, steps = len(cases), cases[0].steps
    params = truck_params(vehicle, cases[0].vehicle_configuration)
    core = Core([params] * n_var, front, rear, cases[0].plant_speed, shared=True)
    laws = pack([make_law(c.preset, vehicle, **c.gains) for c in cases])
    roads = np.empty((steps + 1, n_var, 9))
    built: dict = {}   # a road realisation is built once, however many variants drive it
    for i, c in enumerate(cases):
        key = (c.scenario, c.seed, c.speed, tuple(sorted(c.road.items())))
        if key not in built:
            built[key] = road_samples(c.road_scenario(vehicle), steps)
        z, zdot, steer = built[key]
        roads[:, i, :4], roads[:, i, 4:8], roads[:, i, 8] = z, zdot, steer
    X = np.empty((n_var, steps + 1, NX))
    SS = np.empty((n_var, steps + 1, 4, 3))
    closed_loop(*core.kernel_arrays(), roads, core.mount_velocity_matrix(), *laws,
                core.substeps, core.stop_substeps, core.dt, X, SS)
    # the outputs of one variant's instants need parameter rows of one variant
    one = core if n_var == 1 else Core([params], front, rear, cases[0].plant_speed)
    road_at = roads.copy()
    road_at[0] = 0.0   # the outputs at t = 0 see the road of no step yet (Core.reset)
    fs = np.zeros(steps + 1, bool)
    keep = [COLUMNS[k] for k in ("stroke", "rel_v", "damper_force", "end_stop_force")]
    cols = np.r_[tuple(keep) + tuple(np.r_[b:b + 3, b + 6:b + 10] for _, b in _IMU)]
    stamps = np.arange(steps + 1, dtype=np.int64) * N.DT_NS
    result = []
    for i in range(n_var):
        snapshot = (X[i], np.ascontiguousarray(road_at[:, i]), SS[i], fs)
        r = one.outputs(snapshot, parallel=False)[:, cols]
        d = {N.DAMPER_APPLIED: {"stamp_ns": stamps, "position": r[:, 0:4],
                                "velocity": r[:, 4:8], "effort": r[:, 8:12]},
             N.END_STOPS: {"stamp_ns": stamps, "effort": r[:, 12:16]},
             N.STEERING: {"stamp_ns": stamps, "position": roads[:, i, 8:9]}}
        for j, (topic, _) in enumerate(_IMU):
            b = 16 + 7 * j
            d[topic] = {"stamp_ns": stamps, "linear_acceleration": r[:, b:b + 3],
                        "orientation": r[:, b + 3:b + 7]}
        result.append(d)
    return result
