"""Property-based fuzzing (hypothesis) of the message checks and the select parser (issue 14).

Properties: the parser refuses with ValueError only and accepts only bounded times; the value
and stamp checks refuse with Implausible only; the mux, fed any mix of states, commands and
select requests, never raises, never forwards a non-finite or out-of-range force, forwards
and follows the valid lockstep stream again within three steps once the garbage stops.
"""

import math

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cab_controller.mux import DamperMux, parse_request
from cab_controller.mux_node import raw_stamp_ns, read_effort
from cabrig_common import names
from cabrig_common.msgs import joint_state
from cabrig_common.names import DT_NS
from cabrig_common.plausibility import (
    HORIZON_NS,
    LIMITS,
    Implausible,
    SequenceGate,
    check_values,
    check_window,
    step_of,
)

SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
floats = st.floats(allow_nan=True, allow_infinity=True)
stamps = st.one_of(st.integers(-2**63, 2**63), st.integers(0, 100).map(lambda k: k * DT_NS))


@SETTINGS
@given(st.one_of(st.text(max_size=600),
                 st.builds(lambda n, t: f"{n}@{t}", st.sampled_from(["a", "passive", ""]),
                           st.one_of(floats.map(repr), st.text(max_size=40)))))
def test_select_parser_refuses_cleanly_and_accepts_only_bounded_times(text):
    try:
        name, at = parse_request(text)
    except ValueError as exc:
        assert len(str(exc)) < 300  # a bounded echo, whatever the request's size
        return
    assert name and len(text) <= 256
    assert at is None or 0 <= at <= HORIZON_NS


@SETTINGS
@given(st.lists(floats, max_size=8))
def test_value_check_accepts_exactly_finite_in_range(values):
    lim = LIMITS["force"]
    try:
        check_values("force", values)
        ok = True
    except Implausible:
        ok = False
    assert ok == all(math.isfinite(v) and abs(v) <= lim for v in values)


@SETTINGS
@given(stamps, st.integers(0, 2**62))
def test_stamp_checks_raise_implausible_only(stamp, now):
    for check in (lambda: step_of(stamp), lambda: check_window(stamp, now, 0.01, 0.01)):
        try:
            check()
        except Implausible:
            pass


@SETTINGS
@given(st.lists(st.one_of(st.integers(0, 2**62), st.integers(0, 50).map(lambda k: k * DT_NS)),
                max_size=50))
def test_sequence_gate_moves_only_by_one_step_or_a_run_of_three(seq):
    g = SequenceGate(resync_s=1.0)
    g.check(0, 0.0)
    for i, stamp in enumerate(seq):
        before = g.last
        try:
            g.check(stamp, 0.5)  # no silence
        except Implausible:
            assert g.last == before
        else:
            assert g.last == before + DT_NS or (
                stamp - DT_NS in seq[:i] and stamp - 2 * DT_NS in seq[:i])


@SETTINGS
@given(st.lists(st.one_of(floats, st.just(0.0)), min_size=4, max_size=4),
       st.lists(st.sampled_from(names.CORNERS), min_size=3, max_size=5))
def test_read_effort_never_passes_garbage(effort, corners):
    msg = joint_state(corners, 0, effort=effort[:len(corners)] + [0.0] * (len(corners) - 4))
    got, problem = read_effort(msg)
    if got is None:
        assert problem
    else:
        assert sorted(corners) == sorted(names.CORNERS)
        assert all(math.isfinite(v) and abs(v) <= LIMITS["force"] for v in got)


@SETTINGS
@given(st.binary(max_size=40))
def test_raw_stamp_of_any_bytes_is_a_time_or_refused(data):
    try:
        ns = raw_stamp_ns(data)
    except Implausible:
        return
    assert ns >= 0


event = st.one_of(
    st.tuples(st.just("state"), stamps),
    st.tuples(st.just("command"), st.sampled_from(["passive", "a"]), stamps,
              st.one_of(st.none(), st.lists(floats, min_size=4, max_size=4))),
    st.tuples(st.just("select"), st.text(max_size=30)),
    st.tuples(st.just("tick"), st.floats(0.0, 0.5)),
)


@SETTINGS
@given(st.lists(event, max_size=60), st.booleans())
# found by this fuzzer: a command for the step after a bogus first state outlived the new run
# and blocked that controller's commands of the new run until its stamp came round
@example([("state", 4 * DT_NS), ("command", "passive", 0, None),
          ("command", "a", 5 * DT_NS, [0.0] * 4)], False)
def test_mux_under_any_input_mix(events, realtime):
    out = []
    mux = DamperMux(("passive", "a"), "a", "passive", crossfade_time=0.01, shape="smooth",
                    command_timeout=0.1, stale_after=0.01, realtime=realtime,
                    forward=lambda s, e: out.append((s, list(e))), announce=lambda n: None,
                    report=lambda *a, **k: None, has_publisher=lambda n: True,
                    stamp_clock=lambda: 0)
    mux.start(0.0)
    now, k = 0.0, 0
    for ev in events:
        now += 0.001
        if ev[0] == "state":
            mux.state(ev[1], now)
        elif ev[0] == "command":
            effort = ev[3]
            ok = effort is not None and all(math.isfinite(v) and abs(v) <= 1e6 for v in effort)
            mux.command(ev[1], ev[2], effort if ok else None, "" if ok else "bad", now)
        elif ev[0] == "select":
            mux.select(ev[1], now)
        else:
            now += ev[1]
            mux.tick(now)
        if not realtime and ev[0] == "state":  # the valid stream goes on regardless
            mux.state(k * DT_NS, now)
            for name in ("passive", "a"):
                mux.command(name, k * DT_NS, [float(k)] * 4, "", now)
            k += 1
    if not realtime:  # then the stream alone: the mux follows it again within three steps
        now += 2.0
        for _ in range(5):
            now += 0.001
            mux.state(k * DT_NS, now)
            for name in ("passive", "a"):
                mux.command(name, k * DT_NS, [float(k)] * 4, "", now)
            k += 1
        assert {s for s, _ in out} >= {(k - 2) * DT_NS, (k - 1) * DT_NS}
    for _, e in out:
        assert all(math.isfinite(v) and abs(v) <= 1e6 for v in e)
