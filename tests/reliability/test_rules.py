"""Issue 14 on the cores (no processes): each single bad message of the issue, refused.

Every test here failed on the code before the plausibility rules (see the comments "before:").
"""

import math
import shutil

import pytest

from cab_controller.mux import DamperMux, parse_request
from cab_plant.node.io import InvalidInput, JointReader
from cabrig_common import names
from cabrig_common.msgs import joint_state
from cabrig_common.names import DT_NS
from cabrig_common.params import MAX_MAGNITUDE, bounded, duration, integer
from cabrig_common.plausibility import (
    HORIZON_NS,
    ClockGate,
    Implausible,
    InputStats,
    SequenceGate,
    check_steps,
    check_values,
    check_window,
    echo,
)
from comfort_eval.bag import BagWriter, ProgressFile, repair, serialize
from comfort_eval.recorder import Recording

A = [100.0, 200.0, 300.0, 400.0]
P = [10.0, 20.0, 30.0, 40.0]
NS = 1_000_000_000


class Mux:
    """A DamperMux with the reports and forwards collected; the stamp clock is settable."""

    def __init__(self, realtime=False, stale_after=0.01, crossfade_time=0.0):
        self.out, self.reports, self.clock_ns = [], [], 0
        self.mux = DamperMux(
            ("passive", "a"), "a", "passive", crossfade_time=crossfade_time, shape="linear",
            command_timeout=0.1, stale_after=stale_after, realtime=realtime,
            forward=lambda s, e: self.out.append((s, list(e))), announce=lambda n: None,
            report=lambda level, msg, **v: self.reports.append(msg),
            has_publisher=lambda n: True, stamp_clock=lambda: self.clock_ns)
        self.mux.start(0.0)

    def step(self, k, now, **commands):
        self.mux.state(k * DT_NS, now)
        for name, effort in commands.items():
            self.mux.command(name, k * DT_NS, effort, "" if effort else "bad", now)


# ---- the rule itself ------------------------------------------------------------------------
def test_steps_and_window():
    assert check_steps(5 * DT_NS, 5, 5) == 5
    for stamp, reason in ((5 * DT_NS + 1, "off_grid"), (4 * DT_NS, "late"),
                          (6 * DT_NS, "future"), (HORIZON_NS + DT_NS, "beyond_horizon"),
                          (-DT_NS, "off_grid")):
        with pytest.raises(Implausible) as exc:
            check_steps(stamp, 5, 5)
        assert exc.value.reason == reason
    check_window(NS, NS + 9_000_000, 0.01, 0.01)
    for stamp, reason in ((NS + 11_000_000, "future"), (NS - 11_000_000, "stale")):
        with pytest.raises(Implausible) as exc:
            check_window(stamp, NS, 0.01, 0.01)
        assert exc.value.reason == reason


