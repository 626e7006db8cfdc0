"""road_rig_node: drives the four posts and the steering wheel with a scenario of road_rig.

Lockstep (default): samples are stamped k * DT_NS exactly, each published once, in order. As
soon as the plant (the node publishing `/clock`) subscribes to `/road/posts` and
`/driver/steering` and every known subscriber of both (a recorder started earlier, say) is
matched, the node publishes samples 0 ... lookahead_steps; then, on each `/clock` t_k of the
plant, the samples up to k + lookahead_steps. Realtime: a 400 Hz wall timer publishes the
sample of the wall time since the node started, stamped with the wall clock.
"""

import struct
import sys
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from cabrig_common import diagnostics as dg
from cabrig_common import names, qos
from cabrig_common.cdr import JointStateCdr, MalformedCdr, leading_stamp_ns, stamp_bytes
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import ConfigError, Param, ParamSet, in_range, one_of
from cabrig_common.plausibility import Implausible, check_steps
from cabrig_common.vehicle import declare_vehicle, load_vehicle

from .scenarios import SAMPLE_BLOCK, SCENARIOS, build

_F64 = struct.Struct("<d")

VEHICLE_PREFIXES = ("chassis.", "axle_front.")
# Options that come from the node's own parameters or the vehicle description, not per scenario.
NODE_OWN = {"road_length", "wheelbase", "track_width"}

HELP = """road_rig_node: the cabrig four-post road rig (publishes /road/posts, /driver/steering).

usage: road_rig_node [--help] [--ros-args -p scenario:=NAME -p seed:=N ...]

parameters (all read-only while running):
  scenario         scenario name (default less): {scenarios}
  seed             random seed, integer >= 0 (default 0); the same seed gives the same road
  speed            m/s; 0 = the scenario's default (70 km/h comfort and lane change, 40 km/h dip)
  road_length      m, length of the (periodic) random road (default 1000)
  mode             lockstep (default, follows the plant's /clock) or realtime (400 Hz wall timer)
  lookahead_steps  lockstep: samples kept ahead of /clock, 1 ... 150 (default 40)
  and the options of the chosen scenario (e.g. -p depth:=0.08 for long_dip), listed in
  docs/road_rig.md and by `road_export --list`. Vehicle geometry: chassis.a + chassis.b
  (wheelbase) and axle_front.track (track width) from the vehicle description
  (--params-file vehicle.yaml).
"""


def _command_line_params(argv) -> list[str]:
    """Names given with -p/--param NAME:=VALUE in the --ros-args part of argv."""
    out = []
    for flag, arg in zip(argv, argv[1:], strict=False):
        if flag in ("-p", "--param") and ":=" in arg:
            out.append(arg.split(":=", 1)[0])
    return out


def _seed_check(v):
    return None if isinstance(v, int) and v >= 0 else f"must be an integer >= 0, got {v!r}"


def _base_params():
    return [
        Param("scenario", "less", "scenario name", one_of(tuple(SCENARIOS)), True),
        Param("seed", 0, "random seed (integer >= 0)", _seed_check, True),
        Param("speed", 0.0, "m/s, driving speed; 0 = the scenario default", in_range(0.0, 100.0),
              True),
        Param("road_length", 1000.0, "m, road length", in_range(1.0, 1e5), True),
        Param("mode", "lockstep", "lockstep or realtime", one_of(("lockstep", "realtime")), True),
        Param("lookahead_steps", 40, "lockstep: samples published ahead of /clock",
              in_range(1, 150), True),
    ]


def _scenario_params(spec):
    """ROS parameters for the options of `spec` (checked again, all together, by build())."""
    return [Param(o.name, o.default, o.description, None, True)
            for o in spec.options if o.name not in NODE_OWN]


