"""plant_node: the ROS 2 adapter around the truck model (cab_plant.truck).

Steps the model in lockstep with the controllers (default) or on a 400 Hz wall timer, and
publishes the cab suspension state, damper forces, end-stop forces and the five IMUs. The
protocol is docs/architecture.md; the topics are the design contract's. Bad input (NaN/inf,
wrong length, unknown names, stale or missing commands) is rejected and counted, the dampers
hold the last valid command and then go to their fail-safe setting, all reported on
/diagnostics.
"""

import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from cab_plant.plant_node_cdr import JointStateData, JointStateParser, MalformedCdr
from cab_plant.plant_node_io import InvalidInput, JointReader, PlantPublisher
from cab_plant.plant_node_params import HELP, PARAMS, VEHICLE_PREFIXES, imu_covariance
from cab_plant.plant_node_road import RoadBuffer, road_input
from cab_plant.truck import RoadInput, TruckModel
from cabrig_common import diagnostics as dg
from cabrig_common import names, qos
from cabrig_common.msgs import to_ns
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import ConfigError, ParamSet
from cabrig_common.plausibility import MAX_LOOKAHEAD_STEPS, Implausible, check_steps, check_window
from cabrig_common.vehicle import declare_vehicle

DT_NS = names.DT_NS
WATCHDOG_S = 0.01  # s (wall): how often timeouts, start-up and the end are checked
STARTING, RUNNING, ENDING = "starting", "running", "ending"


