"""Compile the model's kernels (cab_plant.kernel) for the call signatures cabrig uses and cache
them, so that the first simulation of a fresh installation does not wait for numba (which takes
about half a minute once). scripts/env.sh runs it after installing
(`python -m cab_plant.warmup`).
"""

import argparse
import time

import numpy as np

from cab_plant.batch import TruckBatch
from cab_plant.core import imu_kinematics
from cab_plant.hardware import Hardware
from cab_plant.kernel import BLOCK
from cab_plant.truck import RoadInput, TruckModel
from cabrig_common.vehicle import load_vehicle


def warm_up() -> None:
    vehicle = load_vehicle()
    model = TruckModel(vehicle)
    road = RoadInput(np.zeros(4), np.zeros(4), 0.0)
    model.step(np.zeros(4), road, road)
    model.sensors()
    model.run(np.zeros((2, 4)), np.zeros((3, 9)))
    for n in (2, 2 * BLOCK + 1):   # the serial and the parallel kernels
        batch = TruckBatch([vehicle] * n)
        batch.step(np.zeros(4), np.zeros(9), np.zeros(9))
        batch.outputs()
    hw = Hardware([model.params], "passive")
    hw.hold(np.zeros((1, 4)), np.zeros((1, 4)), False, model.dt)
    hw.applied(np.zeros((1, 4)))
    hw.passive_force(np.zeros((1, 4)))
    imu_kinematics(np.zeros((1, 3)), np.zeros((1, 5)))


def main(argv=None) -> None:
    argparse.ArgumentParser(prog="python -m cab_plant.warmup",
                            description=__doc__.split("\n\n")[0]).parse_args(argv)
    t0 = time.perf_counter()
    warm_up()
    print(f"cab_plant: model kernels ready ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
