"""The controllers' core (answer.StateAnswerer): the law's forces for a state's CDR bytes, the
command's bytes, the refusals; the same for a standalone node and one hosted in damper_mux."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cab_controller.answer import StateAnswerer, Unanswered
from cab_controller.laws import make_law
from cabrig_common import names
from cabrig_common.cdr import joint_state_cdr, parse_joint_state
from cabrig_common.msgs import InvalidMessage
from cabrig_common.names import DT_NS
from cabrig_common.plausibility import Implausible

RNG = np.random.default_rng(3)


def state(k, pos=None, vel=None, joints=names.STATE_NAMES):
    pos = RNG.normal(0, 0.01, 8) if pos is None else pos
    vel = RNG.normal(0, 0.2, 8) if vel is None else vel
    return joint_state_cdr(k * DT_NS, joints, position=pos, velocity=vel), pos, vel


@pytest.mark.parametrize("preset", ["lqr_q10", "skyhook_semi_c5", "sh_add_semi"])
def test_answers_are_the_laws_forces_stamped_like_the_state(preset):
    """A fresh law fed the same velocities and strokes (upper - lower) gives the same forces,
    bit for bit, over a run with memory (LQR's integrator); the command's bytes hold them."""
    answerer = StateAnswerer(make_law(preset), 0.1, sim_time=True)
    twin = make_law(preset)
    for k in range(50):
        raw, pos, vel = state(k)
        a = answerer.answer(raw, k * DT_NS)
        want = twin.control(vel[:4], vel[4:], pos[:4] - pos[4:])
        assert a.forces == want.tolist() and a.stamp_ns == k * DT_NS and not a.new_run
        cmd = parse_joint_state(a.data)
        assert cmd.stamp_ns == k * DT_NS and cmd.name == names.CORNERS
        assert list(cmd.effort) == a.forces and cmd.position == () and cmd.velocity == ()


def test_a_state_with_the_joints_in_another_order_is_read_by_name():
    answerer = StateAnswerer(make_law("skyhook_active_c20"), 0.1, sim_time=True)
    vel = np.arange(8) * 0.01
    order = list(reversed(range(8)))
    raw = joint_state_cdr(0, [names.STATE_NAMES[i] for i in order], position=np.zeros(8),
                          velocity=vel[order])
    assert answerer.answer(raw, 0).forces == pytest.approx(-20e3 * vel[:4])


def test_refusals_say_why_and_move_nothing():
    answerer = StateAnswerer(make_law("lqr_q1"), 0.1, sim_time=True)
    answerer.answer(state(10)[0], 10 * DT_NS)

    def refused(raw, now_k):
        with pytest.raises(Unanswered) as exc:
            answerer.answer(raw, now_k * DT_NS)
        return exc.value.key, exc.value.kind

    nan = np.zeros(8)
    nan[2] = math.nan
    assert refused(state(11, vel=nan)[0], 11) == ("rejected_states", None)  # not finite
    assert refused(state(11, vel=np.full(8, 1e3))[0], 11) == ("rejected_states", "out_of_range")
    assert refused(state(11, joints=[f"x{i}" for i in range(8)])[0], 11)[0] == "rejected_states"
    assert refused(b"\x00\x01\x00\x00", 11) == ("rejected_states", "malformed")
    assert refused(state(10)[0], 10) == ("rejected_states", "duplicate")
    assert refused(state(200)[0], 11) == ("rejected_states", "future")  # 0.47 s ahead
    assert answerer.gate.last == 10 * DT_NS
    assert not answerer.answer(state(11)[0], 11 * DT_NS).new_run


def test_time_going_back_is_a_new_run_with_fresh_filters():
    """A state before the last (a new run at 0) resets the law: the same answers as a new law."""
    answerer = StateAnswerer(make_law("lqr_q10"), 0.1, sim_time=True)
    first = [state(k) for k in range(20)]
    for k, (raw, _, _) in enumerate(first):
        answerer.answer(raw, k * DT_NS)
    fresh = StateAnswerer(make_law("lqr_q10"), 0.1, sim_time=True)
    again = [answerer.answer(raw, k * DT_NS) for k, (raw, _, _) in enumerate(first)]
    assert again[0].new_run and not any(a.new_run for a in again[1:])
    assert [a.forces for a in again] == [fresh.answer(raw, k * DT_NS).forces
                                         for k, (raw, _, _) in enumerate(first)]


LIMIT = {"velocity": 100.0, "position": 10.0}  # plausibility.LIMITS, written out
VALUES = st.one_of(st.floats(-150, 150), st.sampled_from([math.nan, math.inf, -math.inf,
                                                          100.0, -100.0, 10.0, -10.0]))


@settings(max_examples=300, deadline=None)
@given(preset=st.sampled_from(["skyhook_active_c20", "tuned_semi"]),  # strokes: tuned_semi
       pos=st.lists(VALUES, min_size=8, max_size=8),
       vel=st.lists(VALUES, min_size=8, max_size=8),
       reorder=st.booleans())
def test_the_usual_path_answers_exactly_what_the_full_checks_answer(preset, pos, vel, reorder):
    """The fast path for a state in the usual form (names in order, values within the limits)
    gives the same forces as the full checks, and declines every state they would refuse."""
    joints = list(names.STATE_NAMES)
    if reorder:
        joints = joints[1:] + joints[:1]
    raw = joint_state_cdr(0, joints, position=pos, velocity=vel)
    law = make_law(preset)
    answerer = StateAnswerer(law, 0.1, sim_time=True)
    msg = parse_joint_state(raw)
    usual = answerer._usual(msg, law.uses_stroke)
    try:
        full = answerer._checked(msg, law.uses_stroke)
    except (InvalidMessage, Implausible):
        assert usual == (None, None)
        return
    if usual[0] is None:  # declined: only a reordered state, which the full checks sort
        assert reorder
        return
    assert not reorder
    assert usual[0].tolist() == full[0].tolist()
    assert (usual[1] is None) == (not law.uses_stroke)
    if law.uses_stroke:
        assert usual[1].tolist() == full[1].tolist()
    assert all(abs(v) <= LIMIT["velocity"] for v in vel)
