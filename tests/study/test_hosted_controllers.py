"""rig.sh's composed processes against processes of their own: controllers hosted in
damper_mux's process and the recorder composed with the plant (the defaults) against
--standalone-controllers and against --standalone-recorder: the same bag, every recorded
signal equal to the last bit (the controllers' command topics too), the same comfort_eval
record. A live switch to LQR (a law with memory) runs with the active and the standby law
hosted together."""

import subprocess

import numpy as np
import pytest
from test_engine_equivalence import assert_same_record, rig_args, signals

from cabrig_study.engine import Case
from comfort_eval.evaluate import evaluate_bag

pytestmark = pytest.mark.graph
CASE = Case("badly", "skyhook_semi_c5", seed=2, duration=2.0, controllers=("lqr_q10",),
            switches=((1.0, "lqr_q10"),))


def test_hosted_controllers_and_recorder_record_what_standalone_ones_do(ros_domain, tmp_path):
    bags = {}
    for mode, extra in (("hosted", []), ("standalone", ["--standalone-controllers"]),
                        ("recorder", ["--standalone-recorder"])):
        bags[mode] = tmp_path / mode
        p = subprocess.run(rig_args(CASE, bags[mode]) + extra, capture_output=True, text=True,
                           timeout=400)
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    logs = {m: {f.stem for f in (bags[m] / "logs").glob("*.log")} for m in bags}
    assert "lqr_q10" in logs["standalone"] and "lqr_q10" not in logs["hosted"]
    assert "recorder" in logs["recorder"] and "recorder" not in logs["hosted"]
    got = signals(bags["hosted"], CASE.steps)
    assert ("/cab/controllers/lqr_q10/command", "effort") in got
    hosted = evaluate_bag(bags["hosted"])
    for mode in ("standalone", "recorder"):
        want = signals(bags[mode], CASE.steps)
        assert set(got) == set(want), mode
        for key in want:
            assert np.array_equal(got[key], want[key]), (mode, key)
        assert_same_record(hosted, evaluate_bag(bags[mode]))
    assert [s["controller"] for s in hosted["segments"]] == ["skyhook_semi_c5", "lqr_q10"]
