"""Core.readings (the published damper, end-stop and IMU values of many variants' instants at
once) against Core.outputs of each variant at each instant, the model's own sensor outputs."""

import numpy as np
import pytest
from test_model import _rough_road

from cab_plant.core import COLUMNS, IMU_COLUMNS, READING_FIELDS, Core
from cab_plant.linear import NX
from cab_plant.params import IMU_NAMES, truck_params
from cabrig_common.vehicle import load_vehicle


def _trajectory(core: Core, steps: int, seed: int):
    """Step `core` on a rough road (8x: into the end stops) with random commands and a
    fail-safe stretch; the snapshot of every instant (N, K, ...) and outputs() at each."""
    z, zd = _rough_road(steps, seed=seed)
    z, zd = 8 * z, 8 * zd
    rng = np.random.default_rng(seed)
    n = core.n
    X, road = np.empty((n, steps + 1, NX)), np.empty((n, steps + 1, 9))
    S, fs = np.empty((n, steps + 1, 4, 3)), np.zeros((n, steps + 1), bool)
    outs = []
    for k in range(steps + 1):
        X[:, k], road[:, k], S[:, k] = core.x, core.road, core.hw.S
        fs[:, k] = core.hw.failsafe
        outs.append(core.outputs(parallel=False))
        if k < steps:
            r0 = np.tile(np.r_[z[k], zd[k], 0.1], (n, 1))
            r1 = np.tile(np.r_[z[k + 1], zd[k + 1], 0.1], (n, 1))
            core.step(rng.normal(0, 1500, (n, 4)), r0, r1, failsafe=100 <= k < 130)
    return (X, road, S, fs), np.stack(outs, axis=1)


@pytest.mark.parametrize("front, rear, shared", [("semi_active", "active", False),
                                                 ("passive", "semi_active_ideal", True),
                                                 ("active_ideal", "passive_linear", False)])
def test_readings_are_the_outputs_to_the_bit(front, rear, shared):
    vehicle = load_vehicle()
    if shared:
        params = [truck_params(vehicle, "rig")] * 3
    else:
        params = [truck_params(dict(vehicle, **{"cab.c_f": c, "cab.k_f": k}), "driving")
                  for c, k in ((2e3, 2e4), (3e3, 2.5e4), (6e3, 3e4))]
    core = Core(params, front, rear, 20.0, shared=shared)
    snapshot, want = _trajectory(core, 250, seed=4)
    assert core.contact_substeps > 0   # the end stops are in the comparison
    got = core.readings(*snapshot)
    assert_outputs(got, want, IMU_NAMES, IMU_NAMES)
    # some IMUs' specific force, others' orientation (what comfort_eval reads): the same bits
    acc, orientation = ("b_pillar", "front_axle", "cab_cog"), ("chassis_cog", "cab_cog")
    some = core.readings(*snapshot, acc=acc, orientation=orientation)
    assert_outputs(some, want, acc, orientation)


def assert_outputs(got: dict, want: np.ndarray, acc, orientation):
    """Readings (Core.readings' dict) equal to the bit to outputs() of the same instants."""
    assert set(got["acc"]) == set(acc) and set(got["orientation"]) == set(orientation)
    for key in READING_FIELDS:
        np.testing.assert_array_equal(got[key], want[..., COLUMNS[key]], err_msg=key)
    for name in acc:
        o = IMU_COLUMNS[name]
        np.testing.assert_array_equal(got["acc"][name], want[..., o:o + 3], err_msg=name)
    for name in orientation:
        o = IMU_COLUMNS[name]
        np.testing.assert_array_equal(got["orientation"][name], want[..., o + 6:o + 10],
                                      err_msg=name)


def test_readings_of_some_variants_and_bad_input():
    vehicle = load_vehicle()
    params = [truck_params(dict(vehicle, **{"cab.c_f": c}), "rig") for c in (2e3, 4e3, 7e3)]
    core = Core(params, "semi_active", "semi_active", 20.0)
    (X, road, S, fs), _ = _trajectory(core, 60, seed=2)
    whole = core.readings(X, road, S, fs)
    part = core.readings(X[1:], road[1:], S[1:], fs[1:], first=1)
    for key in READING_FIELDS:
        np.testing.assert_array_equal(part[key], whole[key][1:])
    for kind in ("acc", "orientation"):
        for name, a in whole[kind].items():
            np.testing.assert_array_equal(part[kind][name], a[1:])
    with pytest.raises(ValueError, match="do not match"):
        core.readings(X, road, S[:, :4], fs)
    with pytest.raises(ValueError, match="the core has 3"):
        core.readings(X[1:], road[1:], S[1:], fs[1:], first=2)
    with pytest.raises(ValueError, match="unknown IMU 'roof'"):
        core.readings(X, road, S, fs, acc=("roof",))
