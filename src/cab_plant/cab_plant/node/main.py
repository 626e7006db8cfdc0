"""plant_node: the ROS 2 adapter around the truck model (cab_plant.truck).

Steps the model in lockstep with the controllers (default) or on a 400 Hz wall timer, and
publishes the cab suspension state, damper forces, end-stop forces and the five IMUs. The
protocol is docs/architecture.md; the topics are the design contract's. The stepping is
`cab_plant.node.lockstep.Lockstep` / `cab_plant.node.realtime.Realtime` (no rclpy); this node
keeps the parameters, topics, timers, start-up and /diagnostics. Bad input (NaN/inf, wrong
length, unknown names, stale or missing commands) is rejected and counted, the dampers hold the
last valid command and then go to their fail-safe setting, all reported on /diagnostics.
"""

import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from cab_plant.node.cdr import JointStateData, JointStateParser, MalformedCdr
from cab_plant.node.io import InvalidInput, JointReader, PlantPublisher
from cab_plant.node.lockstep import Lockstep
from cab_plant.node.params import HELP, PARAMS, VEHICLE_PREFIXES
from cab_plant.node.realtime import Realtime
from cab_plant.node.stepper import RUNNING, STARTING, WARN
from cab_plant.truck import RoadInput, TruckModel, imu_covariance
from cabrig_common import diagnostics as dg
from cabrig_common import names, qos
from cabrig_common.msgs import to_ns
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import ConfigError, ParamSet
from cabrig_common.vehicle import declare_vehicle

WATCHDOG_S = 0.01  # s (wall): how often timeouts, start-up and the end are checked
WARN_EVERY_S = 1.0  # s (wall): at most one warning per kind of refused input
_NO_PROGRESS = f"a publisher of {names.RECORDER_PROGRESS}"


