"""DamperMux logic without ROS: forwarding, switching, cross-fade, fallback, refusals."""

import math

import pytest

from cab_controller.mux import DamperMux, blend_weight, parse_request
from cabrig_common.names import DT_NS

A = [100.0, 200.0, 300.0, 400.0]
B = [-1000.0, 0.0, 1000.0, 2000.0]
P = [10.0, 20.0, 30.0, 40.0]


class Harness:
    def __init__(self, realtime=False, crossfade_time=0.05, shape="linear", publishers=None,
                 controllers=("passive", "a", "b")):
        self.out, self.active, self.reports = [], [], []
        self.publishers = set(controllers) if publishers is None else publishers
        self.mux = DamperMux(
            controllers, controllers[1], "passive", crossfade_time=crossfade_time, shape=shape,
            command_timeout=0.1, stale_after=0.01, realtime=realtime,
            forward=lambda s, e: self.out.append((s, list(e))),
            announce=self.active.append,
            report=lambda level, msg, **v: self.reports.append((level, msg, v)),
            has_publisher=lambda n: n in self.publishers)
        self.mux.start(0.0)

    def step(self, k, now, **commands):
        """State t_k, then the given controllers' commands for t_k."""
        self.mux.state(k * DT_NS, now)
        for name, effort in commands.items():
            self.mux.command(name, k * DT_NS, effort, "" if effort else "bad", now)


def test_forwards_active_command_with_its_stamp_even_if_it_comes_before_the_state():
    h = Harness()
    h.step(0, 0.0, passive=P, a=A, b=B)
    h.mux.command("a", DT_NS, A, "", 0.001)  # the command for t_1 overtakes the state
    h.mux.command("passive", DT_NS, P, "", 0.001)
    assert h.out == [(0, A)]
    h.mux.state(DT_NS, 0.002)
    assert h.out == [(0, A), (DT_NS, A)]
    assert h.active == ["a"]


def test_lockstep_waits_for_the_active_controller_not_the_others():
    h = Harness()
    h.mux.state(0, 0.0)
    h.mux.command("b", 0, B, "", 0.0)
    h.mux.command("passive", 0, P, "", 0.0)
    assert h.out == []
    h.mux.command("a", 0, A, "", 0.001)
    assert h.out == [(0, A)]


@pytest.mark.parametrize("shape", ["linear", "smooth"])
def test_switch_at_next_step_cross_fades(shape):
    h = Harness(shape=shape)
    h.step(0, 0.0, passive=P, a=A, b=B)
    h.mux.select("b", 0.001)  # between steps: applies on the next state
    assert h.active == ["a"]
    n = round(0.05 / 2.5e-3)
    for k in range(1, n + 3):
        h.step(k, k * 0.001, passive=P, a=A, b=B)
    assert h.active == ["a", "b"]
    for i in range(n + 2):
        stamp, got = h.out[1 + i]
        assert stamp == (1 + i) * DT_NS
        w = blend_weight((i + 1) / n, shape)
        assert got == pytest.approx([x + w * (y - x) for x, y in zip(A, B, strict=True)])
    assert h.out[n][1] == pytest.approx(B)  # the fade ends on step n
    assert h.out[1][1] != pytest.approx(B) and h.out[1][1] != pytest.approx(A)
    assert blend_weight(0.5, "smooth") == 0.5 and blend_weight(0.25, "smooth") == 0.15625


def test_switch_waits_for_the_outgoing_controller_too_and_is_deterministic():
    h = Harness()
    h.step(0, 0.0, passive=P, a=A, b=B)
    h.mux.select("b", 0.001)
    h.mux.state(DT_NS, 0.002)
    h.mux.command("b", DT_NS, B, "", 0.002)
    assert len(h.out) == 1  # the blend needs a's command for t_1 as well
    h.mux.command("a", DT_NS, A, "", 0.003)
    assert h.out[1][0] == DT_NS


def test_refusals_change_nothing():
    h = Harness(publishers={"passive", "a"})
    h.step(0, 0.0, passive=P, a=A)
    h.mux.select("nope", 0.001)
    h.mux.select("b", 0.001)  # known, but nobody publishes its topic
    h.mux.select("@1", 0.001)
    h.step(1, 0.002, passive=P, a=A)
    assert h.active == ["a"] and [e for _, e in h.out] == [A, A]
    refused = [v["refused"] for _, _, v in h.reports if "refused" in v]
    assert refused == ["nope", "b", "@1"]
    assert h.mux.stats["select_refused"] == 3


def test_a_controller_that_stopped_answering_is_not_running():
    h = Harness()
    h.step(0, 0.0, passive=P, a=A, b=B)
    for k in range(1, 60):
        h.step(k, 0.0, passive=P, a=A)
    assert "not answered" in h.mux.not_running("b", 0.0)
    h.mux.select("b", 0.0)
    assert h.mux.request is None and h.active == ["a"]


def test_nan_from_active_falls_back_and_is_never_forwarded():
    h = Harness()
    h.step(0, 0.0, passive=P, a=A)
    h.mux.state(DT_NS, 0.001)
    h.mux.command("passive", DT_NS, P, "", 0.001)
    h.mux.command("a", DT_NS, None, "effort is not finite for ['fl']", 0.001)
    assert h.active == ["a", "passive"]
    assert h.out[-1][0] == DT_NS  # the fallback's command for t_1, at once
    for k in range(2, 25):
        h.step(k, 0.001 * k, passive=P, a=None)
    assert all(math.isfinite(x) for _, e in h.out for x in e)
    # faded from the last good command (A, held) to the fallback's
    assert h.out[1][1] == pytest.approx([a + (p - a) / 20 for a, p in zip(A, P, strict=True)])
    assert h.out[-1][1] == P
    assert h.mux.stats["fallbacks"] == 1
    assert any("falling back to passive" in m for _, m, _ in h.reports)


