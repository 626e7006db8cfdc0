"""damper_mux: forwards the active controller's command to the dampers; live switching.

A thin ROS adapter around `cab_controller.mux.DamperMux` (topics, parameters, wall-clock
watchdog, diagnostics). Keeps the per-message work small: states and commands are taken raw;
a command's stamp is read from its bytes and judged (`DamperMux.admit`) before the message is
decoded, so a flood of implausible ones costs a few microseconds each and cannot push the
valid commands out of the subscription's history (flood resistance, issue 14).
"""

import re
import struct
import time

from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cabrig_common import names, qos
from cabrig_common.cdr import JointStateCdr, MalformedCdr, leading_stamp, stamp_bytes
from cabrig_common.diagnostics import ERROR, OK, WARN, Diagnostics
from cabrig_common.msgs import InvalidMessage, read_joint_state
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import ConfigError, Param, ParamSet, in_range, one_of
from cabrig_common.plausibility import Implausible, check_stamp, check_values

from . import mux as core
from .mux import SHAPES, DamperMux
from .nodes import ControllerNode
from .presets import PRESETS

HELP = """damper_mux: forwards one controller's command to /cab/damper/command, switches live.

Subscribes /cab/controllers/<name>/command (sensor_msgs/JointState, fl fr rl rr, effort N) of
every controller in `controllers`, /cab/suspension/state (step boundaries) and
/cab/controller/select (std_msgs/String: `name`, or `name@T` = at sim time T s). Publishes
/cab/damper/command (same layout and stamp), /cab/controller/active (latched), /diagnostics.
A switch happens at a step boundary and cross-fades over crossfade_time; an unknown or not
running controller is refused. A silent (lockstep: command_timeout wall s after the state;
realtime: stale_after) or invalid active controller is replaced by `fallback`.

hosted: controllers (of `controllers`, by preset name) run in the mux's process: each is the
controller node of its preset (the same node name, parameters, /diagnostics and command topic
as the standalone node: `ros2 param set /<preset> ...` and parameter files work alike), but
the mux hands it each state it receives and takes its command without a topic hop; its
command still goes out on /cab/controllers/<preset>/command (recorded).

usage: damper_mux [--ros-args -p controllers:="[passive, skyhook_active_c20]"
                   -p hosted:="[passive, skyhook_active_c20]"
                   -p initial:=NAME -p fallback:=passive -p crossfade_time:=0.05
                   -p crossfade_shape:=smooth|linear -p command_timeout:=0.1
                   -p stale_after:=0.01 -p mode:=lockstep|realtime -p startup_wait:=20.0]
"""
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*$")
_CORNERS = list(names.CORNERS)
_EFFORT = struct.Struct("<4d")
_LEVEL = {core.OK: OK, core.WARN: WARN, core.ERROR: ERROR}  # the core's ints -> DiagnosticStatus


def check_controllers(v) -> str | None:
    if not isinstance(v, list) or not v or not all(isinstance(n, str) for n in v):
        return f"must be a non-empty list of controller node names, got {v!r}"
    bad = [n for n in v if not _NAME.match(n)]
    if bad:
        return f"not valid node names: {bad}"
    if len(set(v)) != len(v):
        return f"names repeat: {v}"
    return None


def raw_stamp_ns(data: bytes) -> int:
    """header.stamp (ns) of a CDR-serialised message that starts with a std_msgs/Header;
    raises Implausible for a message too short to hold one or a stamp that is no time."""
    try:
        sec, nanosec = leading_stamp(data)
    except MalformedCdr as exc:
        raise Implausible("malformed", str(exc)) from None
    return check_stamp(sec, nanosec)


def read_effort(msg: JointState):
    """(effort ordered fl fr rl rr, '') or (None, why it is invalid: names, lengths, values
    not finite or beyond plausibility.LIMITS['force'])."""
    eff = msg.effort
    try:
        if msg.name != _CORNERS or len(eff) != 4:
            eff = read_joint_state(msg, names.CORNERS, ("effort",))["effort"].tolist()
    except InvalidMessage as exc:
        return None, str(exc)
    return checked_effort(eff)  # the usual case, no copies


def checked_effort(eff):
    """(eff, '') when every force is finite and within plausibility.LIMITS['force'], else
    (None, why)."""
    try:
        check_values("force", eff, "effort")
    except Implausible as exc:
        return None, str(exc)
    return eff, ""