def test_sequence_gate_never_moves_on_a_refusal_and_resyncs_after_silence():
    g = SequenceGate(resync_s=1.0)
    assert g.check(0, 0.0) and g.check(DT_NS, 0.001)
    for bad in (2_000_000_000 * NS // DT_NS * DT_NS, DT_NS, 0, 7 * DT_NS):
        with pytest.raises(Implausible):
            g.check(bad, 0.002)
    assert g.last == DT_NS and g.check(2 * DT_NS, 0.003)
    assert g.check(0, 1.5) is False  # a new run after 1 s of silence
    assert g.last == 0


def test_clock_gate_window_and_repeats():
    sim = ClockGate(0.1, sim=True)
    assert sim.check(0, 0) is False
    for bad, reason in ((3600 * NS, "future"), (0, "duplicate")):
        with pytest.raises(Implausible) as exc:
            sim.check(bad, 0)
        assert exc.value.reason == reason
    sim.check(40 * DT_NS, 41 * DT_NS)
    with pytest.raises(Implausible, match="behind"):  # a state stamped 0 in mid-run
        sim.check(0, 100 * DT_NS)
    assert sim.check(41 * DT_NS, 400 * DT_NS) is False  # a standby node lagging: catching up
    wall = ClockGate(0.1, sim=False)  # a stream of small stamps to a wall-clock node: fine
    assert wall.check(5 * DT_NS, 1_800_000_000 * NS) is False
    assert wall.check(0, 1_800_000_000 * NS) is True  # time went back: a new run


def test_values_echo_and_stats():
    check_values("force", [0.0, -2500.0, 1e5, 3.0])
    for bad, reason in (([math.nan], "not_finite"), ([2e6], "out_of_range"),
                        ([math.inf], "not_finite")):
        with pytest.raises(Implausible) as exc:
            check_values("force", bad)
        assert exc.value.reason == reason
    assert len(echo("x" * 10_000)) < 100 and "10000 characters" in echo("x" * 10_000)
    t = [0.0]
    s = InputStats(clock=lambda: t[0])
    assert s.refuse("a", "future") and not s.refuse("a", "future") and s.refuse("a", "stale")
    t[0] = 1.5
    assert s.refuse("a", "future")
    s.got("a"), s.values()
    t[0] = 2.5
    s.got("a"), s.got("a")
    v = s.values()
    assert v["refused.a.future"] == 3 and v["rate_hz.a"] == 2.0 and v["received.a"] == 3


def test_param_bounds():
    assert bounded(1e308) and bounded(-1e300) and bounded("x" * 5000) and bounded([1e300])
    assert bounded(MAX_MAGNITUDE) is None and bounded(["a", "b"]) is None
    assert duration(60.0)(1e300) and duration(60.0)(30.0) is None
    assert integer(1, 10)(0) and integer(1, 10)(True) and integer(1, 10)(5) is None


# ---- damper_mux ---------------------------------------------------------------------------
def test_lockstep_state_2e9_does_not_make_the_mux_deaf():
    m = Mux()
    m.step(0, 0.0, passive=P, a=A)
    m.mux.state(2_000_000_000 * NS, 0.001)  # before: accepted; every later state ignored
    for k in range(1, 6):
        m.step(k, 0.001 * k, passive=P, a=A)
    assert [s for s, _ in m.out] == [k * DT_NS for k in range(6)]
    assert any("state refused (beyond_horizon)" in r for r in m.reports)
    assert m.mux.stats["implausible"] == 1


def test_lockstep_future_command_moves_nothing():
    m = Mux()
    m.step(0, 0.0, passive=P, a=A)
    m.mux.command("a", 5 * DT_NS, [2500.0] * 4, "", 0.001)  # a step the mux has not seen
    assert m.mux.latest["a"].stamp == 0
    m.step(1, 0.002, passive=P, a=A)
    assert m.out[-1] == (DT_NS, A)


def test_realtime_future_command_does_not_latch_a_force():
    m = Mux(realtime=True)
    t0 = 1_800_000_000 * NS
    for k in range(3):
        m.clock_ns = t0 + k * DT_NS
        m.mux.state(m.clock_ns, k * 0.0025)
        m.mux.command("a", m.clock_ns, A, "", k * 0.0025)
    m.mux.command("a", m.clock_ns + 3600 * NS, [2500.0] * 4, "", 0.006)  # before: latched
    for k in range(3, 10):
        m.clock_ns = t0 + k * DT_NS
        m.mux.state(m.clock_ns, k * 0.0025)
        m.mux.command("a", m.clock_ns, A, "", k * 0.0025)
    assert all(e == A for _, e in m.out) and m.out[-1][0] == t0 + 9 * DT_NS
    assert any("refused (future)" in r for r in m.reports)


def test_nan_burst_on_the_fallback_does_not_displace_its_valid_command():
    m = Mux()
    m.step(0, 0.0, passive=P, a=A)
    m.mux.state(DT_NS, 0.001)
    m.mux.command("passive", DT_NS, P, "", 0.001)
    for _ in range(1000):  # before: each NaN replaced the fallback's valid command
        m.mux.command("passive", DT_NS, None, "effort is not finite", 0.0011)
    m.mux.tick(0.2)  # `a` is silent: the fallback's command for the step is still there
    assert m.out[-1] == (DT_NS, P)
    assert sum("passive sent an invalid command" in r for r in m.reports) == 1  # throttled


def test_flood_of_implausible_commands_costs_counters_not_reports():
    m = Mux()
    m.step(0, 0.0, passive=P, a=A)
    for i in range(10_000):
        assert not m.mux.admit("a", (1000 + i) * DT_NS, 0.001)
    m.step(1, 0.002, passive=P, a=A)
    assert m.out[-1] == (DT_NS, A)
    assert m.mux.inputs.refused == {"a.future": 10_000} and len(m.reports) == 1


def test_select_overflow_and_implausible_times_refused_with_a_bounded_echo():
    for bad in ("passive@1e308", "passive@1e10", "passive@inf", "passive@-1", "x@" + "9" * 400):
        with pytest.raises(ValueError):  # before: 1e308 raised OverflowError
            parse_request(bad)
    assert parse_request("passive@86400") == ("passive", 86_400 * NS)
    m = Mux()
    m.mux.select("passive@1e308", 0.0)
    m.mux.select("q" * 10_000, 0.0)  # before: echoed whole into /diagnostics
    assert m.mux.stats["select_refused"] == 2 and m.mux.request is None
    assert all(len(r) < 400 for r in m.reports), [len(r) for r in m.reports]


# ---- plant, recorder, repair --------------------------------------------------------------
def test_plant_reader_refuses_out_of_range_values():
    r = JointReader(names.CORNERS, ("effort",), ("force",))
    assert r.read(joint_state(names.CORNERS, 0, effort=[2500.0] * 4))
    with pytest.raises(InvalidInput) as exc:
        r.read(joint_state(names.CORNERS, 0, effort=[1e30, 0, 0, 0]))  # before: accepted
    assert exc.value.reason == "out_of_range"


def test_recorder_future_stamp_is_no_progress_nor_log_time(tmp_path):
    w = BagWriter(tmp_path / "bag")
    w.add_topic(names.STATE, "sensor_msgs/msg/JointState")
    now = [0]
    rec = Recording(w, lambda: now[0], "stamp", names.STATE)
    rec.add_topic(names.STATE, "sensor_msgs/msg/JointState")

    def state(ns):
        return serialize(joint_state(names.STATE_NAMES, ns, [0.0] * 8, [0.0] * 8))

    for k in range(3):
        now[0] = k * DT_NS
        assert rec.store(names.STATE, state(k * DT_NS)) == k * DT_NS
    assert rec.store(names.STATE, state(2_000_000_000 * NS)) == 2 * DT_NS  # before: 2e9 s
    assert rec.progress_ns == 2 * DT_NS and rec.implausible == {names.STATE: 1}
    now[0] = 3 * DT_NS
    rec.store(names.STATE, state(3 * DT_NS))
    assert rec.progress_ns == 3 * DT_NS
    rec.close()


def test_repair_reports_acknowledged_steps_it_could_not_recover(tmp_path):
    live = tmp_path / "live"
    w = BagWriter(live)
    w.add_topic(names.STATE, "sensor_msgs/msg/JointState")
    progress = ProgressFile(live)
    for k in range(400):
        w.write_message(names.STATE, k * DT_NS,
                        joint_state(names.STATE_NAMES, k * DT_NS, [0.0] * 8, [0.0] * 8))
        if k == 191:
            w.flush()  # the last complete chunk: steps 0 ... 191
    progress.write(399 * DT_NS)  # acknowledged to the plant, not yet on disk
    killed = tmp_path / "killed"
    shutil.copytree(live, killed)  # what a SIGKILL leaves on disk
    w.close()
    progress.close()
    report = repair(killed)
    assert report.state_end_ns == 191 * DT_NS and report.acknowledged_ns == 399 * DT_NS
    assert report.lost_steps == 208
    text = str(report)
    assert "lost 208 steps (0.5200 s)" in text and "nothing lost" not in text  # before: "nothing"
    assert "nothing lost" in str(repair(live))


def test_select_flood_is_counted_and_reported_once_a_second():
    m = Mux()
    for i in range(1000):
        m.mux.select(f"nope{i}", 0.0)
    assert m.mux.stats["select_refused"] == 1000 and len(m.reports) == 1
