"""The offline twin against the node graph: the same case through scripts/rig.sh (lockstep, every
node its own process) and through cabrig_study.engine.simulate gives the same recorded signals,
topic by topic and step by step (relative difference <= 1e-9), and the same comfort_eval record
(every number to 1e-9). Also for the bag the engine writes: `comfort_eval`'s evaluate_bag of it
is the engine's own record, and its signals are the graph's."""

import math
import subprocess

import numpy as np
import pytest
from conftest import REPO

from cabrig_common import names as N
from cabrig_study.engine import Case, simulate
from comfort_eval.bag import BagReader
from comfort_eval.evaluate import evaluate_bag

pytestmark = pytest.mark.graph
DURATION = 2.0
RTOL = 1e-9
CASES = {
    "passive": Case("less", "passive", seed=2, duration=DURATION),
    "semi": Case("badly", "skyhook_semi_c5", seed=1, duration=DURATION),
    "modal": Case("less", "modal_active_h100_r50_p100", seed=1, duration=DURATION),
    "lqr": Case("badly", "lqr_q10", seed=3, duration=DURATION),
    # 2 s of sim time between the switches: controller_select sends the second request only
    # once the first is confirmed, and the mux holds one timed request (README, known limits)
    "switch": Case("less", "passive", seed=1, duration=4.0,
                   controllers=("skyhook_active_c20", "lqr_q10"),
                   switches=((1.0, "skyhook_active_c20"), (3.0, "lqr_q10"))),
}
FIELDS = {"sensor_msgs/msg/JointState": ("position", "velocity", "effort"),
          "sensor_msgs/msg/Imu": ("orientation", "angular_velocity", "linear_acceleration")}


def rig_args(case: Case, bag) -> list[str]:
    args = [str(REPO / "scripts" / "rig.sh"), "--scenario", case.scenario, "--duration",
            f"{case.duration_s:g}", "--seed", str(case.seed), "--quiet", "--bag", str(bag)]
    for c in case.candidates:
        args += ["--controller", c]
    for t, name in case.switches:
        args += ["--switch", f"{t:g}:{name}"]
    return args


def _vector(v) -> list:
    if hasattr(v, "w"):
        return [v.x, v.y, v.z, v.w]
    if hasattr(v, "x"):
        return [v.x, v.y, v.z]
    return list(v)


def signals(bag, steps: int) -> dict:
    """{(topic, field): (steps + 1, n) array} of the stamped topics, by stamp k DT_NS."""
    reader = BagReader(bag)
    out = {}
    topics = [t for t, ty in reader.topics.items() if ty in FIELDS]
    for topic, _, msg in reader.messages(topics):
        k, rest = divmod(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, N.DT_NS)
        assert rest == 0
        if k > steps:
            continue   # the road rig's look-ahead beyond the end
        for f in FIELDS[reader.topics[topic]]:
            v = _vector(getattr(msg, f))
            if len(v):
                out.setdefault((topic, f), {})[k] = v
    return {key: np.array([d[k] for k in range(steps + 1)]) for key, d in out.items()
            if len(d) == steps + 1 or pytest.fail(f"{key}: {len(d)} of {steps + 1} steps")}


def assert_same_signals(got: dict, want: dict):
    assert set(got) == set(want)
    for key, w in want.items():
        g = got[key]
        scale = np.maximum(np.abs(w), 1e-300)
        diff = np.abs(g - w)
        worst = np.unravel_index(np.argmax(diff / scale), diff.shape)
        ok = (diff <= RTOL * scale) | (diff < 1e-300)
        assert ok.all(), (f"{key} differs at step {worst[0]}: {g[worst]!r} vs {w[worst]!r}, "
                          f"{int((~ok).sum())} values")


def assert_same_record(got, want, path="run"):
    if isinstance(want, dict):
        assert set(got) == set(want), path
        for k in want:
            if k != "bag":
                assert_same_record(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, list):
        assert len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_same_record(g, w, f"{path}[{i}]")
    elif isinstance(want, float) and isinstance(got, float):
        same = math.isclose(got, want, rel_tol=RTOL, abs_tol=1e-12)
        assert same or (math.isnan(got) and math.isnan(want)), f"{path}: {got} vs {want}"
    else:
        assert got == want, f"{path}: {got!r} vs {want!r}"


@pytest.mark.parametrize("key", list(CASES))
def test_engine_is_the_graph(key, ros_domain, tmp_path):
    case = CASES[key]
    graph_bag = tmp_path / "graph"
    p = subprocess.run(rig_args(case, graph_bag), capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    (twin,) = simulate([case], bag_dir=tmp_path / "twin", progress=False)
    graph = evaluate_bag(graph_bag)
    assert_same_record(twin, graph)
    twin_bag = tmp_path / "twin" / case.label
    assert twin["bag"] == str(twin_bag)
    assert_same_record(evaluate_bag(twin_bag), graph)
    want = signals(graph_bag, case.steps)
    assert_same_signals(signals(twin_bag, case.steps), want)
    if key == "switch":
        assert [s["controller"] for s in graph["segments"]] == [
            "passive", "skyhook_active_c20", "lqr_q10"]
        assert [s["start_s"] for s in graph["segments"]] == pytest.approx([0.0, 1.0, 3.0])
