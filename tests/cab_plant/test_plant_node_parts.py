"""plant_node's parts without a ROS graph: input checks, the road buffer, IMU noise (the CDR
layouts it publishes and parses are tested in tests/cabrig_common/test_cdr.py)."""

import math

import numpy as np
import pytest

from cab_plant.node.io import IMUS, InvalidInput, JointReader
from cab_plant.node.road import RoadBuffer
from cab_plant.truck import NOISE_SCALE, imu_covariance
from cabrig_common import names
from cabrig_common.msgs import joint_state


def test_joint_reader_orders_and_classifies():
    r = JointReader(names.CORNERS, ("effort",))
    (got,) = r.read(joint_state(names.CORNERS, 0, effort=[1, 2, 3, 4]))
    assert list(got) == [1, 2, 3, 4]
    (got,) = r.read(joint_state(["rr", "fl", "rl", "fr"], 0, effort=[4, 1, 3, 2]))
    assert list(got) == [1, 2, 3, 4]
    two = JointReader(names.CORNERS, ("position", "velocity"))
    pos, vel = two.read(joint_state(["rr", "fl", "rl", "fr"], 0, [4, 1, 3, 2], [8, 5, 7, 6]))
    assert list(pos) == [1, 2, 3, 4] and list(vel) == [5, 6, 7, 8]
    with pytest.raises(InvalidInput, match="velocity has 3 values"):
        two.read(joint_state(names.CORNERS, 0, [0] * 4, [0] * 3))
    cases = {
        "unknown_names": joint_state(["fl", "fr", "rl", "xx"], 0, effort=[0] * 4),
        "wrong_length": joint_state(names.CORNERS, 0, effort=[0] * 3),
        "not_finite": joint_state(names.CORNERS, 0, effort=[0, math.inf, 0, 0]),
    }
    cases["unknown_names_dup"] = joint_state(["fl", "fl", "rl", "rr"], 0, effort=[0] * 4)
    cases["not_finite_nan"] = joint_state(["rr", "fl", "rl", "fr"], 0, effort=[0, 0, math.nan, 0])
    for reason, msg in cases.items():
        with pytest.raises(InvalidInput) as err:
            r.read(msg)
        assert reason.startswith(err.value.reason)


def test_road_buffer_steps_and_grid():
    assert RoadBuffer.step_of(7 * names.DT_NS) == 7
    assert RoadBuffer.step_of(7 * names.DT_NS + 1) is None
    b = RoadBuffer()
    b.add_posts(3, np.ones(4), np.zeros(4))
    assert b.get(3) is None and b.missing(3) == ["steering"]
    b.add_steering(3, 0.1)
    road = b.get(3)
    assert road.steering == 0.1 and list(road.z) == [1.0] * 4
    b.discard(3)
    assert not b.has(3) and b.missing(3) == ["posts", "steering"]


def test_imu_covariance_is_the_model_noise_variance():
    cov = imu_covariance(0.2)
    assert set(cov) == set(IMUS)
    c = cov["b_pillar"]
    assert np.allclose(np.reshape(c["linear_acceleration"], (3, 3)),
                       np.eye(3) * (0.2 * NOISE_SCALE["acc"]) ** 2)
    assert np.allclose(np.reshape(c["angular_velocity"], (3, 3)),
                       np.eye(3) * (0.2 * NOISE_SCALE["gyro"]) ** 2)
    assert not np.any(c["orientation"])