class PlantNode(CabrigNode):
    """The truck on its four-post rig as a ROS node (one process, one model)."""

    def __init__(self):
        super().__init__("plant_node")
        self.params = ParamSet(self, PARAMS, on_change=self._on_params)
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
        # load the model's compiled kernels now (on an installation that has never run them:
        # compile them, ~30 s), not in the first step
        t0 = time.monotonic()
        still = RoadInput(np.zeros(4), np.zeros(4), 0.0)
        self.model.step(np.zeros(4), still, still)
        self.model.sensors()
        self.model.reset()
        self.get_logger().info(f"model kernels ready in {time.monotonic() - t0:.1f} s")
        self.lockstep = p["mode"] == "lockstep"
        self.diag = dg.Diagnostics(self)
        cov = imu_covariance(p["sensor_noise"])
        self.out = PlantPublisher(self, self.lockstep, cov)

        self._cmd_reader = JointReader(names.CORNERS, ("effort",), ("force",))
        self._posts_reader = JointReader(names.POST_NAMES, ("position", "velocity"),
                                         ("position", "velocity"))
        self._steer_reader = JointReader(names.STEERING_NAMES, ("position",), ("steering",))
        # raw: the CDR bytes, decoded by plant_node_cdr (cheaper than rclpy's message objects)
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

        # the command the dampers get: last valid one, held
        self._command = np.zeros(4)
        self._have_valid = False  # a valid command has ever come
        self._invalid_run = 0  # consecutive invalid commands
        self._cmd_failsafe = True  # fail-safe because of invalid commands / none yet
        self._cmd_stamp_ns = None  # realtime: stamp of the newest valid command
        self._have_cmd = False  # lockstep: the command for step k has come
        self._failsafe = False  # the dampers were in fail-safe in the last step
        # road
        self._road = RoadBuffer()
        self._road0 = None  # RoadInput at t_k
        self._rt_posts = None  # realtime: newest (z, zdot), steering, and when they came
        self._rt_steer = None
        self._rt_road_t = -np.inf
        self._starving = False  # the last step was starved too (one report per episode)
        # progress
        self.k = 0  # step whose state was (or is about to be) published
        self._phase = STARTING
        self._ready_since = None  # wall time since when the start conditions hold
        self._started = time.monotonic()
        self._deadline = np.inf  # lockstep: wall time the command for step k is due
        self._recorder_k = -1  # newest step the recorder has stored
        self._blocked_since = None  # lockstep: waiting for the recorder since (wall)
        self._end_at = None
        self._end_step = self._steps_for(p["duration"])
        self._next_wait_log = time.monotonic() + 5.0
        self._rt_last_tick = None
        self._rate_ref = (time.monotonic(), 0, time.process_time())
        for key in ("timeouts", "road_starvation", "stale_commands", "failsafe_count",
                    "failsafe_steps", "rejected_commands"):
            self.diag.set(key, 0)
        self.diag.set("failsafe", False)
        self.diag.set("mode", p["mode"])
        self.diag.status(dg.OK, "waiting for road samples and a command publisher")

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_S, self._watchdog, clock=steady)
        self.create_timer(1.0, self._report_rate, clock=steady)
        if not self.lockstep:
            self.create_timer(names.DT, self._tick, clock=steady)
        until = f"for {p['duration']} s" if p["duration"] > 0 else "until stopped"
        self.get_logger().info(
            f"{p['mode']} plant: hardware front {p['hardware_front']}, rear "
            f"{p['hardware_rear'] or p['hardware_front']}, running {until}"
        )

    # ---------------------------------------------------------------- parameters
    @staticmethod
    def _steps_for(duration: float) -> int | None:
        """The last step of a run of `duration` s (None: run until stopped)."""
        return round(duration / names.DT) if duration > 0 else None

    def _on_params(self, changed: dict) -> None:
        if "duration" in changed:
            self._end_step = self._steps_for(changed["duration"])

    def _refuse_vehicle_change(self, changes) -> SetParametersResult:
        bad = [c.name for c in changes if c.name in self._vehicle_keys]
        if bad:
            return SetParametersResult(
                successful=False, reason=f"vehicle parameters are read at start only: {bad}"
            )
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- input
    def _reject(self, reason: str, text: str) -> None:
        self.diag.count("rejected_commands")
        self.diag.count(f"rejected_commands.{reason}")
        self.diag.set("last_rejected_command", f"{reason}: {text[:120]}")
        self.get_logger().warning(f"command rejected ({reason}): {text}", throttle_duration_sec=1.0)

    def _invalid_command(self, reason: str, text: str) -> None:
        """Count an invalid command; the held command stays until `failsafe_after` in a row."""
        self._reject(reason, text)
        self._invalid_run += 1
        if not self._have_valid or self._invalid_run >= self.params.values["failsafe_after"]:
            self._cmd_failsafe = True

    def _take_command(self, msg: JointStateData) -> None:
        """Validate a command: a valid one replaces the held command."""
        try:
            (effort,) = self._cmd_reader.read(msg)
        except InvalidInput as exc:
            self._invalid_command(exc.reason, str(exc))
            return
        self._command = np.array(effort)
        self._have_valid = True
        self._invalid_run = 0
        self._cmd_failsafe = False
        if not self.lockstep:
            self._cmd_stamp_ns = msg.stamp_ns

    def _on_command(self, raw: bytes) -> None:
        try:
            msg = self._parse[names.DAMPER_COMMAND](raw)
        except MalformedCdr as exc:  # no stamp to tell which step it answers
            if self.lockstep:
                self._reject("malformed", str(exc))
            else:
                self._invalid_command("malformed", str(exc))
            return
        if not self.lockstep:
            stale = self.params.values["stale_after"]
            try:  # the stale check below trusts the stamp: it must be near our clock
                check_window(msg.stamp_ns, time.time_ns(), stale, stale)
            except Implausible as exc:
                self._reject(exc.reason, str(exc))
                return
            self._take_command(msg)
            return
        stamp = msg.stamp_ns
        if self._phase == ENDING and stamp == self.k * DT_NS:
            return  # the answer to the last state: the run is over
        if self._phase != RUNNING or self._have_cmd or stamp != self.k * DT_NS:
            again = " (already answered)" if self._have_cmd else ""
            self._reject("unexpected_stamp", f"stamp {stamp} ns while waiting for step {self.k} "
                         f"({self.k * DT_NS} ns){again}")
            return
        self._take_command(msg)
        self._have_cmd = True
        self._try_step()

    def _road_rejected(self, topic: str, reason: str, text: str) -> None:
        self.diag.count(f"rejected_road.{reason}")
        self.diag.set("last_rejected_road", f"{topic} {reason}: {text[:120]}")
        self.get_logger().warning(f"{topic} sample rejected ({reason}): {text}",
                                  throttle_duration_sec=1.0)

    def _road_msg(self, topic: str, raw: bytes) -> JointStateData | None:
        try:
            return self._parse[topic](raw)
        except MalformedCdr as exc:
            self._road_rejected(topic, "malformed", str(exc))
            return None

    def _road_step(self, topic: str, msg: JointStateData) -> int | None:
        """Lockstep: the step index of a road sample, or None (counted) when unusable: off the
        grid, late, further ahead than MAX_LOOKAHEAD_STEPS, or a repeat (the first one holds)."""
        lo = self.k + (self._phase != STARTING)
        try:
            k = check_steps(msg.stamp_ns, lo, self.k + MAX_LOOKAHEAD_STEPS)
            if self._road.has_sample(topic == names.ROAD_POSTS, k):
                raise Implausible("duplicate", f"a second sample for step {k}")
        except Implausible as exc:
            self._road_rejected(topic, exc.reason, f"{exc} (plant at step {self.k})")
            return None
        return k

    def _on_posts(self, raw: bytes) -> None:
        msg = self._road_msg(names.ROAD_POSTS, raw)
        if msg is None:
            return
        try:
            z, zdot = self._posts_reader.read(msg)
        except InvalidInput as exc:
            self._road_rejected(names.ROAD_POSTS, exc.reason, str(exc))
            return
        if not self.lockstep:
            self._rt_posts = (z, zdot)
            self._rt_road_t = time.monotonic()
            return
        k = self._road_step(names.ROAD_POSTS, msg)
        if k is not None:
            self._road.add_posts(k, z, zdot)
            if k == self.k + 1:
                self._try_step()

    def _on_steering(self, raw: bytes) -> None:
        msg = self._road_msg(names.STEERING, raw)
        if msg is None:
            return
        try:
            angle = self._steer_reader.read(msg)[0][0]
        except InvalidInput as exc:
            self._road_rejected(names.STEERING, exc.reason, str(exc))
            return
        if not self.lockstep:
            self._rt_steer = angle
            return
        k = self._road_step(names.STEERING, msg)
        if k is not None:
            self._road.add_steering(k, angle)
            if k == self.k + 1:
                self._try_step()

    def _on_progress(self, msg) -> None:
        try:  # the recorder cannot have stored a step not yet published
            k = check_steps(to_ns(msg.clock), 0, self.k)
        except Implausible as exc:
            self.diag.count(f"rejected_progress.{exc.reason}")
            self.get_logger().warning(f"recorder progress rejected: {exc}",
                                      throttle_duration_sec=1.0)
            return
        self._recorder_k = max(self._recorder_k, k)
        if self._blocked_since is not None and self._recorder_ok():
            self._blocked_since = None
            self._publish()

    # ---------------------------------------------------------------- stepping
    def _set_failsafe(self, on: bool, why: str) -> None:
        if on:
            self.diag.count("failsafe_steps")
        if on == self._failsafe:
            return
        self._failsafe = on
        self.diag.set("failsafe", on)
        if on:
            self.diag.count("failsafe_count")
            self.diag.problem(dg.WARN, f"dampers fail-safe at t = {self.model.t:.4f} s: {why}")
        else:
            self.diag.status(dg.OK, "running")
            self.get_logger().info(f"dampers back under command at t = {self.model.t:.4f} s")

    def _advance(self, road1: RoadInput, failsafe: bool, why: str) -> None:
        """Integrate one step with the held command (or fail-safe); k += 1."""
        self._set_failsafe(failsafe, why)
        self.model.step(self._command, self._road0, road1, failsafe)
        self._road0 = road1
        self.k += 1
        self.diag.values["steps"] = self.k

    def _try_step(self) -> None:
        """Lockstep: step as soon as the command for t_k and the road at t_k+1 are here."""
        if self._phase != RUNNING or not self._have_cmd or self._blocked_since is not None:
            return
        road1 = self._road.get(self.k + 1)
        if road1 is None:
            return  # wait for the road rig (until the step deadline)
        self._road_back()
        self._lockstep_advance(road1, self._cmd_failsafe, self._cmd_why())

    def _cmd_why(self) -> str:
        if not self._have_valid:
            return "no valid command yet"
        return f"{self._invalid_run} invalid commands in a row"

    def _lockstep_advance(self, road1, failsafe: bool, why: str) -> None:
        self._road.discard(self.k)
        self._have_cmd = False
        self._advance(road1, failsafe, why)
        if self._recorder_ok():
            self._publish()
        else:
            self._blocked_since = time.monotonic()
            self.diag.count("recorder_waits")

    def _recorder_ok(self) -> bool:
        if self._progress_sub is None:
            return True
        return self.k - self._recorder_k <= self.params.values["recorder_max_lead"]

    def _publish(self) -> None:
        """Publish the state of step k (lockstep stamp k * DT_NS) and arm what follows."""
        if self.lockstep:
            self.out.publish(self.model.sensors(), self.k * DT_NS)
            self._deadline = time.monotonic() + self.params.values["step_timeout"]
        else:
            self.out.publish(self.model.sensors(), time.time_ns())
        if self._end_step is not None and self.k >= self._end_step:
            self._phase = ENDING
            self._end_at = time.monotonic() + self.params.values["end_grace"]
            self.diag.status(dg.OK, f"finished {self.k} steps ({self.model.t:.3f} s)")
            self.diag.set("sim_time_s", round(self.k * names.DT, 4))
            self.diag.publish()
            self.get_logger().info(f"duration reached after {self.k} steps; ending")

    def _tick(self) -> None:
        """Realtime: one step per 400 Hz wall tick, with the newest command and road sample."""
        now = time.monotonic()
        if self._phase != RUNNING:
            return
        if self._rt_last_tick is not None and now - self._rt_last_tick > 2 * names.DT:
            self.diag.count("deadline_misses")
        self._rt_last_tick = now
        p = self.params.values
        road1 = self._road0
        starved = now - self._rt_road_t > p["stale_after"]
        if starved:
            self._starved(f"newest road sample is {now - self._rt_road_t:.4f} s old")
        else:
            road1 = road_input(*self._rt_posts, self._rt_steer)
            self._road_back()
        stale = (self._cmd_stamp_ns is None
                 or time.time_ns() - self._cmd_stamp_ns > p["stale_after"] * 1e9)
        if stale:
            self.diag.count("stale_commands")
        why = "no fresh command (older than stale_after)" if stale else self._cmd_why()
        self._advance(road1, stale or self._cmd_failsafe, why)
        self._publish()

    def _road_back(self) -> None:
        """The road sample of this step came: end a starvation episode (status back to OK)."""
        if self._starving:
            self._starving = False
            if not self._failsafe:
                self.diag.status(dg.OK, "running")
            self.get_logger().info(f"road samples again at t = {self.model.t:.4f} s")

    def _starved(self, text: str) -> None:
        """Count a step without its road sample; report it at once unless it continues a
        starvation already reported (consecutive steps)."""
        self.diag.count("road_starvation")
        if not self._starving:
            self._starving = True
            self.diag.problem(dg.WARN, f"road starvation at t = {self.model.t:.4f} s: {text}; "
                              "holding the last sample")

    # ---------------------------------------------------------------- wall-clock watch
    def _watchdog(self) -> None:
        now = time.monotonic()
        if self._phase == STARTING:
            self._check_start(now)
        elif self._phase == ENDING:
            if now >= self._end_at and self._recorder_caught_up(now):
                self.finish(0)
        elif self.lockstep:
            if self._blocked_since is not None:
                if now - self._blocked_since > self.params.values["step_timeout"]:
                    self._blocked_since = now  # report once per step_timeout, keep waiting
                    self.diag.problem(dg.WARN, f"waiting for the recorder: it has stored step "
                                      f"{self._recorder_k}, the plant is at {self.k}")
            elif now > self._deadline:
                self._timeout()

    def _recorder_caught_up(self, now: float) -> bool:
        """At the end, give the recorder up to step_timeout to store the last state."""
        if self._progress_sub is None or self._recorder_k >= self.k:
            return True
        return now - self._end_at > self.params.values["step_timeout"]

    def _timeout(self) -> None:
        """Lockstep: the step's deadline passed; step anyway with what is missing replaced."""
        why = self._cmd_why()
        failsafe = self._cmd_failsafe
        if not self._have_cmd:
            self.diag.count("timeouts")
            failsafe = True
            why = f"no command for step {self.k} within step_timeout"
        road1 = self._road.get(self.k + 1)
        if road1 is None:
            missing = ", ".join(self._road.missing(self.k + 1))
            self._starved(f"no {missing} sample for step {self.k + 1} within step_timeout")
            road1 = self._road0
        else:
            self._road_back()
        self._lockstep_advance(road1, failsafe, why)

    def _start_problems(self) -> list[str]:
        missing = []
        if self.lockstep:
            missing += [f"road {m} for step {k}" for k in (0, 1) for m in self._road.missing(k)]
        else:
            if self._rt_posts is None:
                missing.append("road posts")
            if self._rt_steer is None:
                missing.append("steering")
        if self._cmd_sub.get_publisher_count() == 0:
            missing.append(f"a publisher of {names.DAMPER_COMMAND}")
        subscribers = self.out.state_pub.get_subscription_count()
        if subscribers < self.params.values["state_subscribers"]:
            want = self.params.values["state_subscribers"]
            missing.append(f"{want - subscribers} more subscriber(s) of {names.STATE}")
        if self._progress_sub is not None:  # lossless: every subscriber gets step 0
            if self._progress_sub.get_publisher_count() == 0:
                missing.append(f"a publisher of {names.RECORDER_PROGRESS}")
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
        if missing:
            self._ready_since = None
            self._report_waiting(now, missing)
            return
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < qos.MATCH_SETTLE_S:   # controllers and mux are volatile
            return
        if self.lockstep:
            self._road0 = self._road.get(0)
        else:
            self._road0 = road_input(*self._rt_posts, self._rt_steer)
        self._phase = RUNNING
        self.diag.status(dg.OK, "running")
        self.get_logger().info("inputs present; running")
        self._rate_ref = (now, 0, time.process_time())
        self._publish()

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
        now, cpu = time.monotonic(), time.process_time()
        t0, k0, cpu0 = self._rate_ref
        if self._phase == RUNNING and now > t0:
            self.diag.set("x_real_time", round((self.k - k0) * names.DT / (now - t0), 2))
            if self.k > k0:
                self.diag.set("cpu_us_per_step", round((cpu - cpu0) / (self.k - k0) * 1e6))
        self._rate_ref = (now, self.k, cpu)
        self.diag.set("steps", self.k)
        self.diag.set("sim_time_s", round(self.k * names.DT, 4))


main = main_for(PlantNode, HELP)
