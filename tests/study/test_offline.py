"""cabrig_study.offline against an independent path: the open-loop run() kernel."""

import numpy as np
import pytest

from cab_plant.truck import TruckModel
from cabrig_common.names import DT
from cabrig_common.vehicle import load_vehicle
from cabrig_study.offline import run_case
from comfort_eval.iso2631 import combined, weight
from road_rig.scenarios import build


def test_passive_case_equals_the_open_loop_run():
    """The passive hardware ignores the command, so the closed loop (step + sensors + the
    passive law) must give the av of the open-loop run() (another kernel) on the same road."""
    sc = build("less", seed=3)
    got = run_case("passive", sc, "passive", 2.0)
    n = int(round(2.0 / DT))
    t = np.arange(n + 1) * DT
    z, zd = sc.posts(t)
    out = TruckModel(load_vehicle(), "passive", speed=sc.speed).run(
        np.zeros((n, 4)), np.column_stack([z, zd, sc.steering(t)]))
    acc = out["imu"]["b_pillar"][0]
    aw = {a: np.sqrt(np.mean(weight(acc[:, i], 1 / DT, k) ** 2))
          for i, (a, k) in enumerate((("x", "d"), ("y", "d"), ("z", "k")))}
    assert got.av == pytest.approx(combined(aw), rel=1e-9)
    assert got.av > 0.05


def test_bad_duration_refused():
    with pytest.raises(ValueError, match="duration"):
        run_case("passive", build("less"), "passive", 1e300)