def test_lockstep_timeout_uses_the_fallback_for_the_same_step():
    h = Harness(crossfade_time=0.0)
    h.step(0, 0.0, passive=P, a=A)
    h.step(1, 1.0, passive=P)  # a stays silent
    h.mux.tick(1.05)
    assert len(h.out) == 1
    h.mux.tick(1.11)
    assert h.out[-1] == (DT_NS, P) and h.active[-1] == "passive"
    assert h.mux.stats["timeouts"] == 1


def test_a_controllers_first_answer_gets_the_start_up_grace():
    h = Harness(crossfade_time=0.0)  # started at wall 0.0
    h.mux.first_command_timeout = 2.0
    h.mux.state(0, 0.0)
    h.mux.tick(1.0)
    assert h.out == [] and h.active == ["a"]  # a has never answered: still waiting
    h.mux.command("a", 0, A, "", 1.5)
    assert h.out == [(0, A)]
    h.step(1, 2.0, passive=P)
    h.mux.tick(2.15)  # from now on the normal command_timeout
    assert h.active == ["a", "passive"] and h.out[-1] == (DT_NS, P)


def test_the_start_up_grace_is_one_window_not_per_step():
    h = Harness(crossfade_time=0.0)
    h.mux.first_command_timeout = 2.0
    for k in range(4):  # the plant goes on (its own fail-safe) every 0.8 s; a never answers
        h.step(k, 0.8 * k, passive=P)
        h.mux.tick(0.8 * k + 0.5)
    assert h.active == ["a", "passive"]  # fell back once the window (2 s) had passed
    assert h.out == [(2 * DT_NS, P), (3 * DT_NS, P)]  # tick at 2.1 s > 2.0 s: in step 2


def test_timed_request_applies_on_the_first_state_at_or_after_T():
    h = Harness(crossfade_time=0.0)
    h.mux.select("b@0.01", 0.0)  # 4 steps
    for k in range(6):
        h.step(k, 0.0, passive=P, a=A, b=B)
    assert [e for _, e in h.out] == [A, A, A, A, B, B]
    assert h.active == ["a", "b"]


def test_select_with_no_state_stream_applies_at_once():
    h = Harness()
    h.mux.select("b", 5.0)
    assert h.active == ["a", "b"]


def test_switch_during_a_fade_does_not_jump():
    h = Harness()
    h.step(0, 0.0, passive=P, a=A, b=B)
    h.mux.select("b", 0.0)
    for k in range(1, 6):
        h.step(k, 0.0, passive=P, a=A, b=B)
    h.mux.select("passive", 0.0)
    for k in range(6, 30):
        h.step(k, 0.0, passive=P, a=A, b=B)
    forces = [e[0] for _, e in h.out]
    steps = [abs(y - x) for x, y in zip(forces, forces[1:], strict=False)]
    assert max(steps) < abs(B[0] - A[0]) / 10
    assert forces[-1] == P[0]


def test_realtime_forwards_newest_and_watchdog_falls_back():
    h = Harness(realtime=True, crossfade_time=0.0)
    t = 0.0
    for k in range(5):
        t = k * 0.0025
        h.step(k, t, passive=P, a=A)
        h.mux.tick(t)
    assert [s for s, _ in h.out] == [k * DT_NS for k in range(5)]
    for k in range(5, 12):  # a falls silent
        t = k * 0.0025
        h.step(k, t, passive=P)
        h.mux.tick(t)
    assert h.active[-1] == "passive"
    assert h.out[-1][1] == P and h.out[-1][0] == 11 * DT_NS
    assert all(s1 > s0 for (s0, _), (s1, _) in zip(h.out, h.out[1:], strict=False))


def test_realtime_silent_fallback_is_reported_once():
    h = Harness(realtime=True, crossfade_time=0.0)
    for k in range(20):  # nobody answers
        h.step(k, k * 0.0025)
        h.mux.tick(k * 0.0025)
    assert h.active == ["a", "passive"]
    silent = [(lvl, m) for lvl, m, _ in h.reports if "fallback controller passive" in m]
    assert len(silent) == 1 and silent[0][0] == 2 and "fail-safe applies" in silent[0][1]
    assert h.mux.stats["timeouts"] == 2 and h.out == []


def test_duplicate_first_state_is_not_a_new_run():
    h = Harness()
    h.step(0, 0.0, passive=P, a=A)
    h.mux.state(0, 0.001)
    assert h.out == [(0, A)]  # refused as a duplicate (counted, reported), not a new run
    assert [m for _, m, _ in h.reports] == ["state refused (duplicate): stamp 0 ns again"]
    assert h.mux.inputs.refused == {"state.duplicate": 1}


def test_parse_request():
    assert parse_request("lqr_q10") == ("lqr_q10", None)
    assert parse_request("lqr_q10@5.0") == ("lqr_q10", 5_000_000_000)
    for bad in ("", "x@-1", "x@nan", "x@abc"):
        with pytest.raises(ValueError):
            parse_request(bad)


def test_parse_schedule():
    from cab_controller.select_node import parse_schedule
    from cabrig_common.params import ConfigError

    assert parse_schedule(["5.0:lqr_q10", "12:passive"]) == [(5.0, "lqr_q10"), (12.0, "passive")]
    for bad in (["lqr_q10"], ["x:lqr"], ["-1:lqr"], ["5:"], ["inf:lqr"], ["5:a", "4:b"]):
        with pytest.raises(ConfigError):
            parse_schedule(bad)
