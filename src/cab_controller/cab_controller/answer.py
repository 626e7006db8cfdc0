"""A controller's answer to one suspension state (no rclpy): decode, check, law, command bytes.

The core of every controller, standalone (`nodes.ControllerNode` subscribed to the state) or
hosted in damper_mux's process (the mux hands it the state it received): both decode the
state's CDR bytes with `cabrig_common.cdr.JointStateParser`, check names, lengths and values
(`msgs.read_joint_state`, `plausibility.check_values`), judge the stamp against the node's clock
(`plausibility.ClockGate`; sim time in lockstep), reset the law's filters on a new run, and
answer with the law's forces stamped like the state, as the CDR bytes of the command
(sensor_msgs/JointState `fl fr rl rr`, effort N). So a hosted law sees exactly what a standalone
node sees. A state in the usual form (the plant's names in its order, every value within its
limit) skips the checks' sorting and copies; any other goes through them, which name the fault
(the same answer or refusal either way: tests/cab_controller/test_answer.py). It cut damper_mux's
CPU for a state with two hosted controllers by a third (bench: docs/cab_controller.md).
"""

from typing import NamedTuple

import numpy as np

from cabrig_common import names
from cabrig_common.cdr import JointStateCdr, JointStateParser, MalformedCdr, stamp_bytes
from cabrig_common.msgs import InvalidMessage, read_joint_state
from cabrig_common.plausibility import LIMITS, ClockGate, Implausible, check_values

_N = len(names.STATE_NAMES)
_V, _P = LIMITS["velocity"], LIMITS["position"]


class Unanswered(ValueError):
    """A state the controller does not answer: `key` is the /diagnostics counter
    (rejected_states, nonfinite_commands), `kind` the reason (a counter key suffix, or None)."""

    def __init__(self, key: str, text: str, kind: str | None = None):
        super().__init__(text)
        self.key, self.kind = key, kind


class Answer(NamedTuple):
    stamp_ns: int       # the state's stamp, also the command's
    forces: list        # N, fl fr rl rr (+ pushes the cab up)
    data: bytes         # the command's CDR bytes
    new_run: bool       # time went back: the law's filters were reset


class StateAnswerer:
    """Answers the states of one stream with `law` (cab_controller.laws.Law)."""

    def __init__(self, law, stamp_window: float, sim_time: bool):
        self.law = law
        self.gate = ClockGate(stamp_window, sim_time)
        self._parse = JointStateParser()
        self._cmd = JointStateCdr("", names.CORNERS, ("effort",))

    @staticmethod
    def _usual(msg, uses_stroke: bool):
        """(velocities, positions or None) of a state in the usual form (the names in the
        plant's order, every value within its plausibility limit), else (None, None)."""
        v = msg.velocity
        if msg.name != names.STATE_NAMES or len(v) != _N or not all(
                -_V <= x <= _V for x in v):  # False for NaN too
            return None, None
        if not uses_stroke:
            return np.array(v), None
        p = msg.position
        if len(p) != _N or not all(-_P <= x <= _P for x in p):
            return None, None
        return np.array(v), np.array(p)

    @staticmethod
    def _checked(msg, uses_stroke: bool):
        """As `_usual`, for any state: raises InvalidMessage or Implausible naming the fault."""
        fields = ("velocity", "position") if uses_stroke else ("velocity",)
        state = read_joint_state(msg, names.STATE_NAMES, fields)
        check_values("velocity", state["velocity"])
        if uses_stroke:
            check_values("position", state["position"])
        return state["velocity"], state.get("position")

    def answer(self, raw, now_ns: int) -> Answer:
        """The answer to the state in the CDR bytes `raw`, judged at `now_ns` (the node's
        clock); raises Unanswered."""
        law = self.law
        uses_stroke = law.uses_stroke  # a layered law's is a property: ask it once
        try:
            msg = self._parse(raw)
            v, pos = self._usual(msg, uses_stroke)
            if v is None:  # anything unusual: the full checks, which name what is wrong
                v, pos = self._checked(msg, uses_stroke)
            stroke = pos[:4] - pos[4:] if uses_stroke else None
            new_run = self.gate.check(msg.stamp_ns, now_ns)
        except MalformedCdr as exc:
            raise Unanswered("rejected_states", f"state not answered: {exc}", "malformed") from None
        except (InvalidMessage, Implausible) as exc:
            raise Unanswered("rejected_states", f"state not answered: {exc}",
                             getattr(exc, "reason", None)) from None
        if new_run:  # time went back (a new run): start the filters afresh
            law.reset()
        forces = law.control(v[:4], v[4:], stroke)
        if not np.isfinite(forces).all():
            raise Unanswered("nonfinite_commands",
                             f"law gave non-finite forces {forces.tolist()}")
        m = self._cmd
        m.parts[m.stamp] = stamp_bytes(msg.stamp_ns)
        m.parts[m.values["effort"]] = np.asarray(forces, dtype="<f8").tobytes()
        return Answer(msg.stamp_ns, forces.tolist(), m.data(), new_run)
