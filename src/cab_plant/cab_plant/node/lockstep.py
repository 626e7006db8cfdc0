"""plant_node's lockstep protocol (no rclpy; docs/architecture.md, docs/cab_plant.md#plant_node).

The state of step k goes out stamped k * DT_NS; the model integrates t_k -> t_k+1 as soon as the
command stamped t_k and the road samples of step k+1 are here. A command with any other stamp is
refused and moves nothing. `step_timeout` (wall) after the state without them, the step runs
anyway: the dampers fail-safe without the command (`timeouts`), the road held without its sample
(`road_starvation`). With the recorder followed, state k is not published while k - (the newest
step the recorder has stored) > `recorder_max_lead`: the plant waits, reporting every
step_timeout (losing data is worse). Road samples must be on the grid, from the step to come
up to MAX_LOOKAHEAD_STEPS ahead, once per step (cabrig_common.plausibility).

The node feeds `command`, `posts`, `steering`, `progress` as messages arrive and calls `watch()`
every few ms; the rest is `Stepper`'s.
"""

import math

from cab_plant.node.road import RoadBuffer
from cab_plant.node.stepper import ENDING, RUNNING, STARTING, WARN, Stepper
from cabrig_common import names
from cabrig_common.plausibility import MAX_LOOKAHEAD_STEPS, Implausible, check_steps

DT_NS = names.DT_NS


class Lockstep(Stepper):
    """The plant stepped by its inputs' stamps (the default mode)."""

    def __init__(self, model, params: dict, **kw):
        super().__init__(model, params, **kw)
        self.road = RoadBuffer()
        self.have_cmd = False  # the command for step k has come
        self.deadline = math.inf  # wall time the command for step k is due
        self.blocked_since = None  # waiting for the recorder since (wall)

    # ---------------------------------------------------------------- input
    def command(self, stamp_ns: int | None, effort, problem: tuple[str, str] | None = None) -> None:
        """A damper command stamped `stamp_ns` with `effort` (N, fl fr rl rr), or invalid
        (`problem` = (reason, text); stamp None: the bytes held no message)."""
        if stamp_ns is None:  # no stamp to tell which step it answers
            self.reject(*problem)
            return
        if self.phase == ENDING and stamp_ns == self.k * DT_NS:
            return  # the answer to the last state: the run is over
        if self.phase != RUNNING or self.have_cmd or stamp_ns != self.k * DT_NS:
            again = " (already answered)" if self.have_cmd else ""
            self.reject("unexpected_stamp", f"stamp {stamp_ns} ns while waiting for step "
                        f"{self.k} ({self.k * DT_NS} ns){again}")
            return
        self._take(effort, problem)
        self.have_cmd = True
        self._try_step()

    def posts(self, stamp_ns: int, z, zdot) -> None:
        """A /road/posts sample: heights z (m) and velocities zdot (m/s) of the four posts."""
        k = self._road_step(True, stamp_ns)
        if k is not None:
            self.road.add_posts(k, z, zdot)
            if k == self.k + 1:
                self._try_step()

    def steering(self, stamp_ns: int, angle: float) -> None:
        """A /driver/steering sample: the steering wheel angle (rad)."""
        k = self._road_step(False, stamp_ns)
        if k is not None:
            self.road.add_steering(k, angle)
            if k == self.k + 1:
                self._try_step()

    def _road_step(self, posts: bool, stamp_ns: int) -> int | None:
        """The step index of a road sample, or None (counted) when unusable: off the grid,
        late, further ahead than MAX_LOOKAHEAD_STEPS, or a repeat (the first one holds)."""
        topic = names.ROAD_POSTS if posts else names.STEERING
        lo = self.k + (self.phase != STARTING)
        try:
            k = check_steps(stamp_ns, lo, self.k + MAX_LOOKAHEAD_STEPS)
            if self.road.has_sample(posts, k):
                raise Implausible("duplicate", f"a second sample for step {k}")
        except Implausible as exc:
            self.road_rejected(topic, exc.reason, f"{exc} (plant at step {self.k})")
            return None
        return k

    def progress(self, stamp_ns: int) -> bool:
        if not super().progress(stamp_ns):
            return False
        if self.blocked_since is not None and self._recorder_ok():
            self.blocked_since = None
            self._publish()
        return True

    # ---------------------------------------------------------------- start
    def missing(self) -> list[str]:
        """The road samples start-up still waits for (those of steps 0 and 1)."""
        return [f"road {m} for step {k}" for k in (0, 1) for m in self.road.missing(k)]

    def start(self) -> None:
        """Run: publish state 0 (call it once `missing()` is empty)."""
        self._begin(self.road.get(0))

    # ---------------------------------------------------------------- stepping
    def _try_step(self) -> None:
        """Step as soon as the command for t_k and the road at t_k+1 are here."""
        if self.phase != RUNNING or not self.have_cmd or self.blocked_since is not None:
            return
        road1 = self.road.get(self.k + 1)
        if road1 is None:
            return  # wait for the road rig (until the step deadline)
        self._road_back()
        self._step(road1, self.cmd_failsafe, self._cmd_why())

    def _step(self, road1, failsafe: bool, why: str) -> None:
        self.road.discard(self.k)
        self.have_cmd = False
        self._advance(road1, failsafe, why)
        if self._recorder_ok():
            self._publish()
        else:
            self.blocked_since = self._clock()
            self._count("recorder_waits")

    def _recorder_ok(self) -> bool:
        if not self.recorder:
            return True
        return self.k - self.recorder_k <= self.params["recorder_max_lead"]

    def _publish(self) -> None:
        self._publish_frame(self.model.sensors(), self.k * DT_NS)
        self.deadline = self._clock() + self.params["step_timeout"]
        self._check_end()

    # ---------------------------------------------------------------- wall-clock watch
    def watch(self) -> bool:
        if self.phase != RUNNING:
            return super().watch()
        now = self._clock()
        if self.blocked_since is not None:
            if now - self.blocked_since > self.params["step_timeout"]:
                self.blocked_since = now  # report once per step_timeout, keep waiting
                self._report(WARN, f"waiting for the recorder: it has stored step "
                             f"{self.recorder_k}, the plant is at {self.k}")
        elif now > self.deadline:
            self._timeout()
        return False

    def _timeout(self) -> None:
        """The step's deadline passed: step anyway with what is missing replaced."""
        why = self._cmd_why()
        failsafe = self.cmd_failsafe
        if not self.have_cmd:
            self._count("timeouts")
            failsafe = True
            why = f"no command for step {self.k} within step_timeout"
        road1 = self.road.get(self.k + 1)
        if road1 is None:
            missing = ", ".join(self.road.missing(self.k + 1))
            self._starved(f"no {missing} sample for step {self.k + 1} within step_timeout")
            road1 = self.road0
        else:
            self._road_back()
        self._step(road1, failsafe, why)