class PlantNode(CabrigNode):
    """The truck on its four-post rig as a ROS node (one process, one model)."""

    def __init__(self):
        super().__init__("plant_node")
        self.params = ParamSet(self, PARAMS)
        p = self.params.values
        vehicle = declare_vehicle(self, VEHICLE_PREFIXES)
        self._vehicle_keys = set(vehicle)
        self.add_on_set_parameters_callback(self._refuse_vehicle_change)
        try:
            self.model = TruckModel(
                vehicle,
                hardware_front=p["hardware_front"],
                hardware_rear=p["hardware_rear"] or None,
                speed=p["speed"],
                sensor_noise=p["sensor_noise"],
                sensor_latency_steps=p["sensor_latency_steps"],
                seed=p["seed"],
                configuration=p["configuration"],
            )
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"the truck model refuses this configuration: {exc}") from exc
        self.lockstep = p["mode"] == "lockstep"
        self.diag = dg.Diagnostics(self)
        cov = imu_covariance(p["sensor_noise"])
        self.out = PlantPublisher(self, self.lockstep, cov)

        self._cmd_reader = JointReader(names.CORNERS, ("effort",), ("force",))
        self._posts_reader = JointReader(names.POST_NAMES, ("position", "velocity"),
                                         ("position", "velocity"))
        self._steer_reader = JointReader(names.STEERING_NAMES, ("position",), ("steering",))
        # raw: the CDR bytes, decoded by node.cdr (cheaper than rclpy's message objects)
        self._parse = {t: JointStateParser()
                       for t in (names.DAMPER_COMMAND, names.ROAD_POSTS, names.STEERING)}
        self._cmd_sub = self.create_subscription(
            JointState, names.DAMPER_COMMAND, self._on_command, qos.STREAM, raw=True
        )
        # road topics are transient local: a subscription whose side of the match completes
        # after the road rig's first look-ahead burst still gets it (a volatile one loses it)
        self.create_subscription(JointState, names.ROAD_POSTS, self._on_posts, qos.STREAM_HISTORY,
                                 raw=True)
        self.create_subscription(JointState, names.STEERING, self._on_steering, qos.STREAM_HISTORY,
                                 raw=True)
        self._progress_sub = None
        if p["wait_for_recorder"]:
            self._progress_sub = self.create_subscription(
                ClockMsg, names.RECORDER_PROGRESS, self._on_progress, qos.EVENTS
            )

        wiring = dict(recorder=self._progress_sub is not None, clock=time.monotonic,
                      publish=self.out.publish, report=self._report,
                      log=self.get_logger().info, warn=self._warn, values=self.diag.values)
        if self.lockstep:
            self.plant = Lockstep(self.model, p, **wiring)
        else:
            self.plant = Realtime(self.model, p, wall_ns=time.time_ns, **wiring)
        self._warned = {}  # kind of refused input -> wall time of its last warning
        self._ready_since = None  # wall time since when the start conditions hold
        self._started = time.monotonic()
        self._next_wait_log = time.monotonic() + 5.0
        self._rate_ref = (time.monotonic(), 0, time.process_time())
        self.diag.set("mode", p["mode"])
        self.diag.status(dg.OK, "waiting for road samples and a command publisher")

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_S, self._watchdog, clock=steady)
        self.create_timer(1.0, self._report_rate, clock=steady)
        if not self.lockstep:
            self.create_timer(names.DT, self.plant.tick, clock=steady)
        until = f"for {p['duration']} s" if p["duration"] > 0 else "until stopped"
        self.get_logger().info(
            f"{p['mode']} plant: hardware front {p['hardware_front']}, rear "
            f"{p['hardware_rear'] or p['hardware_front']}, running {until}"
        )
        # load the model's compiled kernels now (on an installation that has never run them:
        # compile them, ~30 s), not in the first step; after the topics are created, so that
        # discovery matches the other nodes with this one meanwhile (issue 15)
        t0 = time.monotonic()
        still = RoadInput(np.zeros(4), np.zeros(4), 0.0)
        self.model.step(np.zeros(4), still, still)
        self.model.sensors()
        self.model.reset()
        self.get_logger().info(f"model kernels ready in {time.monotonic() - t0:.1f} s")

    def _refuse_vehicle_change(self, changes) -> SetParametersResult:
        bad = [c.name for c in changes if c.name in self._vehicle_keys]
        if bad:
            return SetParametersResult(
                successful=False, reason=f"vehicle parameters are read at start only: {bad}"
            )
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- what the core calls
    def _report(self, level: int, message: str, at_once: bool = False) -> None:
        if level == WARN:
            self.diag.problem(dg.WARN, message)  # published and logged at once
            return
        self.diag.status(dg.OK, message)
        if at_once:
            self.diag.publish()

    def _warn(self, kind: str, message: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(kind, -WARN_EVERY_S) >= WARN_EVERY_S:
            self._warned[kind] = now
            self.get_logger().warning(message)

    # ---------------------------------------------------------------- input
    def _on_command(self, raw: bytes) -> None:
        try:
            msg = self._parse[names.DAMPER_COMMAND](raw)
        except MalformedCdr as exc:
            self.plant.command(None, None, ("malformed", str(exc)))
            return
        try:
            (effort,) = self._cmd_reader.read(msg)
        except InvalidInput as exc:
            self.plant.command(msg.stamp_ns, None, (exc.reason, str(exc)))
            return
        self.plant.command(msg.stamp_ns, effort)

    def _road_msg(self, topic: str, raw: bytes) -> JointStateData | None:
        try:
            return self._parse[topic](raw)
        except MalformedCdr as exc:
            self.plant.road_rejected(topic, "malformed", str(exc))
            return None

    def _on_posts(self, raw: bytes) -> None:
        msg = self._road_msg(names.ROAD_POSTS, raw)
        if msg is None:
            return
        try:
            z, zdot = self._posts_reader.read(msg)
        except InvalidInput as exc:
            self.plant.road_rejected(names.ROAD_POSTS, exc.reason, str(exc))
            return
        self.plant.posts(msg.stamp_ns, z, zdot)

    def _on_steering(self, raw: bytes) -> None:
        msg = self._road_msg(names.STEERING, raw)
        if msg is None:
            return
        try:
            angle = self._steer_reader.read(msg)[0][0]
        except InvalidInput as exc:
            self.plant.road_rejected(names.STEERING, exc.reason, str(exc))
            return
        self.plant.steering(msg.stamp_ns, angle)

    def _on_progress(self, msg: ClockMsg) -> None:
        self.plant.progress(to_ns(msg.clock))

    # ---------------------------------------------------------------- wall-clock watch
    def _watchdog(self) -> None:
        if self.plant.phase == STARTING:
            self._check_start(time.monotonic())
        elif self.plant.watch():
            self.finish(0)

    def _start_problems(self) -> list[str]:
        missing = self.plant.missing()
        if self._cmd_sub.get_publisher_count() == 0:
            missing.append(f"a publisher of {names.DAMPER_COMMAND}")
        subscribers = self.out.state_pub.get_subscription_count()
        if subscribers < self.params.values["state_subscribers"]:
            want = self.params.values["state_subscribers"]
            missing.append(f"{want - subscribers} more subscriber(s) of {names.STATE}")
        if self._progress_sub is not None:  # lossless: every subscriber gets step 0
            if self._progress_sub.get_publisher_count() == 0:
                missing.append(_NO_PROGRESS)
            missing += self.out.unmatched(self)
        return missing

    def _road_qos_problems(self) -> list[str]:
        """Road publishers the plant cannot match: they offer volatile durability."""
        return [f"{i.node_name} publishes {topic} volatile (road topics are transient local, "
                "cabrig_common.qos.STREAM_HISTORY: it does not match the plant)"
                for topic in (names.ROAD_POSTS, names.STEERING)
                for i in self.get_publishers_info_by_topic(topic)
                if i.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]

    def _check_start(self, now: float) -> None:
        missing = self._start_problems()
        # the settle is for the readers of the plant's topics (the mux and controllers are
        # volatile); the recorder checks its own before it offers progress: the two overlap
        if [m for m in missing if m != _NO_PROGRESS]:
            self._ready_since = None
            self._report_waiting(now, missing)
            return
        if self._ready_since is None:
            self._ready_since = now
        if missing:
            self._report_waiting(now, missing)
            return
        if now - self._ready_since < qos.MATCH_SETTLE_S:
            return
        self._rate_ref = (now, 0, time.process_time())
        self.plant.start()

    def _report_waiting(self, now: float, missing: list[str]) -> None:
        """Log what start-up waits for every 5 s; after startup_timeout, exit 2."""
        if now - self._started > self.params.values["startup_timeout"]:
            text = "; ".join([f"start-up timeout: still missing {', '.join(missing)}",
                              *self._road_qos_problems()])
            self.diag.problem(dg.ERROR, text)
            print(f"error: {text}", flush=True)
            self.finish(2)
        elif now >= self._next_wait_log:
            self._next_wait_log = now + 5.0
            self.get_logger().info(f"waiting for {', '.join(missing)}")
            for problem in self._road_qos_problems():
                self.get_logger().warning(problem)

    def _report_rate(self) -> None:
        """Once a second: x real time, and this process's CPU time per step (what the plant
        could do on an idle core: x real time <= 2500 / cpu_us_per_step)."""
        now, cpu, k = time.monotonic(), time.process_time(), self.plant.k
        t0, k0, cpu0 = self._rate_ref
        if self.plant.phase == RUNNING and now > t0:
            self.diag.set("x_real_time", round((k - k0) * names.DT / (now - t0), 2))
            if k > k0:
                self.diag.set("cpu_us_per_step", round((cpu - cpu0) / (k - k0) * 1e6))
        self._rate_ref = (now, k, cpu)
        self.diag.set("steps", k)
        self.diag.set("sim_time_s", round(k * names.DT, 4))
        if not self.lockstep:
            self.plant.report_latency()


main = main_for(PlantNode, HELP)
