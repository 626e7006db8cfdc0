"""Is a received message believable? The one rule for stamps and values (issue 14). No rclpy.

Every node that trusts a header stamp (damper_mux, plant_node, the controllers, the recorder)
asks this module before it uses one; a refused input never advances a "last stamp".

**Lockstep** (sim time, stamps exact steps k * DT_NS, k >= 0): a stamp must lie on the step
grid, not beyond `HORIZON_S`, and be one of the steps the receiver expects at that moment
(`check_steps(stamp, lo, hi)`): the plant's command exactly its step k; the mux's state the
step after the last one (`SequenceGate`); a road sample k ... k + the look-ahead.

**Realtime** (wall clock, ns since the epoch): a stamp must lie within [now - past, now +
future] of the receiver's clock (`check_window`). damper_mux and plant_node use past = future =
`stale_after` (a stamp older is stale; one further ahead is a clock that cannot be ours, and a
command accepted at the edge holds the dampers at most 2 x stale_after after its arrival).

Value ranges (`LIMITS`, `check_values`): every number of an incoming message must be finite and
within what the hardware or a scenario can mean (SI units, generous: they catch garbage, not
control decisions).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from .names import DT_NS

NS = 1_000_000_000
HORIZON_S = 86_400.0  # s of sim time: no lockstep run (nor a scheduled switch) lasts longer
HORIZON_NS = int(HORIZON_S * NS)
MAX_LOOKAHEAD_STEPS = 200  # a road sample may be this far ahead of the plant (road rig <= 150)
LATE_S = 1.0  # realtime: how far behind the wall clock a pass-through node (mux, controllers)
# still takes a stamp (a late message shows its sender alive; the plant's stale check decides)
MAX_TEXT = 256  # characters of a text request (select): names are far shorter
ECHO_CHARS = 64  # at most this much of a refused text is echoed to /diagnostics and logs

# |value| limits of incoming message fields, SI units.
LIMITS = {
    "force": 1.0e6,  # N, a damper/actuator command or force (cab actuators: a few kN)
    "position": 10.0,  # m, suspension stroke, cab/chassis displacement, road height
    "velocity": 100.0,  # m/s, suspension or road velocity
    "steering": 50.0,  # rad, steering-wheel angle (a few turns)
}


class Implausible(ValueError):
    """An input refused by these rules; `reason` is a short key for counters."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason


def echo(text: str, limit: int = ECHO_CHARS) -> str:
    """`text` as it may be repeated in a report: at most `limit` characters, repr-quoted."""
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


def check_stamp(sec: int, nanosec: int) -> int:
    """A builtin_interfaces/Time as ns; refuses a negative time or nanosec >= 1e9."""
    if sec < 0 or not 0 <= nanosec < NS:
        raise Implausible("malformed_stamp", f"stamp sec={sec} nanosec={nanosec} is not a time")
    return sec * NS + nanosec


def step_of(stamp_ns: int) -> int:
    """Lockstep: the step index of a stamp on the grid, within the horizon."""
    k, rest = divmod(stamp_ns, DT_NS)
    if rest or k < 0:
        raise Implausible("off_grid", f"stamp {stamp_ns} ns is not k * {DT_NS} ns")
    if stamp_ns > HORIZON_NS:
        raise Implausible("beyond_horizon", f"stamp {stamp_ns * 1e-9:.6g} s is beyond the "
                          f"{HORIZON_S:g} s horizon")
    return k


def check_steps(stamp_ns: int, lo: int, hi: int) -> int:
    """Lockstep: the step of `stamp_ns` when it is on the grid and lo <= k <= hi."""
    k = step_of(stamp_ns)
    if k < lo:
        raise Implausible("late", f"stamp of step {k}, expected steps {lo} ... {hi}")
    if k > hi:
        raise Implausible("future", f"stamp of step {k}, expected steps {lo} ... {hi}")
    return k


def check_window(stamp_ns: int, now_ns: int, past_s: float, future_s: float) -> None:
    """Realtime: refuses a stamp older than past_s or further ahead than future_s of now."""
    d = (stamp_ns - now_ns) * 1e-9
    if d > future_s:
        raise Implausible("future", f"stamp {d * 1e3:.1f} ms ahead of this node's clock "
                          f"(limit {future_s * 1e3:g} ms)")
    if -d > past_s:
        raise Implausible("stale", f"stamp {-d * 1e3:.1f} ms behind this node's clock "
                          f"(limit {past_s * 1e3:g} ms)")


def check_values(kind: str, values: Sequence[float], what: str = "") -> None:
    """Every value finite and |v| <= LIMITS[kind]."""
    lim = LIMITS[kind]
    if all(-lim <= v <= lim for v in values):  # False for NaN too
        return
    bad = [v for v in values if not -lim <= v <= lim]
    reason = "not_finite" if any(not math.isfinite(v) for v in bad) else "out_of_range"
    raise Implausible(reason, f"{what or kind} {bad} not finite or beyond +-{lim:g}")


