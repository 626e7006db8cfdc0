"""plant_node's stepping without processes: the lockstep protocol (`cab_plant.node.lockstep`)
and the realtime tick (`cab_plant.node.realtime`) on the real truck model, with a test clock.

Expected values come from the protocol (docs/cab_plant.md#plant_node) and from the model
itself stepped offline with the inputs the protocol should have given it; with the ideal
actuator (`active_ideal`) the force at t_k+1 is exactly the command of step k, and fail-safe
is the passive curve at the relative velocity.
"""

import math
import subprocess
import sys

import numpy as np
import pytest

from cab_plant.hardware import Hardware
from cab_plant.node.lockstep import Lockstep
from cab_plant.node.params import PARAMS
from cab_plant.node.realtime import LatencyHistogram, Realtime
from cab_plant.node.road import road_input
from cab_plant.node.stepper import ENDING, OK, RUNNING, STARTING, WARN
from cab_plant.params import truck_params
from cab_plant.truck import TruckModel
from cabrig_common import names
from cabrig_common.plausibility import MAX_LOOKAHEAD_STEPS
from cabrig_common.vehicle import load_vehicle

DT_NS = names.DT_NS
VEHICLE = load_vehicle()
DEFAULTS = {p.name: p.default for p in PARAMS}


def road(k: int):
    """A 1.5 Hz, 10 mm sine under the left wheels, still on the right: (z, zdot, steering)."""
    w, t = 2 * math.pi * 1.5, k * names.DT
    z = (0.01 * math.sin(w * t), 0.0, 0.01 * math.sin(w * (t - 0.2)), 0.0)
    zdot = (0.01 * w * math.cos(w * t), 0.0, 0.01 * w * math.cos(w * (t - 0.2)), 0.0)
    return z, zdot, 0.001 * k


def force(k: int) -> tuple:
    """A command that differs from step to step (N, fl fr rl rr)."""
    return (400.0 + k, -400.0 - k, 300.0, 200.0 + 10.0 * k)


