"""The damper command multiplexer's logic (no rclpy): which controller drives the dampers.

`DamperMux` is fed the controllers' commands, the plant's state stamps, select requests and a
wall-clock tick; it calls `forward(stamp_ns, effort)` with the command the dampers get,
`announce(name)` whenever the active controller changes, and `report(level, message, **values)`
for every event worth a /diagnostics entry. Times `now` are wall seconds (monotonic).

Lockstep (event-driven on stamps): the state stamped t_k opens step k; the active controller's
command stamped t_k is forwarded as soon as it is there (during a cross-fade also the outgoing
controller's). If it has not come `command_timeout` after the state, or is invalid, the fallback
controller takes over and its command for t_k is used (a controller that has never answered has
until `first_command_timeout` after it became active: its process may still be warming up).
Realtime: the active controller's newest command is forwarded when it arrives; a watchdog falls
back when it is older than `stale_after`.

Switches happen at a step boundary (on the next state; a request `name@T` on the first state
stamped >= T s) and cross-fade: u = (1 - w) u_old + w u_new with w rising from 1/N to 1 over the
N = crossfade_time / dt steps. A fall-back (the active controller failed, its command is gone)
cross-fades from the last forwarded command, held. No NaN is ever forwarded.

Inputs are checked with `cabrig_common.plausibility` before they count (issue 14): lockstep
states must be the step after the last (`SequenceGate`: a new sequence after `RESYNC_S` of
silence or on three refused consecutive steps), commands a step the mux has seen or the next
one (at most RECENT_STEPS old); realtime stamps at most stale_after ahead of `stamp_clock` and
LATE_S behind it. A refused input is counted by reason and reported (at most once a second per
input and reason), and moves nothing. Newest
valid wins: an invalid command never displaces a valid one of the same or a newer step, and an
older valid one never replaces a newer.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from cabrig_common.names import DT_NS
from cabrig_common.plausibility import (
    ECHO_CHARS,
    HORIZON_S,
    LATE_S,
    MAX_TEXT,
    Implausible,
    InputStats,
    SequenceGate,
    check_steps,
    check_window,
    echo,
)

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
RECENT_STEPS = 40  # lockstep: a controller "runs" if it answered one of the last 40 states (0.1 s)
RECENT_NS = RECENT_STEPS * DT_NS
SHAPES = ("smooth", "linear")
RESYNC_S = 1.0  # wall s without an accepted state after which a lockstep state may start anew


def blend_weight(fraction: float, shape: str) -> float:
    """Weight of the incoming command at `fraction` (0..1) of the cross-fade.

    linear: w = f; smooth: w = 3f^2 - 2f^3 (zero slope at both ends, so the force rate does not
    jump at the start or end of the fade).
    """
    f = min(1.0, max(0.0, fraction))
    return f if shape == "linear" else f * f * (3.0 - 2.0 * f)


def parse_request(text: str, max_s: float = HORIZON_S) -> tuple[str, int | None]:
    """A select request: `name` (switch at the next step) or `name@T` (at the first step with
    stamp >= T seconds, 0 <= T <= max_s). Raises ValueError (with at most a bounded echo of the
    text) for a malformed, oversized or implausible one."""
    if len(text) > MAX_TEXT:
        raise ValueError(f"request of {len(text)} characters (at most {MAX_TEXT})")
    name, sep, at = text.strip().partition("@")
    if not name:
        raise ValueError(f"empty controller name in {echo(text)}")
    if not sep:
        return name, None
    try:
        t = float(at)
    except ValueError:
        raise ValueError(f"switch time {echo(at)} is not a number") from None
    if not (math.isfinite(t) and 0 <= t <= max_s):
        raise ValueError(f"switch time must be finite, >= 0 and <= {max_s:.10g} s, got {echo(at)}")
    return name, round(t * 1e9)


@dataclass
class Latest:
    """The newest command of one controller."""

    stamp: int = -1  # ns; -1: none yet
    effort: Sequence[float] | None = None  # N per corner (fl fr rl rr); None: invalid
    problem: str = ""  # why the newest command is invalid
    wall: float = -math.inf  # wall time the newest valid command arrived


@dataclass
class Fade:
    """A cross-fade in progress towards the active controller."""

    source: str | None  # the outgoing controller, or None: fade from `hold`
    hold: list  # the outgoing command, held when the source has nothing for the step
    start: int | None = None  # stamp of the first faded command


class DamperMux:
    """Chooses, blends and guards the command that goes to the dampers."""

    def __init__(self, controllers: Sequence[str], initial: str, fallback: str, *,
                 crossfade_time: float, shape: str, command_timeout: float, stale_after: float,
                 realtime: bool, first_command_timeout: float = 0.0, forward: Callable,
                 announce: Callable, report: Callable, has_publisher: Callable[[str], bool],
                 stamp_clock: Callable[[], int] | None = None):
        self.latest = {name: Latest() for name in controllers}
        self.controllers = tuple(controllers)
        self.active = initial
        self.fallback = fallback
        self.crossfade_time = crossfade_time  # s
        self.shape = shape
        self.command_timeout = command_timeout  # wall s (lockstep)
        self.first_command_timeout = first_command_timeout  # wall s, a controller's first answer
        self.stale_after = stale_after  # wall s (realtime)
        self.realtime = realtime
        self._forward, self._announce, self._report = forward, announce, report
        self._has_publisher = has_publisher
        # realtime: ns on the stamps' clock (the node: time.time_ns); None: `now` seconds
        self._stamp_clock = stamp_clock
        self.stats = {"forwarded": 0, "switches": 0, "fallbacks": 0, "select_refused": 0,
                      "invalid_commands": 0, "timeouts": 0, "skipped_steps": 0,
                      "implausible": 0}
        self.inputs = InputStats()
        self.gate = SequenceGate(resync_s=RESYNC_S)
        self.last_out = [0.0, 0.0, 0.0, 0.0]  # the last forwarded command, N
        self.last_stamp = -1  # its stamp
        self.fade: Fade | None = None
        self.request: tuple[str, int | None] | None = None  # accepted, not yet applied
        self.pending: int | None = None  # lockstep: stamp of the step waiting for a command
        self.pending_wall = 0.0
        self._pending_reported = False
        self._stale_reported = False  # realtime: the silent fallback has been reported
        self.last_state_stamp = -1
        self.last_state_wall = -math.inf
        self.active_since = -math.inf  # wall time the active controller became responsible

    # ---- inputs -------------------------------------------------------------------------
    def start(self, now: float) -> None:
        self.active_since = now
        self._announce(self.active)

    def state(self, stamp: int, now: float) -> None:
        """The plant published its state stamped `stamp` (ns): a step boundary."""
        self.inputs.got("state")
        try:
            if self.realtime:
                self._check_window(stamp, now)
                expected = True
            else:
                expected = self.gate.check(stamp, now)
        except Implausible as exc:
            return self.refuse_input("state", exc)
        if self.realtime and now - self.last_state_wall > self.stale_after:
            self.active_since = now  # the stream (re)starts: the watchdog counts from here
        self.last_state_wall = now
        if not self.realtime:
            if not expected and self.last_state_stamp >= 0:
                self._report(WARN, f"state stream restarted at t = {stamp * 1e-9:.4f} s after "
                                   f"{RESYNC_S:g} s without a state: new run")
                self.last_stamp, self.pending, self.fade = -1, None, None
                for rec in self.latest.values():  # commands ahead of the new run: the old run's
                    if rec.stamp > stamp:
                        rec.stamp, rec.effort, rec.problem = -1, None, ""
            if self.pending is not None:  # the plant went on without our command (fail-safe)
                self.stats["skipped_steps"] += 1
                self._report(WARN, f"step t = {self.pending * 1e-9:.4f} s passed without a "
                                   "forwarded command", skipped_steps=self.stats["skipped_steps"])
        self.last_state_stamp = stamp
        if self.request is not None and (self.request[1] is None or stamp >= self.request[1]):
            self._apply(now)
        if not self.realtime:
            self.pending, self.pending_wall, self._pending_reported = stamp, now, False
            self._try_emit()

    def _check_window(self, stamp: int, now: float) -> None:
        clock = self._stamp_clock() if self._stamp_clock else round(now * 1e9)
        check_window(stamp, clock, max(self.stale_after, LATE_S), self.stale_after)

    def admit(self, name: str, stamp: int, now: float) -> bool:
        """Is a command of controller `name` stamped `stamp` plausible now? (Counted; cheap:
        the node asks before it decodes the message.)"""
        self.inputs.got(name)
        try:
            if self.realtime:
                self._check_window(stamp, now)
            elif stamp > DT_NS:  # a step it has seen (<= RECENT_STEPS old) or the next one;
                k = self.last_state_stamp // DT_NS  # steps 0 and 1 may start a new run
                check_steps(stamp, max(0, k - RECENT_STEPS), max(k, 0) + 1)
            elif stamp not in (0, DT_NS):
                raise Implausible("off_grid", f"stamp {stamp} ns is not k * {DT_NS} ns")
        except Implausible as exc:
            self.refuse_input(name, exc)
            return False
        return True

    def refuse_input(self, name: str, exc: Implausible) -> None:
        """Count a refused input; report it unless the same was reported within a second."""
        self.stats["implausible"] += 1
        if self.inputs.refuse(name, exc.reason):
            self._report(WARN, f"{name} refused ({exc.reason}): {exc}",
                         implausible=self.stats["implausible"])

    def command(self, name: str, stamp: int, effort, problem: str, now: float,
                admitted: bool = False) -> None:
        """Controller `name` sent `effort` (None when invalid, `problem` says why) for `stamp`
        (`admitted`: `admit()` has passed it already)."""
        if not admitted and not self.admit(name, stamp, now):
            return
        rec = self.latest[name]
        if effort is None:
            self.stats["invalid_commands"] += 1
            if rec.effort is not None and rec.stamp >= stamp:  # newest valid wins
                if self.inputs.refuse(name, "invalid"):
                    self._report(WARN, f"controller {name} sent an invalid command ({problem}) "
                                 f"after a valid one for t = {rec.stamp * 1e-9:.4f} s: kept",
                                 invalid_commands=self.stats["invalid_commands"])
                return
            rec.stamp, rec.effort = stamp, effort
            new = problem != rec.problem
            rec.problem = problem
            if self.fade is not None and self.fade.source == name:
                self.fade.source = None  # fade on from its last good command
            if name == self.active and name != self.fallback:
                self._fault(f"sent an invalid command ({problem})", now)
                if not self.realtime:
                    self._try_emit()
            elif new and self.inputs.refuse(name, "invalid"):
                self._report(WARN, f"controller {name} sent an invalid command ({problem})",
                             invalid_commands=self.stats["invalid_commands"])
            return
        if rec.effort is not None and stamp < rec.stamp:
            return  # older than the newest valid one: not newer information
        rec.stamp, rec.effort = stamp, effort
        rec.problem, rec.wall = "", now
        if name == self.active:
            self._stale_reported = False
        if self.realtime:
            if name == self.active and stamp > self.last_stamp:
                self._emit(stamp, effort)
        elif stamp == self.pending and (name == self.active or
                                        (self.fade is not None and name == self.fade.source)):
            self._try_emit()

    def select(self, text: str, now: float) -> None:
        """A request on the select topic: validate it, then switch at the next step boundary."""
        self.inputs.got("select")
        max_s = HORIZON_S
        if self.realtime:
            max_s += (self._stamp_clock() if self._stamp_clock else now * 1e9) * 1e-9
        try:
            name, at = parse_request(text, max_s)
        except ValueError as exc:
            return self._refuse(text, f"malformed request: {exc}", "malformed")
        if name not in self.latest:
            return self._refuse(name, f"unknown controller; valid: {', '.join(self.controllers)}",
                                "unknown")
        if at is None:
            why = self.not_running(name, now)
            if why:
                return self._refuse(name, f"not running: {why}", "not_running")
        self.request = (name, at)
        when = "at the next step" if at is None else f"at t = {at * 1e-9:g} s"
        self._report(OK, f"switch to {name} accepted, {when}")
        if at is None and self._stream_idle(now):
            self._apply(now)  # no step is coming to wait for

    def tick(self, now: float) -> None:
        """Wall-clock watchdog; call it every few milliseconds."""
        if self.realtime:
            live = now - self.last_state_wall <= self.stale_after
            ref = max(self.latest[self.active].wall, self.active_since)
            if live and now - ref > self.stale_after and not self._stale_reported:
                self.stats["timeouts"] += 1
                why = (f"sent no command for {(now - ref) * 1e3:.1f} ms "
                       f"(stale_after {self.stale_after * 1e3:g} ms)")
                if self.active != self.fallback:
                    self._fault(why, now)
                else:  # nothing left to fall back to: say so once, until it answers again
                    self._stale_reported = True
                    self._report(ERROR, f"fallback controller {self.fallback} {why}: the "
                                        "plant's stale-command fail-safe applies")
        elif self.pending is not None and now > self._deadline():
            t = self.pending * 1e-9
            if self.latest[self.active].stamp != self.pending:
                if self.active != self.fallback:
                    self.stats["timeouts"] += 1
                    self._fault(f"did not answer the state t = {t:.4f} s within "
                                f"{now - self.pending_wall:.3g} s", now)
                    self.pending_wall = now
                    self._try_emit()
                elif not self._pending_reported:
                    self.stats["timeouts"] += 1
                    self._pending_reported = True
                    self._report(ERROR, f"fallback controller {self.fallback} did not answer "
                                        f"t = {t:.4f} s either: no command forwarded yet",
                                 timeouts=self.stats["timeouts"])
            elif self.fade is not None and self.fade.source is not None:
                self._report(WARN, f"outgoing controller {self.fade.source} did not answer "
                                   f"t = {t:.4f} s: fading from its last command")
                self.fade.source = None
                self._try_emit()
        if self.request is not None and self.request[1] is None and self._stream_idle(now):
            self._apply(now)

    # ---- decisions ----------------------------------------------------------------------
    def not_running(self, name: str, now: float) -> str:
        """Why controller `name` cannot take over now ('' when it can)."""
        if not self._has_publisher(name):
            return "no publisher on its command topic"
        rec = self.latest[name]
        if rec.effort is None and rec.stamp >= 0:
            return f"its newest command is invalid ({rec.problem})"
        if self.realtime:
            if now - self.last_state_wall <= self.stale_after and now - rec.wall > self.stale_after:
                return f"no command within the last {self.stale_after * 1e3:g} ms"
        elif 0 <= self.last_state_stamp and rec.stamp < self.last_state_stamp - RECENT_NS:
            return ("no command received yet" if rec.stamp < 0 else
                    f"it has not answered the last {RECENT_STEPS} states")
        return ""

    def _deadline(self) -> float:
        """Lockstep: wall time by which the active controller must have answered the pending
        state. A controller that has never answered gets until `first_command_timeout` after it
        became active (its process may still be warming up)."""
        deadline = self.pending_wall + self.command_timeout
        if self.latest[self.active].wall == -math.inf:
            deadline = max(deadline, self.active_since + self.first_command_timeout)
        return deadline

    def _stream_idle(self, now: float) -> bool:
        idle = self.stale_after if self.realtime else self.command_timeout
        return self.pending is None and now - self.last_state_wall > idle

    def _refuse(self, name: str, why: str, kind: str = "not_running") -> None:
        """Count a refused request; report it unless one of the same kind was reported within
        the last second (a flood of requests costs a counter each)."""
        self.stats["select_refused"] += 1
        if not self.inputs.refuse("select", kind):
            return
        self._report(WARN, f"select {echo(name)} refused: {why}; {self.active} stays active",
                     refused=name[:ECHO_CHARS], select_refused=self.stats["select_refused"])

    def _apply(self, now: float) -> None:
        name, at = self.request
        self.request = None
        if name == self.active:
            self._announce(name)  # confirm
            return
        if at is not None:
            why = self.not_running(name, now)
            if why:
                return self._refuse(name, f"not running: {why}")
        self.stats["switches"] += 1
        self._switch(name, self.active if self.fade is None else None, now)

    def _fault(self, why: str, now: float) -> None:
        """The active controller failed: the fallback takes over, faded from the held command."""
        failed = self.active
        if failed == self.fallback:
            self._report(ERROR, f"fallback controller {failed} {why}")
            return
        self.stats["fallbacks"] += 1
        self._report(ERROR, f"controller {failed} {why}: falling back to {self.fallback}",
                     fallbacks=self.stats["fallbacks"])
        if self.request is not None and self.request[0] == failed:
            self.request = None
        self._switch(self.fallback, None, now)

    def _switch(self, name: str, source: str | None, now: float) -> None:
        self.fade = (Fade(source, list(self.last_out))
                     if self.crossfade_time > 0 and self.last_stamp >= 0 else None)
        self.active, self.active_since = name, now
        self._announce(name)

    def _try_emit(self) -> None:
        """Lockstep: forward the command for the pending step if everything it needs is there."""
        rec = self.latest[self.active]
        if self.pending is None or rec.stamp != self.pending or rec.effort is None:
            return
        fade = self.fade
        if fade is not None and fade.source is not None and \
                self.latest[fade.source].stamp != self.pending:
            return  # wait for the outgoing controller's command for this step too
        self._emit(self.pending, rec.effort)
        self.pending = None

    def _emit(self, stamp: int, effort) -> None:
        fade = self.fade
        if fade is None:
            out = effort
        else:
            if fade.source is not None:
                src = self.latest[fade.source]
                if src.effort is not None:
                    fade.hold[:] = src.effort
            if fade.start is None:
                fade.start = stamp
            frac = (stamp - fade.start + DT_NS) / (self.crossfade_time * 1e9)
            w = blend_weight(frac, self.shape)
            out = [h + w * (e - h) for h, e in zip(fade.hold, effort, strict=True)]
            if frac >= 1.0:
                self.fade = None
        if not all(map(math.isfinite, out)):  # cannot happen with checked inputs; never forward
            self._report(ERROR, f"non-finite blended command {list(out)} dropped")
            return
        self.last_out[:] = out
        self.last_stamp = stamp
        self.stats["forwarded"] += 1
        self._forward(stamp, self.last_out)
