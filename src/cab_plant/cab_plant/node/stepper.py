"""What plant_node's two modes share (no rclpy): the held damper command and its fail-safe, one
model step, the state's publication and the end of the run, road starvation episodes, the
recorder's progress. `Lockstep` and `Realtime` add how a step is triggered.

The node hands in the model (`cab_plant.truck.TruckModel`), its live parameter values (read at
each use: some change while running; the names of `cab_plant.node.params`), a monotonic wall
clock `clock()` (s) and four outlets:
`publish(frame, stamp_ns)` sends the model's SensorFrame of a step, `report(level, message,
at_once=False)` sets the /diagnostics status (WARN: a problem, published and logged at once),
`log(message)` writes an info line, `warn(kind, message)` a warning about a refused input of
`kind` (command, road, progress) that the node throttles per kind.
Counters and key values go into `values` (the node passes its Diagnostics' dict).
"""

from collections.abc import Callable

import numpy as np

from cabrig_common import names
from cabrig_common.plausibility import Implausible, check_steps

OK, WARN = 0, 1  # levels of report()
STARTING, RUNNING, ENDING = "starting", "running", "ending"
COUNTERS = ("timeouts", "road_starvation", "stale_commands", "failsafe_count", "failsafe_steps",
            "rejected_commands")


def end_step(duration: float) -> int | None:
    """The last step of a run of `duration` s (None: run until stopped)."""
    return round(duration / names.DT) if duration > 0 else None


class Stepper:
    """The plant's step bookkeeping: `k` is the step whose state was (or is about to be)
    published; `phase` is STARTING, RUNNING or ENDING."""

    def __init__(self, model, params: dict, *, recorder: bool, clock: Callable[[], float],
                 publish: Callable, report: Callable, log: Callable, warn: Callable,
                 values: dict | None = None):
        self.model = model
        self.params = params
        self.recorder = recorder  # wait_for_recorder: the recorder's progress is followed
        self._clock = clock
        self._publish_frame, self._report = publish, report
        self._log, self._warn = log, warn
        self.values = {} if values is None else values
        # the command the dampers get: the last valid one, held
        self.held = np.zeros(4)
        self.have_valid = False  # a valid command has ever come
        self.invalid_run = 0  # consecutive invalid commands
        self.cmd_failsafe = True  # fail-safe because of invalid commands / none yet
        self.failsafe = False  # the dampers were in fail-safe in the last step
        self.road0 = None  # RoadInput at t_k
        self.starving = False  # the last step was starved too (one report per episode)
        self.k = 0
        self.phase = STARTING
        self.end_at = None  # wall time the run may end (ENDING)
        self.recorder_k = -1  # newest step the recorder has stored
        for key in COUNTERS:
            self.values[key] = 0
        self.values["failsafe"] = False

    def _count(self, key: str) -> None:
        self.values[key] = int(self.values.get(key, 0)) + 1

    # ---------------------------------------------------------------- input
    def reject(self, reason: str, text: str) -> None:
        """Count a refused command; it changes nothing else."""
        self._count("rejected_commands")
        self._count(f"rejected_commands.{reason}")
        self.values["last_rejected_command"] = f"{reason}: {text[:120]}"
        self._warn("command", f"command rejected ({reason}): {text}")

    def _take(self, effort, problem: tuple[str, str] | None) -> bool:
        """A command's content: a valid `effort` (N, fl fr rl rr) replaces the held command; an
        invalid one (`problem` = (reason, text)) is counted and the held command stays until
        `failsafe_after` in a row. True when it was valid."""
        if problem is not None:
            self.reject(*problem)
            self.invalid_run += 1
            if not self.have_valid or self.invalid_run >= self.params["failsafe_after"]:
                self.cmd_failsafe = True
            return False
        self.held = np.array(effort)
        self.have_valid = True
        self.invalid_run = 0
        self.cmd_failsafe = False
        return True

    def _cmd_why(self) -> str:
        if not self.have_valid:
            return "no valid command yet"
        return f"{self.invalid_run} invalid commands in a row"

    def road_rejected(self, topic: str, reason: str, text: str) -> None:
        """Count a refused road sample; it is never used."""
        self._count(f"rejected_road.{reason}")
        self.values["last_rejected_road"] = f"{topic} {reason}: {text[:120]}"
        self._warn("road", f"{topic} sample rejected ({reason}): {text}")

    def progress(self, stamp_ns: int) -> bool:
        """The recorder has stored the state stamped `stamp_ns`; a step not yet published is
        refused (counted). True when taken."""
        try:
            k = check_steps(stamp_ns, 0, self.k)
        except Implausible as exc:
            self._count(f"rejected_progress.{exc.reason}")
            self._warn("progress", f"recorder progress rejected: {exc}")
            return False
        self.recorder_k = max(self.recorder_k, k)
        return True

    # ---------------------------------------------------------------- stepping
    def _begin(self, road0) -> None:
        """The start conditions hold: step 0 from the road input `road0`; publish state 0."""
        self.road0 = road0
        self.phase = RUNNING
        self._report(OK, "running")
        self._log("inputs present; running")
        self._publish()

    def _publish(self) -> None:
        """Publish the state of step k (the mode's stamp) and arm what follows."""
        raise NotImplementedError

    def _set_failsafe(self, on: bool, why: str) -> None:
        if on:
            self._count("failsafe_steps")
        if on == self.failsafe:
            return
        self.failsafe = on
        self.values["failsafe"] = on
        if on:
            self._count("failsafe_count")
            self._report(WARN, f"dampers fail-safe at t = {self.model.t:.4f} s: {why}")
        else:
            self._report(OK, "running")
            self._log(f"dampers back under command at t = {self.model.t:.4f} s")

    def _advance(self, road1, failsafe: bool, why: str) -> None:
        """Integrate one step with the held command (or fail-safe); k += 1."""
        self._set_failsafe(failsafe, why)
        self.model.step(self.held, self.road0, road1, failsafe)
        self.road0 = road1
        self.k += 1
        self.values["steps"] = self.k

    def _check_end(self) -> None:
        """After publishing the state of step k: the run ends after its last step."""
        last = end_step(self.params["duration"])
        if last is not None and self.k >= last:
            self.phase = ENDING
            self.end_at = self._clock() + self.params["end_grace"]
            self.values["sim_time_s"] = round(self.k * names.DT, 4)
            self._report(OK, f"finished {self.k} steps ({self.model.t:.3f} s)", at_once=True)
            self._log(f"duration reached after {self.k} steps; ending")

    def _road_back(self) -> None:
        """The road sample of this step came: end a starvation episode (status back to OK)."""
        if self.starving:
            self.starving = False
            if not self.failsafe:
                self._report(OK, "running")
            self._log(f"road samples again at t = {self.model.t:.4f} s")

    def _starved(self, text: str) -> None:
        """Count a step without its road sample; report it at once unless it continues a
        starvation already reported (consecutive steps)."""
        self._count("road_starvation")
        if not self.starving:
            self.starving = True
            self._report(WARN, f"road starvation at t = {self.model.t:.4f} s: {text}; "
                         "holding the last sample")

    # ---------------------------------------------------------------- wall-clock watch
    def watch(self) -> bool:
        """The wall-clock check (every few ms): True once the run is over (exit 0)."""
        if self.phase != ENDING:
            return False
        now = self._clock()
        return now >= self.end_at and self._recorder_caught_up(now)

    def _recorder_caught_up(self, now: float) -> bool:
        """At the end, give the recorder up to step_timeout to store the last state."""
        if not self.recorder or self.recorder_k >= self.k:
            return True
        return now - self.end_at > self.params["step_timeout"]
