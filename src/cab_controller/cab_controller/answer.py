"""A controller's answer to one suspension state (no rclpy): decode, check, law, command bytes.

The core of every controller, standalone (`nodes.ControllerNode` subscribed to the state) or
hosted in damper_mux's process (the mux hands it the state it received): both decode the
state's CDR bytes with `cabrig_common.cdr.JointStateParser`, check names, lengths and values
(`msgs.read_joint_state`, `plausibility.check_values`), judge the stamp against the node's clock
(`plausibility.ClockGate`; sim time in lockstep), reset the law's filters on a new run, and
answer with the law's forces stamped like the state, as the CDR bytes of the command
(sensor_msgs/JointState `fl fr rl rr`, effort N). So a hosted law sees exactly what a standalone
node sees.
"""

from dataclasses import dataclass

import numpy as np

from cabrig_common import names
from cabrig_common.cdr import JointStateCdr, JointStateParser, MalformedCdr, stamp_bytes
from cabrig_common.msgs import InvalidMessage, read_joint_state
from cabrig_common.plausibility import ClockGate, Implausible, check_values


class Unanswered(ValueError):
    """A state the controller does not answer: `key` is the /diagnostics counter
    (rejected_states, nonfinite_commands), `kind` the reason (a counter key suffix, or None)."""

    def __init__(self, key: str, text: str, kind: str | None = None):
        super().__init__(text)
        self.key, self.kind = key, kind


@dataclass(frozen=True)
class Answer:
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

    def answer(self, raw, now_ns: int) -> Answer:
        """The answer to the state in the CDR bytes `raw`, judged at `now_ns` (the node's
        clock); raises Unanswered."""
        law = self.law
        try:
            msg = self._parse(raw)
            fields = ("velocity", "position") if law.uses_stroke else ("velocity",)
            state = read_joint_state(msg, names.STATE_NAMES, fields)
            v = state["velocity"]
            check_values("velocity", v)
            stroke = None
            if law.uses_stroke:
                check_values("position", state["position"])
                stroke = state["position"][:4] - state["position"][4:]
            new_run = self.gate.check(msg.stamp_ns, now_ns)
        except MalformedCdr as exc:
            raise Unanswered("rejected_states", f"state not answered: {exc}", "malformed") from None
        except (InvalidMessage, Implausible) as exc:
            raise Unanswered("rejected_states", f"state not answered: {exc}",
                             getattr(exc, "reason", None)) from None
        if new_run:  # time went back (a new run): start the filters afresh
            law.reset()
        forces = law.control(v[:4], v[4:], stroke)
        if not np.all(np.isfinite(forces)):
            raise Unanswered("nonfinite_commands",
                             f"law gave non-finite forces {forces.tolist()}")
        m = self._cmd
        m.parts[m.stamp] = stamp_bytes(msg.stamp_ns)
        m.parts[m.values["effort"]] = np.asarray(forces, dtype="<f8").tobytes()
        return Answer(msg.stamp_ns, forces.tolist(), m.data(), new_run)