class WallClock:
    """Wall time (monotonic s) the test moves on by hand."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class Rig:
    """A plant core with its outlets recorded: `sent` (stamp, frame), `reports`, `logs`,
    `warnings`, `values` (the /diagnostics keys)."""

    def __init__(self, mode=Lockstep, recorder=False, hardware="active_ideal", **params):
        self.clock = WallClock()
        self.params = DEFAULTS | params
        self.model = TruckModel(VEHICLE, hardware)
        self.sent, self.reports, self.logs, self.warnings = [], [], [], []
        extra = {"wall_ns": self.wall_ns} if mode is Realtime else {}
        self.plant = mode(self.model, self.params, recorder=recorder, clock=self.clock,
                          publish=lambda frame, stamp: self.sent.append((stamp, frame)),
                          report=lambda level, text, at_once=False:
                          self.reports.append((level, text)),
                          log=self.logs.append,
                          warn=lambda kind, text: self.warnings.append((kind, text)),
                          **extra)
        self.values = self.plant.values

    def wall_ns(self) -> int:
        return round(self.clock.t * 1e9)

    def road(self, k: int, posts=True, steering=True) -> None:
        z, zdot, angle = road(k)
        if posts:
            self.plant.posts(k * DT_NS, z, zdot)
        if steering:
            self.plant.steering(k * DT_NS, angle)

    def start(self, ahead: int = 20) -> None:
        for k in range(ahead + 1):
            self.road(k)
        assert self.plant.missing() == []
        self.plant.start()

    def answer(self, effort=None) -> None:
        """The command for the newest published state (what damper_mux sends)."""
        k = self.sent[-1][0] // DT_NS
        self.plant.command(k * DT_NS, force(k) if effort is None else effort)

    def stamps(self) -> list[int]:
        return [s // DT_NS for s, _ in self.sent]

    def wait(self, s: float) -> bool:
        self.clock.t += s
        return self.plant.watch()


def offline(steps, hardware="active_ideal"):
    """The frames the model gives stepped directly: `steps` = [(command, road_k index,
    road_k+1 index, failsafe)]; the frame of t_0 first."""
    model = TruckModel(VEHICLE, hardware)
    frames = [model.sensors()]
    for cmd, k0, k1, fs in steps:
        model.step(np.array(cmd), road_input(*road(k0)), road_input(*road(k1)), fs)
        frames.append(model.sensors())
    return frames


def same(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in
               ("upper_z", "upper_v", "lower_z", "lower_v", "damper_force", "end_stop_force"))


def passive_force(frame) -> np.ndarray:
    """The fail-safe force of the ideal actuators: the passive curve at the relative velocity."""
    return Hardware([truck_params(VEHICLE)], "active_ideal").passive_force(
        np.array([frame.rel_v]))[0]


def test_the_core_imports_no_rclpy():
    code = ("import sys, cab_plant.node.lockstep, cab_plant.node.realtime; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces',"
            " 'sensor_msgs')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out


def test_start_waits_for_the_road_of_steps_0_and_1():
    r = Rig()
    assert r.plant.missing() == ["road posts for step 0", "road steering for step 0",
                                 "road posts for step 1", "road steering for step 1"]
    r.road(0)
    r.road(1, steering=False)
    assert r.plant.missing() == ["road steering for step 1"]
    r.plant.command(0, force(0))  # before the start: no state to answer
    assert r.values["rejected_commands.unexpected_stamp"] == 1
    assert r.plant.phase == STARTING and r.sent == []
    r.road(1, posts=False)
    r.plant.start()
    assert r.plant.phase == RUNNING and r.stamps() == [0]
    assert (OK, "running") in r.reports and "inputs present; running" in r.logs


def test_the_command_answering_state_k_acts_in_step_k():
    r = Rig()
    r.start(ahead=3)
    for k in range(30):
        assert r.stamps() == list(range(k + 1))
        r.plant.command(k * DT_NS, force(k))
        if k + 1 > 3:  # the road of k+1 has not come: the step waits for it
            assert len(r.sent) == k + 1 and r.plant.have_cmd
            r.road(k + 1)
        assert r.stamps() == list(range(k + 2))
        # the ideal actuator applies at t_k+1 exactly what step k was commanded
        assert r.sent[-1][1].damper_force == pytest.approx(force(k), abs=1e-9)
    want = offline([(force(k), k, k + 1, False) for k in range(30)])
    assert all(same(f, w) for (_, f), w in zip(r.sent, want, strict=True))
    assert r.values["timeouts"] == 0 and r.values["rejected_commands"] == 0
    assert r.values["failsafe"] is False and r.values["steps"] == 30


def test_a_missing_command_steps_fail_safe_after_step_timeout():
    r = Rig(step_timeout=0.5)
    r.start()
    for _ in range(5):
        r.answer()
    assert r.stamps()[-1] == 5  # state 5 published: no answer comes
    assert not r.wait(0.499) and len(r.sent) == 6  # before the deadline: nothing
    r.wait(0.002)
    assert r.stamps()[-1] == 6  # stepped anyway
    assert r.values["timeouts"] == 1 and r.values["failsafe"] is True
    assert r.values["failsafe_count"] == 1 and r.values["failsafe_steps"] == 1
    assert r.reports[-1] == (WARN, "dampers fail-safe at t = 0.0125 s: no command for step 5 "
                                   "within step_timeout")
    frame = r.sent[-1][1]
    assert frame.damper_force == pytest.approx(passive_force(frame), abs=1e-9)
    assert all(abs(frame.damper_force - force(4)) > 50)  # not the held command
    # the same step offline: the held command of step 4, fail-safe
    want = offline([(force(k), k, k + 1, False) for k in range(5)] + [(force(4), 5, 6, True)])
    assert same(frame, want[6])
    # the next deadline counts from state 6; its command ends the fail-safe
    assert not r.wait(0.499) and r.stamps()[-1] == 6
    r.answer()
    assert r.values["failsafe"] is False and r.values["timeouts"] == 1
    assert r.reports[-1] == (OK, "running")
    assert r.logs[-1] == "dampers back under command at t = 0.0150 s"
    assert r.sent[-1][1].damper_force == pytest.approx(force(6), abs=1e-9)
    # a late answer to step 5 is refused and moves nothing
    r.plant.command(5 * DT_NS, force(99))
    assert r.values["rejected_commands.unexpected_stamp"] == 1 and r.stamps()[-1] == 7


def test_a_late_early_or_second_command_is_refused_and_moves_nothing():
    r = Rig()
    r.start(ahead=4)
    for _ in range(4):
        r.answer()
    assert r.stamps()[-1] == 4  # the road of step 5 has not come: step 4 waits for it
    held = r.plant.held.copy()
    for stamp in (2 * DT_NS, 5 * DT_NS, 3600 * 10**9):  # late, early, far in the future
        r.plant.command(stamp, force(99))
    r.answer()
    r.plant.command(4 * DT_NS, force(98))  # a second answer to step 4
    assert r.values["rejected_commands.unexpected_stamp"] == 4
    assert r.values["rejected_commands"] == 4
    assert r.values["last_rejected_command"].endswith("(already answered)")
    assert [kind for kind, _ in r.warnings] == ["command"] * 4
    assert r.stamps()[-1] == 4 and np.array_equal(r.plant.held, force(4))
    assert not np.array_equal(held, r.plant.held)
    r.road(5)
    assert r.stamps()[-1] == 5  # the first answer acts, not the refused ones
    assert r.sent[-1][1].damper_force == pytest.approx(force(4), abs=1e-9)


def test_invalid_commands_are_held_then_fail_safe():
    r = Rig(failsafe_after=3)
    r.start()
    r.answer()
    for _ in range(2):  # two invalid in a row: the last valid command is held
        r.plant.command(r.sent[-1][0], None, ("not_finite", "effort is not finite"))
        assert r.sent[-1][1].damper_force == pytest.approx(force(0), abs=1e-9)
    r.plant.command(r.sent[-1][0], None, ("not_finite", "effort is not finite"))
    assert r.values["failsafe"] is True and r.values["rejected_commands.not_finite"] == 3
    assert r.reports[-1] == (WARN, "dampers fail-safe at t = 0.0075 s: 3 invalid commands in a "
                                   "row")
    r.plant.command(None, None, ("malformed", "12 bytes"))  # no stamp: no step answered
    assert r.values["rejected_commands.malformed"] == 1 and r.stamps()[-1] == 4
    r.answer()
    assert r.values["failsafe"] is False and r.values["failsafe_count"] == 1
    assert r.values["timeouts"] == 0


def test_road_samples_must_be_plausible_and_the_first_holds():
    r = Rig()
    r.start(ahead=2)
    z, zdot, _ = road(3)
    bad = {"off_grid": 3 * DT_NS + 1, "future": (MAX_LOOKAHEAD_STEPS + 1) * DT_NS,
           "beyond_horizon": 10**23, "late": 0, "duplicate": 2 * DT_NS}
    for stamp in bad.values():
        r.plant.posts(stamp, (1.0,) * 4, (1.0,) * 4)
        r.plant.steering(stamp, 1.0)
    for reason in bad:
        assert r.values[f"rejected_road.{reason}"] == 2, reason
    assert "(plant at step 0)" in r.values["last_rejected_road"]
    assert {kind for kind, _ in r.warnings} == {"road"}
    r.plant.posts(MAX_LOOKAHEAD_STEPS * DT_NS, z, zdot)  # as far ahead as allowed: taken
    assert "rejected_road.future" not in r.values or r.values["rejected_road.future"] == 2
    r.plant.road_rejected(names.ROAD_POSTS, "not_finite", "position is not finite")
    assert r.values["rejected_road.not_finite"] == 1
    for k in range(3):
        r.answer()
        r.road(k + 3)
    # the refused samples were never used: the same as the model fed the good road
    want = offline([(force(k), k, k + 1, False) for k in range(3)])
    assert all(same(f, w) for (_, f), w in zip(r.sent, want, strict=True))
    # once step 1 is integrated, a sample for it is late
    r.plant.steering(1 * DT_NS, 0.0)
    assert r.values["rejected_road.late"] == 3


def test_road_starvation_holds_the_road_and_reports_once_per_episode():
    r = Rig(step_timeout=0.5)
    r.start(ahead=5)
    for _ in range(5):
        r.answer()
    r.answer()  # the command for step 5 came, the road of step 6 does not
    assert r.stamps()[-1] == 5 and not r.wait(0.3)
    r.road(6, posts=False)  # the steering comes, the posts do not
    r.wait(0.3)
    assert r.stamps()[-1] == 6 and r.values["road_starvation"] == 1
    assert r.reports[-1] == (WARN, "road starvation at t = 0.0125 s: no posts sample for step 6 "
                                   "within step_timeout; holding the last sample")
    assert r.values["failsafe"] is False and r.values["timeouts"] == 0  # the command came
    r.answer()
    r.wait(0.6)  # starved again: no second report of the episode
    assert r.stamps()[-1] == 7 and r.values["road_starvation"] == 2
    assert r.values["timeouts"] == 0 and r.values["failsafe"] is False
    r.wait(0.6)  # and no command either
    assert r.stamps()[-1] == 8 and r.values["road_starvation"] == 3
    assert r.values["timeouts"] == 1 and r.values["failsafe"] is True
    starved = [t for _, t in r.reports if t.startswith("road starvation")]
    assert len(starved) == 1
    # the held road: road_k+1 = road_k for the starved steps (6, 7 and 8 ran on the road of 5)
    steps = [(force(k), k, k + 1, False) for k in range(5)]
    steps += [(force(5), 5, 5, False), (force(6), 5, 5, False), (force(6), 5, 5, True)]
    want = offline(steps)
    assert all(same(f, w) for (_, f), w in zip(r.sent, want, strict=True))
    r.answer()
    r.road(10)
    assert r.stamps()[-1] == 8  # the road of step 9 is still missing
    r.road(9)  # the road again: the step runs at once, the episode ends
    assert r.stamps()[-1] == 9
    assert r.logs[-2:] == ["road samples again at t = 0.0200 s",
                           "dampers back under command at t = 0.0200 s"]
    assert r.values["failsafe"] is False and r.values["road_starvation"] == 3
    r.answer()
    assert r.stamps()[-1] == 10 and r.values["road_starvation"] == 3


def test_recorder_lead_is_bounded_and_a_silent_recorder_is_waited_for():
    r = Rig(recorder=True, recorder_max_lead=10, step_timeout=0.5)
    r.start(ahead=40)
    for _ in range(10):
        r.answer()
    # states 0..9: at most 10 ahead of "nothing stored" (step -1); step 10 is held back
    assert r.stamps() == list(range(10)) and r.values["recorder_waits"] == 1
    assert r.plant.k == 10 and r.plant.blocked_since is not None
    # a silent recorder: reported every step_timeout, the plant keeps waiting (no fail-safe)
    for n in range(1, 4):
        r.wait(0.51)
        assert r.reports[-1] == (WARN, "waiting for the recorder: it has stored step -1, the "
                                       "plant is at 10")
        r.wait(0.1)  # once per step_timeout
        assert sum(t.startswith("waiting for the recorder") for _, t in r.reports) == n
    assert r.values["timeouts"] == 0 and len(r.sent) == 10 and r.values["failsafe"] is False
    # progress naming a step not yet published is refused and lifts nothing
    assert not r.plant.progress(15 * DT_NS)
    assert r.values["rejected_progress.future"] == 1 and r.plant.recorder_k == -1
    assert not r.plant.progress(3 * DT_NS + 7)
    assert r.values["rejected_progress.off_grid"] == 1 and len(r.sent) == 10
    assert [kind for kind, _ in r.warnings] == ["progress", "progress"]
    # the recorder has stored step 4: the plant may publish up to step 14
    assert r.plant.progress(4 * DT_NS)
    assert r.stamps()[-1] == 10
    for _ in range(5):
        r.answer()
    assert r.stamps() == list(range(15)) and r.values["recorder_waits"] == 2
    assert r.plant.progress(2 * DT_NS) and r.plant.recorder_k == 4  # older progress: kept
    assert r.stamps()[-1] == 14
    want = offline([(force(k), k, k + 1, False) for k in range(14)])
    assert all(same(f, w) for (_, f), w in zip(r.sent, want, strict=True))


def test_end_of_run():
    r = Rig(duration=0.02, end_grace=0.5)
    r.start()
    for _ in range(8):
        r.answer()
    assert r.stamps() == list(range(9)) and r.plant.phase == ENDING  # t = 0 ... duration
    assert r.reports[-1] == (OK, "finished 8 steps (0.020 s)")
    assert r.values["sim_time_s"] == 0.02 and r.logs[-1] == "duration reached after 8 steps; ending"
    r.answer()  # the answer to the last state is expected: not counted, no step
    r.plant.command(5 * DT_NS, force(5))  # any other is refused
    assert r.values["rejected_commands"] == 1 and len(r.sent) == 9
    assert not r.wait(0.49) and not r.wait(0.0) and r.wait(0.02)
    assert r.values["timeouts"] == 0


def test_end_waits_for_the_recorder_at_most_step_timeout():
    for stored, waited, done in ((8, 0.51, True), (7, 0.51, False), (7, 0.51 + 1.01, True)):
        r = Rig(recorder=True, duration=0.02, end_grace=0.5, step_timeout=1.0)
        r.start()
        for _ in range(8):
            r.answer()
        assert r.plant.progress(stored * DT_NS)
        assert r.wait(waited) is done, (stored, waited)


def test_realtime_ticks_with_the_newest_command_and_road():
    r = Rig(mode=Realtime, stale_after=0.01)
    assert r.plant.missing() == ["road posts", "steering"]
    r.road(0)
    r.plant.start()
    assert r.stamps() == [r.wall_ns() // DT_NS] and r.sent[-1][0] == r.wall_ns()
    r.plant.command(r.wall_ns() + 20_000_000, force(1))  # 20 ms ahead of the wall clock
    r.plant.command(r.wall_ns() - 20_000_000, force(1))  # 20 ms behind
    assert r.values["rejected_commands.future"] == 1 and r.values["rejected_commands.stale"] == 1
    r.clock.t += names.DT
    r.road(1)
    r.plant.command(r.wall_ns(), force(1))
    r.plant.tick()
    assert r.values["failsafe"] is False and r.values["stale_commands"] == 0
    assert r.sent[-1][1].damper_force == pytest.approx(force(1), abs=1e-9)
    assert r.sent[-1][0] == r.wall_ns()
    # nothing new for 20 ms (one late tick): the command is stale, the road held
    r.clock.t += 0.02
    r.plant.tick()
    assert r.values["stale_commands"] == 1 and r.values["failsafe"] is True
    assert r.values["road_starvation"] == 1 and r.values["deadline_misses"] == 1
    assert r.reports[-2] == (WARN, "road starvation at t = 0.0025 s: newest road sample is "
                                   "0.0200 s old; holding the last sample")
    assert r.reports[-1] == (WARN, "dampers fail-safe at t = 0.0025 s: no fresh command (older "
                                   "than stale_after)")
    want = offline([(force(1), 0, 1, False), (force(1), 1, 1, True)])
    assert all(same(f, w) for (_, f), w in zip(r.sent, want, strict=True))
    r.plant.command(None, None, ("malformed", "3 bytes"))  # an invalid command of no stamp
    assert r.values["rejected_commands.malformed"] == 1 and r.plant.invalid_run == 1


def test_realtime_reports_the_age_of_each_command_on_arrival():
    """The command latency the plant reports is each valid command's age on arrival (its stamp
    is the state's, on the plant's wall clock): p50/p99 to the upper edge of their 10 us bin,
    the maximum exact, refused commands not counted."""
    r = Rig(mode=Realtime, stale_after=0.01)
    r.road(0)
    r.plant.start()
    ages_us = [50, 120, 130, 140, 400, 410, 420, 430, 440, 2345.6]  # the last one 2.3456 ms
    for age in ages_us:
        r.plant.command(r.wall_ns() - round(age * 1e3), force(1))
    r.plant.command(r.wall_ns() - 20_000_000, force(1))  # stale: refused, not counted
    r.plant.report_latency()
    v = r.values
    assert v["command_latency_n"] == 10 and v["rejected_commands.stale"] == 1
    assert v["command_latency_max_ms"] == 2.346  # rounded to the us
    assert v["command_latency_p50_ms"] == 0.41  # the 5th of 10 lies in [400, 410) us
    assert v["command_latency_p99_ms"] == 2.346  # its bin's edge is beyond the maximum
    # beyond the histogram's range (50 ms): the last bin, the maximum still exact
    h = LatencyHistogram(bin_ns=1000, bins=10)
    for ns in (500, 1500, 99_999):
        h.add(ns)
    assert h.counts.tolist() == [1, 1, 0, 0, 0, 0, 0, 0, 0, 1] and h.max_ns == 99_999
    assert h.percentile_ns(50) == 2000 and h.percentile_ns(100) == 99_999
