"""The offline twin of the node graph (no rclpy): closed-loop runs in process, with the
graph's lockstep protocol and its cores, evaluated by comfort_eval.

    from cabrig_study.engine import Case, simulate
    runs = simulate([Case("less", "skyhook_semi_c5", seed=1, duration=20.0),
                     Case("less", "lqr_q10", seed=1, gains={"q_scale": 15.0})])
    runs[0]["av"]     # the record `comfort_eval report --json` gives for the graph's bag

A case gives the same recorded signals and the same record as `scripts/rig.sh` in lockstep
with the same settings (tests/study/test_engine_equivalence.py). docs/study.md#offline-twin.
"""

from .case import Case
from .run import simulate

__all__ = ["Case", "simulate"]
