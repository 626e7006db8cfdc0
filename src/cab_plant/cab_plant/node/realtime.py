"""plant_node's realtime mode (no rclpy; docs/cab_plant.md#plant_node): one step per 400 Hz wall
tick with the newest valid command and the newest road sample.

The state goes out stamped with the wall time `wall_ns()` (ns since the epoch). A command whose
stamp is more than `stale_after` ahead of or behind it is refused (cabrig_common.plausibility);
one older than `stale_after` at a tick is stale: the dampers fail-safe (`stale_commands`). A road
sample that arrived more than `stale_after` ago is held (`road_starvation`). A tick later than
two periods counts as a `deadline_misses`. The age of every valid command when it arrives (the
loop's command latency: the state's publication -> the command for it back at the plant, both on
the plant's wall clock) goes into a histogram; `report_latency()` puts its p50/p99/max into the
values (/diagnostics).
"""

from collections.abc import Callable

import numpy as np

from cab_plant.node.road import road_input
from cab_plant.node.stepper import RUNNING, Stepper
from cabrig_common import names
from cabrig_common.plausibility import Implausible, check_window


class LatencyHistogram:
    """Counts of latencies in `bin_ns` bins up to `bins` of them (bounded memory for any run
    length; later ones count in the last bin, the maximum is kept exactly)."""

    def __init__(self, bin_ns: int = 10_000, bins: int = 5_000):
        self.bin_ns, self.counts = bin_ns, np.zeros(bins, dtype=np.int64)
        self.n, self.max_ns = 0, 0

    def add(self, ns: int) -> None:
        ns = max(0, ns)
        self.counts[min(ns // self.bin_ns, len(self.counts) - 1)] += 1
        self.n += 1
        self.max_ns = max(self.max_ns, ns)

    def percentile_ns(self, q: float) -> int:
        """The upper edge of the bin that holds the q-th percentile (0 < q <= 100; the last,
        open bin's edge is the maximum)."""
        i = int(np.searchsorted(np.cumsum(self.counts), q / 100 * self.n))
        if i >= len(self.counts) - 1:
            return self.max_ns
        return min((i + 1) * self.bin_ns, self.max_ns)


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
        self.latency = LatencyHistogram()

    def command(self, stamp_ns: int | None, effort, problem: tuple[str, str] | None = None) -> None:
        """A damper command stamped `stamp_ns` with `effort` (N, fl fr rl rr), or invalid
        (`problem` = (reason, text); stamp None: the bytes held no message)."""
        now = self._wall_ns()  # its arrival
        if stamp_ns is not None:
            stale = self.params["stale_after"]
            try:  # the stale check trusts the stamp: it must be near our clock
                check_window(stamp_ns, now, stale, stale)
            except Implausible as exc:
                self.reject(exc.reason, str(exc))
                return
        if self._take(effort, problem):
            self.cmd_stamp_ns = stamp_ns
            if stamp_ns is not None:
                self.latency.add(now - stamp_ns)

    def report_latency(self) -> None:
        """The command latency so far into the values: p50, p99, max (ms) and the count."""
        h = self.latency
        if h.n:
            for key, ns in (("p50", h.percentile_ns(50)), ("p99", h.percentile_ns(99)),
                            ("max", h.max_ns)):
                self.values[f"command_latency_{key}_ms"] = round(ns * 1e-6, 3)
        self.values["command_latency_n"] = h.n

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
