"""controller_select: ask damper_mux to switch controllers, now or on a schedule, and wait.

Each request is confirmed by /cab/controller/active (latched) or refused on /diagnostics by the
mux (a status of node `mux` with the key `refused`). With use_sim_time a scheduled entry
`T:NAME` is sent as `NAME@T` as soon as the previous one is settled, so the mux switches on the
first step stamped >= T s: the switch step does not depend on wall-clock timing. Without sim
time, T is wall seconds since this tool started and NAME is sent at T.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from std_msgs.msg import String

from cabrig_common import names, qos
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import ConfigError, Param, ParamSet, duration, integer

HELP = """controller_select: switch the damper_mux's active controller and wait for it.

usage: controller_select --ros-args -p name:=lqr_q10
       controller_select --ros-args -p use_sim_time:=true \\
                         -p schedule:="['5.0:lqr_q10', '12.0:passive']"
  name       controller to select now
  schedule   list of 'T:NAME', T in s of sim time (use_sim_time:=true, lockstep; the switch
             happens on the first step stamped >= T) or wall s since start (realtime)
  mux        node name of the damper_mux (default damper_mux; its /diagnostics carry refusals)
  timeout    wall s to wait for the mux, and for each confirmation once it is due (default 10)
  subscribers  matched subscribers of /cab/controller/select to wait for first (default 1;
             2 when a recorder should store every request)
Exit 0 when every switch was confirmed, 1 when one was refused or not confirmed, 2 on bad
parameters.
"""


def parse_schedule(entries) -> list[tuple[float, str]]:
    """['5.0:lqr_q10', ...] -> [(5.0, 'lqr_q10'), ...]; raises ConfigError on a bad entry."""
    out = []
    for e in entries:
        t, sep, name = e.partition(":")
        try:
            t = float(t)
        except ValueError:
            t = float("nan")
        if not sep or not name.strip() or not t >= 0 or t == float("inf"):
            raise ConfigError(f"schedule entry {e!r}: expected 'T:NAME' with T >= 0 s")
        if out and t < out[-1][0]:
            raise ConfigError(f"schedule entry {e!r}: times must not decrease")
        out.append((t, name.strip()))
    return out


class SelectNode(CabrigNode):
    def __init__(self):
        super().__init__("controller_select")
        p = ParamSet(self, [
            Param("name", "", "controller to select at once", read_only=True),
            Param("mux", "damper_mux", "node name of the damper_mux", read_only=True),
            Param("timeout", 10.0, "wall s to wait for the mux and for each confirmation",
                  duration(3600.0, 1e-3), read_only=True),
            Param("subscribers", 1, "matched subscribers of the select topic to wait for before "
                  "the first request (2 with a recorder, so the bag holds every request)",
                  integer(1, 100), read_only=True),
        ]).values
        sched = self.declare_parameter(
            "schedule", Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description="list of 'T:NAME' (T s of sim time with "
                                "use_sim_time, else wall s since start)", read_only=True)).value
        if bool(p["name"]) == bool(sched):
            raise ConfigError("give exactly one of name:=NAME or schedule:=\"['T:NAME', ...]\"")
        self.entries = [(None, p["name"])] if p["name"] else parse_schedule(sched)
        self.sim = self.get_parameter("use_sim_time").value
        self.mux, self.timeout, self.subscribers = p["mux"], p["timeout"], p["subscribers"]
        self.pub = self.create_publisher(String, names.CONTROLLER_SELECT, qos.EVENTS)
        self.create_subscription(String, names.CONTROLLER_ACTIVE, self._on_active, qos.LATCHED)
        self.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.EVENTS)
        self.active = None
        self.refusal = None  # message of a refusal of the current request
        self.current = None  # (T, name) sent, waiting for its outcome
        self.sent_wall = 0.0
        self.failed = False
        self.start = time.monotonic()
        self.matched_since = None  # since when the mux and the subscribers are matched
        self.create_timer(0.005, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_active(self, msg: String) -> None:
        self.active = msg.data

    def _on_diag(self, msg: DiagnosticArray) -> None:
        if self.current is None:
            return
        for st in msg.status:
            if st.name != self.mux:
                continue
            for kv in st.values:
                if kv.key == "refused" and kv.value == self.current[1]:
                    self.refusal = st.message

    def _tick(self) -> None:
        now = time.monotonic()
        if self.current is None:
            if not self.entries:
                return self.finish(1 if self.failed else 0)
            if self.active is None or self.pub.get_subscription_count() < self.subscribers:
                self.matched_since = None
                if now - self.start > self.timeout:
                    print(f"error: no damper_mux found within {self.timeout:g} s", flush=True)
                    self.finish(1)
                return
            self.matched_since = self.matched_since or now
            if now - self.matched_since < qos.MATCH_SETTLE_S:
                return  # the mux's side of the match may not be complete yet
            t, name = self.entries[0]
            if t is not None and not self.sim and now - self.start < t:
                return
            self.entries.pop(0)
            self.current, self.refusal, self.sent_wall = (t, name), None, now
            self.pub.publish(String(data=name if t is None or not self.sim else f"{name}@{t:g}"))
            return
        t, name = self.current
        if self.refusal is not None:
            print(f"refused: {self.refusal}", flush=True)
            self.failed, self.current = True, None
        elif self.active == name:
            when = "" if t is None else f" (scheduled at t = {t:g} s)"
            print(f"active: {name}{when}", flush=True)
            self.current = None
        elif self._overdue(t, now):
            print(f"error: {name} not confirmed within {self.timeout:g} s (active: {self.active})",
                  flush=True)
            self.failed, self.current = True, None

    def _overdue(self, t, now) -> bool:
        if t is not None and self.sim:
            if self.get_clock().now().nanoseconds < t * 1e9:
                self.sent_wall = now  # not due yet: the wait starts when sim time reaches T
                return False
        return now - self.sent_wall > self.timeout


main = main_for(SelectNode, HELP)
