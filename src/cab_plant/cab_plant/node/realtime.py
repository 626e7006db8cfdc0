"""plant_node's realtime mode (no rclpy; docs/cab_plant.md#plant_node): one step per 400 Hz wall
tick with the newest valid command and the newest road sample.

The state goes out stamped with the wall time `wall_ns()` (ns since the epoch). A command whose
stamp is more than `stale_after` ahead of or behind it is refused (cabrig_common.plausibility);
one older than `stale_after` at a tick is stale: the dampers fail-safe (`stale_commands`). A road
sample that arrived more than `stale_after` ago is held (`road_starvation`). A tick later than
two periods counts as a `deadline_misses`.
"""

from collections.abc import Callable

from cab_plant.node.road import road_input
from cab_plant.node.stepper import RUNNING, Stepper
from cabrig_common import names
from cabrig_common.plausibility import Implausible, check_window


class Realtime(Stepper):
    """The plant stepped by the node's 400 Hz timer (`tick()`)."""

    def __init__(self, model, params: dict, *, wall_ns: Callable[[], int], **kw):
        super().__init__(model, params, **kw)
        self._wall_ns = wall_ns
        self.cmd_stamp_ns = None  # stamp of the newest valid command
        self.posts_now = None  # newest (z, zdot), steering, and when the posts came
        self.steer_now = None
        self.road_t = float("-inf")
        self.last_tick = None

    def command(self, stamp_ns: int | None, effort, problem: tuple[str, str] | None = None) -> None:
        """A damper command stamped `stamp_ns` with `effort` (N, fl fr rl rr), or invalid
        (`problem` = (reason, text); stamp None: the bytes held no message)."""
        if stamp_ns is not None:
            stale = self.params["stale_after"]
            try:  # the stale check trusts the stamp: it must be near our clock
                check_window(stamp_ns, self._wall_ns(), stale, stale)
            except Implausible as exc:
                self.reject(exc.reason, str(exc))
                return
        if self._take(effort, problem):
            self.cmd_stamp_ns = stamp_ns

    def posts(self, stamp_ns: int, z, zdot) -> None:
        """A /road/posts sample (any stamp; its arrival time counts)."""
        self.posts_now = (z, zdot)
        self.road_t = self._clock()

    def steering(self, stamp_ns: int, angle: float) -> None:
        """A /driver/steering sample (any stamp)."""
        self.steer_now = angle

    def missing(self) -> list[str]:
        """The road samples start-up still waits for."""
        return [name for name, v in (("road posts", self.posts_now), ("steering", self.steer_now))
                if v is None]

    def start(self) -> None:
        """Run: publish state 0 (call it once `missing()` is empty)."""
        self._begin(road_input(*self.posts_now, self.steer_now))

    def tick(self) -> None:
        """One step with the newest command and road sample (call it every DT, wall)."""
        now = self._clock()
        if self.phase != RUNNING:
            return
        if self.last_tick is not None and now - self.last_tick > 2 * names.DT:
            self._count("deadline_misses")
        self.last_tick = now
        p = self.params
        road1 = self.road0
        if now - self.road_t > p["stale_after"]:
            self._starved(f"newest road sample is {now - self.road_t:.4f} s old")
        else:
            road1 = road_input(*self.posts_now, self.steer_now)
            self._road_back()
        stale = (self.cmd_stamp_ns is None
                 or self._wall_ns() - self.cmd_stamp_ns > p["stale_after"] * 1e9)
        if stale:
            self._count("stale_commands")
        why = "no fresh command (older than stale_after)" if stale else self._cmd_why()
        self._advance(road1, stale or self.cmd_failsafe, why)
        self._publish()

    def _publish(self) -> None:
        self._publish_frame(self.model.sensors(), self._wall_ns())
        self._check_end()
