"""Many cases at once: one cab_plant.core.Core of N variants and the control laws evaluated
for all of them as arrays (`LawBatch`), the same lockstep order as `loop.run_case` (sensor
frame k, the law's command for it, the step to k + 1 with it).

For cases with one controller, no switches, no sensor noise or latency (the mux then forwards
the law's command unchanged, and the sensor frame is the model's output): grouped by what a
Core shares (hardware, plant speed, vehicle, configuration, duration) and by the preset's
family. Within a group the seeds, scenarios, road options and gains vary. The numbers are those
of `run_case` up to the last bits of a sum's order (einsum against a 4x4 @ 4 product).
"""

import numpy as np

from cab_controller.laws import LqrLaw, ModalSkyhookLaw, PassiveLaw, SkyhookLaw, make_law
from cab_controller.semiactive import gate
from cab_plant.core import COLUMNS, IMU_COLUMNS, Core
from cab_plant.params import IMUS, truck_params
from cabrig_common import names as N

from .case import Case
from .loop import road_samples

_IMU = [(IMUS[key][0], b) for key, b in IMU_COLUMNS.items()]


def batchable(case: Case) -> bool:
    return (len(case.candidates) == 1 and not case.switches and case.sensor_noise == 0
            and case.sensor_latency_steps == 0)


def group_key(case: Case) -> tuple:
    p = make_law(case.preset, case.vehicle_dict())
    return (case.hardware_pair, case.plant_speed, case.steps, case.vehicle_configuration,
            tuple(sorted(case.vehicle.items())), type(p).__name__, p.semi_active)


class LawBatch:
    """The laws of N variants of one family as arrays: command(upper_v (N, 4), lower_v)."""

    def __init__(self, laws: list):
        first = laws[0]
        self.kind = type(first)
        self.semi = first.semi_active
        if self.semi:
            self.v0 = np.array([[law.gains["v0"]] for law in laws])
        if self.kind is PassiveLaw:
            self.curves = first.curves
        elif self.kind is SkyhookLaw:
            self.c = np.array([[law.gains["c_sky"]] for law in laws])
        elif self.kind is ModalSkyhookLaw:
            self.G = np.stack([law._gain for law in laws])
        elif self.kind is LqrLaw:
            self.gp = np.stack([law._gp for law in laws])
            self.gv = np.stack([law._gv for law in laws])
            ig = [law.integrator for law in laws]
            self.a = np.stack([i._a for i in ig])
            self.b = np.stack([i._b for i in ig])
            self.cc = np.stack([i._c for i in ig])
            self.d = np.array([[i._d] for i in ig])
            self.x = np.zeros((len(laws), 2, 4))

    def command(self, u: np.ndarray, lo: np.ndarray) -> np.ndarray:
        v_rel = u - lo
        if self.kind is PassiveLaw:
            (vf, ff), (vr, fr) = self.curves
            return np.concatenate([np.interp(v_rel[:, :2], vf, ff),
                                   np.interp(v_rel[:, 2:], vr, fr)], axis=1)
        if self.kind is SkyhookLaw:
            f = -self.c * u
        elif self.kind is ModalSkyhookLaw:
            f = np.einsum("nij,nj->ni", self.G, u)
        else:
            y = np.einsum("nk,nkj->nj", self.cc, self.x) + self.d * u
            self.x = np.einsum("nik,nkj->nij", self.a, self.x) + self.b[:, :, None] * u[:, None]
            return np.einsum("nij,nj->ni", self.gp, y) + np.einsum("nij,nj->ni", self.gv, u)
        if not self.semi:
            return f
        with np.errstate(divide="ignore", invalid="ignore"):
            shape = np.where(self.v0 == 0.0, 1.0, -np.expm1(-np.abs(v_rel) / self.v0))
        return gate(f, v_rel) * shape


def run_batch(cases: list[Case]) -> list[dict]:
    """The decoded topics comfort_eval evaluates (evaluate.run_from_arrays) of each case of
    one group (group_key)."""
    vehicle = cases[0].vehicle_dict()
    front, rear = cases[0].hardware_pair
    n_var, steps = len(cases), cases[0].steps
    params = truck_params(vehicle, cases[0].vehicle_configuration)
    core = Core([params] * n_var, front, rear, cases[0].plant_speed, shared=True)
    law = LawBatch([make_law(c.preset, vehicle, **c.gains) for c in cases])
    roads = np.empty((steps + 1, n_var, 9))
    for i, c in enumerate(cases):
        z, zdot, steer = road_samples(c.road_scenario(vehicle), steps)
        roads[:, i, :4], roads[:, i, 4:8], roads[:, i, 8] = z, zdot, steer
    keep = [COLUMNS[k] for k in ("stroke", "rel_v", "damper_force", "end_stop_force")]
    cols = np.r_[tuple(keep) + tuple(np.r_[b:b + 3, b + 6:b + 10] for _, b in _IMU)]
    rec = np.empty((steps + 1, n_var, cols.size))
    up, low = COLUMNS["upper_v"], COLUMNS["lower_v"]
    for k in range(steps + 1):
        out = core.outputs()
        rec[k] = out[:, cols]
        if k < steps:
            cmd = np.ascontiguousarray(law.command(out[:, up], out[:, low]))
            core.step(cmd, roads[k], roads[k + 1])
    stamps = np.arange(steps + 1, dtype=np.int64) * N.DT_NS
    result = []
    for i in range(n_var):
        r = rec[:, i]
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