@dataclass
class SequenceGate:
    """Lockstep sequence of one stream (the mux's states): each stamp the step after the last.

    Accepted as the expected step: the step after the last, or the first stamp. Accepted as a
    new sequence (a new run, which starts at 0, or a stream the receiver lost): any stamp on
    the grid after `resync_s` wall s with nothing accepted, or the third of `RESYNC_RUN`
    refused stamps that follow each other step by step (a real stream; one bad stamp accepted
    first cannot hold the receiver off it for more than two steps). Refused: off the grid,
    beyond the horizon, a repeat, any other step; a refusal never moves `last`.
    """

    resync_s: float = 1.0
    last: int = -1  # ns, the last accepted stamp
    last_wall: float = -math.inf
    _runs: dict = field(default_factory=dict)  # next stamp of a refused run -> its length

    RESYNC_RUN = 3
    MAX_RUNS = 16

    def check(self, stamp_ns: int, now: float) -> bool:
        """True when accepted as the expected step; False when accepted as a new sequence."""
        step_of(stamp_ns)
        if self.last >= 0 and stamp_ns == self.last + DT_NS:
            expected = True
        elif self.last < 0 or now - self.last_wall >= self.resync_s:
            expected = self.last < 0
        elif stamp_ns == self.last:
            raise Implausible("duplicate", f"stamp {stamp_ns} ns again")
        else:
            run = self._runs.pop(stamp_ns, 0) + 1
            if run < self.RESYNC_RUN:
                self._runs[stamp_ns + DT_NS] = run
                while len(self._runs) > self.MAX_RUNS:
                    del self._runs[next(iter(self._runs))]
                raise Implausible("unexpected_step", f"step {stamp_ns // DT_NS}, expected "
                                  f"{self.last // DT_NS + 1}")
            expected = False
        self._runs.clear()
        self.last, self.last_wall = stamp_ns, now
        return expected


@dataclass
class InputStats:
    """Per-input message counts, refusals by reason and rates (msg/s), for /diagnostics.

    `refuse()` returns True when the report is due: the first refusal of a reason, then at most
    once per `report_every` s (wall) per input, so a flood of bad messages costs a counter each.
    """

    report_every: float = 1.0
    clock: Callable[[], float] = time.monotonic
    received: dict = field(default_factory=dict)
    refused: dict = field(default_factory=dict)
    _reported: dict = field(default_factory=dict)
    _rate_ref: tuple = ((), 0.0)

    def got(self, name: str) -> None:
        self.received[name] = self.received.get(name, 0) + 1

    def refuse(self, name: str, reason: str) -> bool:
        key = f"{name}.{reason}"
        self.refused[key] = self.refused.get(key, 0) + 1
        now = self.clock()
        last = self._reported.get(key)
        if last is not None and now - last < self.report_every:
            return False
        self._reported[key] = now
        return True

    def values(self) -> dict:
        """Counters and, since the previous call, the rate of each input (msg/s)."""
        now = self.clock()
        (before, t0) = self._rate_ref
        prev = dict(before)
        out = {f"received.{k}": v for k, v in self.received.items()}
        out.update({f"refused.{k}": v for k, v in self.refused.items()})
        if t0 and now > t0:
            for k, v in self.received.items():
                out[f"rate_hz.{k}"] = round((v - prev.get(k, 0)) / (now - t0), 1)
        self._rate_ref = (tuple(self.received.items()), now)
        return out


@dataclass
class ClockGate:
    """A stream judged against the receiver's own clock (the controllers' states).

    Refused: a stamp more than `window_s` ahead of the clock; one more than `window_s` behind it
    when the clock is sim time (`sim`, lockstep: /clock is published just before the state) and
    it is not newer than the last stamp (newer ones are a lagging hot-standby node catching up:
    nothing bounds its lag behind the plant), or more than `late_s` (realtime, default
    max(window_s, LATE_S)) behind it when the stream has been on this clock; a repeat of the
    last stamp. A stamp
    before the last one that passes is a new run (`check` returns True: reset the filters).
    """

    window_s: float
    sim: bool
    late_s: float | None = None
    last: int = -1
    _on_clock: bool = False

    def check(self, stamp_ns: int, now_ns: int) -> bool:
        window_ns = self.window_s * NS
        late_s = self.window_s if self.sim else (self.late_s or max(self.window_s, LATE_S))
        if stamp_ns - now_ns > window_ns:
            raise Implausible("future", f"stamp {(stamp_ns - now_ns) * 1e-9:.4g} s ahead of this "
                              f"node's clock (limit {self.window_s:g} s)")
        behind = now_ns - stamp_ns > late_s * NS
        # lockstep: a state newer than the last answered is a lagging node catching up (nothing
        # bounds a hot-standby controller's lag behind the plant); only going back is refused
        if behind and (self._on_clock and not self.sim or self.sim and stamp_ns <= self.last):
            raise Implausible("stale", f"stamp {(now_ns - stamp_ns) * 1e-9:.4g} s behind this "
                              f"node's clock (limit {late_s:g} s)")
        if stamp_ns == self.last:
            raise Implausible("duplicate", f"stamp {stamp_ns} ns again")
        new_run = stamp_ns < self.last
        self.last = stamp_ns
        self._on_clock = abs(now_ns - stamp_ns) <= window_ns
        return new_run