def check_hosted(v) -> str | None:
    if not isinstance(v, list) or not all(isinstance(n, str) for n in v):
        return f"must be a list of controller presets, got {v!r}"
    bad = [n for n in v if n not in PRESETS]
    if bad:
        return f"not controller presets: {bad}"
    return None if len(set(v)) == len(v) else f"names repeat: {v}"


class MuxNode(CabrigNode):
    def __init__(self):
        super().__init__("damper_mux")
        fixed = ParamSet(self, [
            Param("controllers", ["passive"], "controller node names the mux can switch "
                  "between; it subscribes /cab/controllers/<name>/command of each",
                  check_controllers, read_only=True),
            Param("initial", "", "first active controller ('' = the first of controllers)",
                  read_only=True),
            Param("hosted", [""], "controllers (presets of `controllers`) run in this process "
                  "('' = none)", lambda v: check_hosted([n for n in v if n]), read_only=True),
            Param("mode", "lockstep", "lockstep (event-driven on stamps) or realtime",
                  one_of(("lockstep", "realtime")), read_only=True),
            Param("startup_wait", 20.0, "lockstep: wall s to wait at start for every listed "
                  "controller's publisher before offering /cab/damper/command (the "
                  "plant starts when it sees it); also how long after becoming active a "
                  "controller that has never answered may take for its first command",
                  in_range(0.0, 600.0), read_only=True),
        ]).values
        controllers = fixed["controllers"]
        hosted = [n for n in fixed["hosted"] if n]
        stray = [n for n in hosted if n not in controllers]
        if stray:
            raise ConfigError(f"hosted: {stray} not in controllers {controllers}")
        self.params = ParamSet(self, [
            Param("fallback", "passive", "controller used when the active one fails",
                  one_of(controllers)),
            Param("crossfade_time", 0.05, "s, duration of the blend after a switch (0: none)",
                  in_range(0.0, 10.0)),
            Param("crossfade_shape", "smooth", "blend weight over the fade: smooth "
                  "(3f^2 - 2f^3) or linear", one_of(SHAPES)),
            Param("command_timeout", 0.1, "lockstep: wall s to wait for the active controller's "
                  "command after a state before falling back", in_range(1e-3, 60.0)),
            Param("stale_after", 0.01, "realtime: wall s after which the active controller's "
                  "newest command is stale (fall back); also how far ahead of the wall clock a "
                  "state's or command's stamp may be", in_range(1e-3, 1.0)),
        ], on_change=self._changed).values
        initial = fixed["initial"] or controllers[0]
        if initial not in controllers:
            raise ConfigError(f"initial: {initial!r} is not in controllers {controllers}")
        self.realtime = fixed["mode"] == "realtime"
        self.diag = Diagnostics(self)
        self.diag.set("mode", fixed["mode"])
        self.diag.set("controllers", ",".join(controllers))
        self.diag.set("fallback", self.params["fallback"])
        self._out = JointStateCdr("", _CORNERS, ("effort",))
        self._out_effort = self._out.values["effort"]
        # hosted controllers: the controller nodes of their presets, spun by this process
        self.hosted = [ControllerNode(PRESETS[n].family, [], hosted=n) for n in hosted]
        self.companions = list(self.hosted)
        self._cmd_pub = None
        self._active_pub = self.create_publisher(String, names.CONTROLLER_ACTIVE, qos.LATCHED)
        p = self.params
        self.mux = DamperMux(
            controllers, initial, p["fallback"], crossfade_time=p["crossfade_time"],
            shape=p["crossfade_shape"], command_timeout=p["command_timeout"],
            stale_after=p["stale_after"], realtime=self.realtime,
            first_command_timeout=fixed["startup_wait"], forward=self._forward,
            announce=self._announce, report=self._report, has_publisher=self._has_publisher,
            stamp_clock=time.time_ns)
        for name in [n for n in controllers if n not in hosted]:
            self.create_subscription(JointState, names.controller_command_topic(name),
                                     lambda data, n=name: self._on_command(n, data), qos.STREAM,
                                     raw=True)
        self.create_subscription(JointState, names.STATE, self._on_state, qos.STREAM, raw=True)
        self.create_subscription(String, names.CONTROLLER_SELECT, self._on_select, qos.EVENTS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._input_rates, clock=self._steady)
        self._timer = None
        self._make_timer()
        self._startup_deadline = time.monotonic() + fixed["startup_wait"]
        if self.realtime or fixed["startup_wait"] == 0:
            self._offer_command()
        self.mux.start(time.monotonic())

    # ---- ROS callbacks (the hot path: state and commands) ------------------------------
    def _on_state(self, data: bytes) -> None:
        now = time.monotonic()
        try:
            stamp = raw_stamp_ns(data)
        except Implausible as exc:
            self.mux.inputs.got("state")
            self.mux.refuse_input("state", exc)
        else:
            self.mux.state(stamp, now)
        if self.hosted:
            self._answer_hosted(data, now)

    def _answer_hosted(self, data: bytes, now: float) -> None:
        """The hosted controllers answer the state as their own nodes would (answer.py; every
        state, judged on this node's clock); the mux takes each command at once, then they
        publish it."""
        now_ns = self.get_clock().now().nanoseconds
        answers = [(c, c.answer(data, now_ns)) for c in self.hosted]
        for c, a in answers:
            if a is not None:
                self.mux.command(c.preset, a.stamp_ns, *checked_effort(a.forces), now)
        for c, a in answers:
            if a is not None:
                c.pub.publish(a.data)

    def _on_command(self, name: str, data: bytes) -> None:
        now = time.monotonic()
        try:
            stamp = raw_stamp_ns(data)
        except Implausible as exc:
            self.mux.inputs.got(name)
            return self.mux.refuse_input(name, exc)
        if not self.mux.admit(name, stamp, now):
            return
        try:
            msg = deserialize_message(data, JointState)
        except Exception as exc:  # bytes that are not a JointState
            return self.mux.refuse_input(name, Implausible("malformed", str(exc)[:100]))
        effort, problem = read_effort(msg)
        self.mux.command(name, stamp, effort, problem, now, admitted=True)

    def _input_rates(self) -> None:
        self.diag.values.update(self.mux.inputs.values())

    def _on_select(self, msg: String) -> None:
        self.mux.select(msg.data, time.monotonic())

    def _tick(self) -> None:
        if self._cmd_pub is None:
            self._try_offer_command()
        self.mux.tick(time.monotonic())
        self.diag.values.update(self.mux.stats)

    # ---- what DamperMux calls -----------------------------------------------------------
    def _forward(self, stamp: int, effort) -> None:
        if self._cmd_pub is None:
            return  # not offered yet: no plant steps on it
        m = self._out
        m.parts[m.stamp] = stamp_bytes(stamp)
        m.parts[self._out_effort] = _EFFORT.pack(*effort)
        self._cmd_pub.publish(m.data())

    def _announce(self, name: str) -> None:
        self._active_pub.publish(String(data=name))
        self.diag.set("active", name)
        self.get_logger().info(f"active controller: {name}")

    def _report(self, level: int, message: str, **values) -> None:
        self.diag.values.update(self.mux.stats)
        level = _LEVEL[level]
        if level == OK:
            self.diag.values.update(values)
            self.diag.status(OK, message)
            self.get_logger().info(message)
            self.diag.publish()
        else:
            self.diag.problem(level, message, **values)
        self.diag.values.pop("refused", None)  # an event, not a lasting value

    def _has_publisher(self, name: str) -> bool:
        if any(c.preset == name for c in self.hosted):
            return True
        return self.count_publishers(names.controller_command_topic(name)) > 0

    # ---- set-up -----------------------------------------------------------------------
    def _try_offer_command(self) -> None:
        # Every candidate is hot standby: a run starts once all of them are connected, so a
        # scheduled switch never finds its target "not running" only because discovery was slow.
        missing = sorted(n for n in self.mux.controllers if not self._has_publisher(n))
        if missing and time.monotonic() < self._startup_deadline:
            return
        if missing:
            self._report(core.WARN, f"no publisher of controller(s) {', '.join(missing)} within "
                               "startup_wait: offering /cab/damper/command anyway")
        self._offer_command()

    def _offer_command(self) -> None:
        self._cmd_pub = self.create_publisher(JointState, names.DAMPER_COMMAND, qos.STREAM)

    def _make_timer(self) -> None:
        p = self.params
        limit = p["stale_after"] if self.realtime else p["command_timeout"]
        period = min(0.05, max(0.002, limit / 2 if self.realtime else limit / 4))
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(period, self._tick, clock=self._steady)

    def _changed(self, accepted: dict) -> None:
        m = self.mux
        m.fallback = self.params["fallback"]
        m.crossfade_time = self.params["crossfade_time"]
        m.shape = self.params["crossfade_shape"]
        m.command_timeout = self.params["command_timeout"]
        m.stale_after = self.params["stale_after"]
        if {"command_timeout", "stale_after"} & accepted.keys():
            self._make_timer()
        self.diag.set("fallback", m.fallback)


main = main_for(MuxNode, HELP)
