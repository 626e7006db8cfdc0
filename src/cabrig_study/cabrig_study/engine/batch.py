"""Many cases at once: one cab_plant.core.Core of N variants stepped in closed loop with the
laws compiled (engine.kernel), the same lockstep order as `loop.run_case` (sensor frame k, the
law's command for it, the step to k + 1 with it); what the plant publishes of the dampers,
end stops and IMUs that comfort_eval reads, computed in the loop at every instant
(cab_plant.kernel.reading).

For cases with one controller, no switches, no sensor noise or latency (the mux then forwards
the law's command unchanged, and the sensor frame is the model's output): grouped by what a
Core shares (hardware, plant speed, vehicle, configuration, duration) and by the preset's
family. Within a group the seeds, scenarios, road options and gains vary. The numbers are those
of `run_case` up to the last bits of a sum's order (a 4x4 @ 4 product).
"""

import copy
import threading

import numpy as np

from cab_controller.laws import make_law
from cab_controller.presets import PRESETS
from cab_plant.core import Core, reading_fields, reading_outputs
from cab_plant.linear import NX
from cab_plant.params import IMUS, truck_params
from cabrig_common import names as N
from comfort_eval.evaluate import imu_fields

from .case import Case
from .kernel import closed_loop, pack
from .loop import road_samples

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


class Shared:
    """What the batches of one simulate() share, built once however many variants (and
    threads) use it: the road rig's samples of each road realisation (key scenario, seed,
    speed, options, vehicle, steps) and the model of each group (its matrices: a copy per
    batch, which steps its own state)."""

    def __init__(self):
        self._built: dict = {}
        self._lock = threading.Lock()

    def _once(self, key, build):
        """build() for key, once: a thread asking for another key does not wait for it."""
        with self._lock:
            entry = self._built.setdefault(key, [threading.Lock(), None])
        with entry[0]:
            if entry[1] is None:
                entry[1] = build()
            return entry[1]

    def samples(self, case: Case, vehicle: dict) -> tuple:
        key = ("road", case.scenario, case.seed, case.speed, tuple(sorted(case.road.items())),
               tuple(sorted(case.vehicle.items())), case.steps)
        return self._once(key, lambda: road_samples(case.road_scenario(vehicle), case.steps))

    def core(self, case: Case, vehicle: dict, n: int) -> Core:
        """A Core of n variants of the case's vehicle, hardware and speed, at rest."""
        key = ("core", case.hardware_pair, case.plant_speed, case.vehicle_configuration,
               tuple(sorted(case.vehicle.items())), n)
        core = copy.deepcopy(self._once(key, lambda: Core(
            [truck_params(vehicle, case.vehicle_configuration)] * n, *case.hardware_pair,
            case.plant_speed, shared=True)))
        core.reset()   # its state views into its own work buffer again
        return core


def _read_imus() -> tuple[tuple, tuple]:
    """The IMUs (cab_plant names) whose specific force and whose orientation comfort_eval
    reads (evaluate.imu_fields): the readings compute these alone."""
    fields = imu_fields()
    acc = tuple(k for k, (t, _) in IMUS.items() if "linear_acceleration" in fields.get(t, ()))
    quat = tuple(k for k, (t, _) in IMUS.items() if "orientation" in fields.get(t, ()))
    return acc, quat


READ_ACC, READ_ORIENTATION = _read_imus()


def loop_batch(cases: list[Case], shared: Shared | None = None, record: bool = False) -> tuple:
    """The compiled closed loop of the cases of one group (group_key): (the Core, the roads
    u (K + 1, N, 9), the readings (Core.readings' dict of READ_ACC and READ_ORIENTATION,
    (N, K + 1, ...) each), X, SS), X (N, K + 1, NX) and SS (N, K + 1, 4, 3) the states and
    hardware states of every instant if `record`, else empty."""
    shared = Shared() if shared is None else shared
    vehicle = cases[0].vehicle_dict()
    n_var, steps = len(cases), cases[0].steps
    core = shared.core(cases[0], vehicle, n_var)
    laws = pack([make_law(c.preset, vehicle, **c.gains) for c in cases])
    u = np.empty((steps + 1, n_var, 9))
    for i, c in enumerate(cases):
        z, zdot, steer = shared.samples(c, vehicle)
        u[:, i, :4], u[:, i, 4:8], u[:, i, 8] = z, zdot, steer
    k = steps + 1
    X = np.empty((n_var if record else 0, k, NX))
    SS = np.empty((n_var if record else 0, k, 4, 3))
    out = reading_outputs(n_var * k, len(READ_ACC), len(READ_ORIENTATION))
    closed_loop(*core.kernel_arrays(), u, core.mount_velocity_columns(), *laws,
                core.substeps, core.stop_substeps, core.dt,
                core.reading_arrays(READ_ACC, READ_ORIENTATION), *out, X, SS)
    C, A, Q = (a.reshape(a.shape[0], n_var, k, a.shape[2]) for a in out)
    return core, u, reading_fields(C, READ_ACC, A, READ_ORIENTATION, Q), X, SS


def run_batch(cases: list[Case], shared: Shared | None = None) -> list[dict]:
    """The decoded topics comfort_eval evaluates (evaluate.run_from_arrays) of each case of
    one group (group_key), in the cases' order; of the IMUs only the fields it reads. The
    compiled loop releases the GIL: threads may run other groups meanwhile."""
    _, u, r, _, _ = loop_batch(cases, shared)
    stamps = np.arange(u.shape[0], dtype=np.int64) * N.DT_NS
    runs = []
    for i in range(len(cases)):
        d = {N.DAMPER_APPLIED: {"stamp_ns": stamps, "position": r["stroke"][i],
                                "velocity": r["rel_v"][i], "effort": r["damper_force"][i]},
             N.END_STOPS: {"stamp_ns": stamps, "effort": r["end_stop_force"][i]},
             N.STEERING: {"stamp_ns": stamps, "position": u[:, i, 8:9]}}
        for key, (topic, _) in IMUS.items():
            fields = {"linear_acceleration": r["acc"].get(key),
                      "orientation": r["orientation"].get(key)}
            fields = {f: a[i] for f, a in fields.items() if a is not None}
            if fields:
                d[topic] = {"stamp_ns": stamps, **fields}
        runs.append(d)
    return runs
