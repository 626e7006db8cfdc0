"""cabrig_common: message checks, validated parameters, the vehicle file, the node runner."""

import math
import os
import subprocess
import sys

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from cabrig_common import names
from cabrig_common.msgs import InvalidMessage, from_ns, joint_state, read_joint_state, to_ns
from cabrig_common.params import ConfigError, Param, ParamSet, in_range, one_of, positive
from cabrig_common.vehicle import default_vehicle_path, load_vehicle


def test_stamps_round_trip_exactly():
    for k in (0, 1, 399, 400, 8000, 10**7):
        ns = k * names.DT_NS
        assert to_ns(from_ns(ns)) == ns
    assert names.DT_NS * names.RATE_HZ == 1_000_000_000


def test_read_joint_state_reorders_and_validates():
    msg = joint_state(["rr", "fl", "rl", "fr"], 5, effort=[4.0, 1.0, 3.0, 2.0])
    out = read_joint_state(msg, names.CORNERS, ["effort"])
    assert out["effort"].tolist() == [1.0, 2.0, 3.0, 4.0]
    bad = {
        "unknown": joint_state(["fl", "fr", "rl", "xx"], 0, effort=[0, 0, 0, 0]),
        "short": joint_state(names.CORNERS, 0, effort=[0, 0, 0]),
        "nan": joint_state(names.CORNERS, 0, effort=[0, math.nan, 0, 0]),
        "inf": joint_state(names.CORNERS, 0, effort=[0, 0, math.inf, 0]),
        "duplicate": joint_state(["fl", "fl", "rl", "rr"], 0, effort=[0, 0, 0, 0]),
        "missing field": joint_state(names.CORNERS, 0),
    }
    for why, m in bad.items():
        with pytest.raises(InvalidMessage):
            read_joint_state(m, names.CORNERS, ["effort"])
            pytest.fail(why)


@pytest.fixture
def node(ros_domain):
    ctx = Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node("params_test", context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


SPEC = [
    Param("c_sky", 20000.0, "skyhook damping, N s/m", positive),
    Param("v0", 0.01, "no-jerk velocity, m/s", in_range(0.0, 1.0)),
    Param("mode", "lockstep", "time mode", one_of(["lockstep", "realtime"]), read_only=True),
]


def test_paramset_refuses_bad_live_changes_and_keeps_old_value(node):
    changes = []
    ps = ParamSet(node, SPEC, on_change=changes.append)
    assert ps.values == {"c_sky": 20000.0, "v0": 0.01, "mode": "lockstep"}
    for bad in (-1.0, math.nan, "fast"):
        res = node.set_parameters([Parameter("c_sky", value=bad)])[0]
        assert not res.successful and res.reason
    assert ps.values["c_sky"] == 20000.0
    assert not node.set_parameters([Parameter("mode", value="realtime")])[0].successful
    assert node.set_parameters([Parameter("c_sky", value=5000)])[0].successful  # int -> float ok
    assert ps.values["c_sky"] == 5000.0 and changes == [{"c_sky": 5000.0}]
    assert isinstance(ps.values["c_sky"], float)


def test_paramset_start_errors_list_every_problem(ros_domain):
    ctx = Context()
    rclpy.init(context=ctx, args=["x", "--ros-args", "-p", "c_sky:=-3.0", "-p", "v0:=7.0"])
    n = rclpy.create_node("params_bad", context=ctx)
    try:
        with pytest.raises(ConfigError) as exc:
            ParamSet(n, SPEC)
        assert "c_sky" in str(exc.value) and "v0" in str(exc.value)
    finally:
        n.destroy_node()
        rclpy.shutdown(context=ctx)


def _group_comment(lines, i):
    """A comment block documents the group (the parent key) that line i belongs to."""
    j = i - 1
    while j >= 0 and not lines[j].startswith("#") and not lines[j].endswith(":"):
        j -= 1
    if j >= 0 and lines[j].endswith(":"):
        j -= 1
    return j >= 0 and lines[j].startswith("#")


def test_vehicle_file_is_a_ros_params_file_with_units_and_sources():
    flat = load_vehicle()
    for key in ("cab.m_c", "cab.l_f", "cab.l_r", "cab.w_f", "cab.w_r", "cab.k_f", "cab.k_r"):
        assert isinstance(flat[key], float) and flat[key] > 0
    lines = [line.strip() for line in default_vehicle_path().read_text().splitlines()]
    for i, s in enumerate(lines):
        if s and not s.startswith("#") and ":" in s and not s.endswith(":") and "ros__" not in s:
            assert "#" in s or _group_comment(lines, i), f"value without unit/source: {s}"
    with pytest.raises(ValueError, match="not a cabrig vehicle"):
        load_vehicle(__file__)


def test_node_runner_help_and_config_error(tmp_path, ros_domain):
    script = tmp_path / "n.py"
    script.write_text(
        "import gc\n"
        "from cabrig_common.node_runner import CabrigNode, main_for\n"
        "from cabrig_common.params import Param, ParamSet, positive\n"
        "class N(CabrigNode):\n"
        "    def __init__(self):\n"
        "        super().__init__('n')\n"
        "        ParamSet(self, [Param('gain', 1.0, 'gain', positive)])\n"
        "        self.create_timer(0.05, lambda: self.finish(3 if gc.get_freeze_count() > 10_000 "
        "else 4))\n"
        "main_for(N, 'usage: n [--ros-args ...]')()\n"
    )

    def run(*args, **env):
        cmd = [sys.executable, str(script), *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=60,
                              env=dict(os.environ, **env))

    r = run("--help")
    assert r.returncode == 0 and "usage: n" in r.stdout
    r = run("--ros-args", "-p", "gain:=-2.0")
    assert r.returncode == 2 and "gain" in r.stderr
    assert run().returncode == 3  # finish(code) ends the process with that code; the heap of
    # the imports and the node was frozen (out of the collector's reach) before the spin
    r = run(CABRIG_DDS_PROFILE="wan")
    assert r.returncode == 2 and "error: CABRIG_DDS_PROFILE='wan'; valid: loopback" in r.stderr


def test_passive_damper_curve_plant_and_controller_agree_beyond_the_table():
    """One curve definition: the plant's passive hardware and the passive law give the same force,
    inside the table and on the continued end slopes."""
    import numpy as np

    from cab_controller.laws import make_law
    from cab_plant.hardware import Hardware
    from cab_plant.params import truck_params
    from cabrig_common.damper_curve import check_curve

    flat = load_vehicle()
    v = np.linspace(-2.5, 2.5, 101)
    law = make_law("passive")
    hw = Hardware([truck_params(flat)], "passive")
    for side, corners in (("front", slice(0, 2)), ("rear", slice(2, 4))):
        table = flat[f"passive_damper.v_{side}"], flat[f"passive_damper.f_{side}"]
        vt, ft = check_curve(side, *table)
        plant = np.array([hw.passive_force(np.full((1, 4), x))[0, corners][0] for x in v])
        ctrl = np.array([law.command(np.full(4, x), np.zeros(4))[corners][0] for x in v])
        assert np.allclose(plant, ctrl, rtol=1e-12, atol=1e-9)
        slope_out = (plant[-1] - plant[-2]) / (v[-1] - v[-2])
        assert slope_out == pytest.approx((ft[-1] - ft[-2]) / (vt[-1] - vt[-2]))
    with pytest.raises(ValueError, match="strictly increasing"):
        check_curve("front", [0.0, 0.0], [1.0, 2.0])