class RoadRigNode(CabrigNode):
    def __init__(self):
        super().__init__("road_rig")
        base = ParamSet(self, _base_params()).values
        spec = SCENARIOS[base["scenario"]]
        own = ParamSet(self, _scenario_params(spec)).values
        vehicle = declare_vehicle(self, VEHICLE_PREFIXES)
        self._refuse_unknown_overrides(spec)
        try:
            self.scenario = build(
                spec.name, seed=base["seed"], speed=base["speed"] or None,
                road_length=base["road_length"],
                wheelbase=float(vehicle["chassis.a"]) + float(vehicle["chassis.b"]),
                track_width=float(vehicle["axle_front.track"]), **own)
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc
        self.mode = base["mode"]
        self.lookahead = base["lookahead_steps"]
        self._pub_posts = self.create_publisher(JointState, names.ROAD_POSTS, qos.STREAM_HISTORY)
        self._pub_steer = self.create_publisher(JointState, names.STEERING, qos.STREAM_HISTORY)
        # published as CDR bytes from templates (cabrig_common.cdr): stamp and values only
        self._posts_msg = JointStateCdr("", names.POST_NAMES, ("position", "velocity"))
        self._steer_msg = JointStateCdr("", names.STEERING_NAMES, ("position",))
        self.diag = dg.Diagnostics(self)
        for key, value in (("scenario", spec.name), ("seed", base["seed"]),
                           ("speed_mps", round(self.scenario.speed, 4)), ("mode", self.mode),
                           ("samples_published", 0), ("lookahead", 0)):
            self.diag.set(key, value)
        self.next_k = 0  # next step index to publish (lockstep)
        self.clock_k = -1  # newest /clock step seen
        self._block_start = None
        self._block = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.mode == "lockstep":
            self.create_subscription(ClockMsg, names.CLOCK, self._on_clock, qos.STREAM,
                                     raw=True)
            self._start_timer = self.create_timer(0.01, self._try_start, clock=steady)
            self.started = False
            self.diag.status(dg.OK, "waiting for the plant (a /clock publisher subscribing "
                                    "to /road/posts and /driver/steering)")
        else:
            self._t0 = time.monotonic()
            self.create_timer(names.DT, self._on_tick, clock=steady)
            self.started = True
            self.diag.status(dg.OK, "realtime: publishing at 400 Hz")
        self.get_logger().info(f"scenario {self.scenario.summary()}; mode {self.mode}")

    def _refuse_unknown_overrides(self, spec) -> None:
        """Refuse `-p NAME:=...` arguments that nothing here reads (a typo must not go
        unnoticed); unknown names from a --params-file (shared by all nodes) are only logged."""
        given = set(getattr(self, "_parameter_overrides", {}))
        known = {p.name for p in _base_params()} | {o.name for o in spec.options}
        known |= set(load_vehicle()) | {"use_sim_time", "start_type_description_service"}
        unknown = sorted(n for n in given - known if not n.startswith("qos_overrides."))
        typed = set(_command_line_params(sys.argv))
        refused = [n for n in unknown if n in typed]
        if refused:
            valid = [p.name for p in _base_params()] + [p.name for p in _scenario_params(spec)]
            raise ConfigError(f"unknown parameter(s) {', '.join(refused)} for scenario "
                              f"{spec.name}; valid: {', '.join(valid)}")
        if unknown:
            self.get_logger().info(f"ignoring parameters not used here: {', '.join(unknown)}")

    # ---- samples -------------------------------------------------------------------------
    def _samples(self, k: int):
        """(z (4,), zdot (4,), steering) of step k, computed a block of steps at a time."""
        start = k - k % SAMPLE_BLOCK
        if start != self._block_start:
            self._block = self.scenario.block(start)
            self._block_start = start
        z, zdot, steer = self._block
        i = k - start
        return z[i], zdot[i], steer[i]

    def _publish(self, stamp_ns: int, z, zdot, steer) -> None:
        stamp = stamp_bytes(stamp_ns)
        m = self._posts_msg
        m.parts[m.stamp] = stamp
        m.parts[m.values["position"]] = np.asarray(z, dtype="<f8").tobytes()
        m.parts[m.values["velocity"]] = np.asarray(zdot, dtype="<f8").tobytes()
        self._pub_posts.publish(m.data())
        m = self._steer_msg
        m.parts[m.stamp] = stamp
        m.parts[m.values["position"]] = _F64.pack(steer)
        self._pub_steer.publish(m.data())
        self.diag.count("samples_published")

    # ---- lockstep ------------------------------------------------------------------------
    def _try_start(self) -> None:
        """Start when the plant (the node that publishes /clock) subscribes to both road topics
        and every subscriber the graph knows of is matched, so that nobody misses sample 0."""
        if self.started:
            return
        topics = (names.ROAD_POSTS, names.STEERING)
        subs = [{(i.node_namespace, i.node_name) for i in self.get_subscriptions_info_by_topic(t)}
                for t in topics]
        clock = {(i.node_namespace, i.node_name)
                 for i in self.get_publishers_info_by_topic(names.CLOCK)}
        if not clock & subs[0] & subs[1]:
            return
        counts = (self._pub_posts.get_subscription_count(),
                  self._pub_steer.get_subscription_count())
        if any(c < len(self.get_subscriptions_info_by_topic(t)) for c, t in zip(counts, topics,
                                                                              strict=True)):
            return  # discovered but not matched yet
        self.started = True
        self._start_timer.cancel()
        self.diag.status(dg.OK, "lockstep: following /clock")
        self.diag.set("subscribers_at_start", counts[0])
        self._publish_until(max(self.clock_k, 0) + self.lookahead)

    def _publish_until(self, k_end: int) -> None:
        while self.next_k <= k_end:
            k = self.next_k
            self._publish(k * names.DT_NS, *self._samples(k))
            self.next_k = k + 1
        self.diag.set("lookahead", self.next_k - 1 - self.clock_k)

    def _on_clock(self, raw: bytes) -> None:
        try:  # issue 14: the plant cannot be past the samples it was given
            ns = leading_stamp_ns(raw)
            check_steps(ns - ns % names.DT_NS, 0, max(self.next_k, 0) + self.lookahead)
        except MalformedCdr as exc:
            self.diag.count("clock_refused.malformed")
            self.get_logger().warning(f"/clock refused: {exc}", throttle_duration_sec=1.0)
            return
        except Implausible as exc:
            self.diag.count(f"clock_refused.{exc.reason}")
            self.get_logger().warning(f"/clock refused: {exc}", throttle_duration_sec=1.0)
            return
        k, rest = divmod(ns, names.DT_NS)
        if rest:
            self.diag.count("clock_off_grid")
        if k < self.clock_k:
            self.diag.count("clock_backwards")
            self.diag.problem(dg.WARN, f"/clock went back from step {self.clock_k} to {k}; "
                              "samples are not published twice")
        self.clock_k = max(self.clock_k, k)
        self.diag.set("clock_step", self.clock_k)
        if self.started:
            self._publish_until(self.clock_k + self.lookahead)

    # ---- realtime ------------------------------------------------------------------------
    def _on_tick(self) -> None:
        t = time.monotonic() - self._t0
        z, zdot = self.scenario.posts(np.array([t]))
        steer = self.scenario.steering(np.array([t]))[0]
        self._publish(self.get_clock().now().nanoseconds, z[0], zdot[0], steer)


main = main_for(RoadRigNode, HELP.format(scenarios=", ".join(SCENARIOS)))
