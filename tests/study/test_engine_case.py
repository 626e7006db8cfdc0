"""cabrig_study.engine: bad input is refused on construction, before anything runs; the
defaults are rig.sh's; a run is deterministic and its bag evaluates to its record."""

import json
import math

import pytest

from cabrig_study.engine import Case, simulate
from comfort_eval.evaluate import evaluate_bag


@pytest.mark.parametrize("kwargs, words", [
    ({"preset": "skyhook_best"}, "unknown controller preset 'skyhook_best'"),
    ({"scenario": "autobahn"}, "unknown scenario 'autobahn'"),
    ({"preset": "lqr_q10", "gains": {"q_scale": -1.0}}, "q_scale must be > 0"),
    ({"preset": "skyhook_active_c20", "gains": {"c_sky": 1e9}}, "c_sky must be >= 0 and <= 1e+07"),
    ({"preset": "skyhook_active_c20", "gains": {"q_scale": 1.0}}, "unknown gain 'q_scale'"),
    ({"hardware": "magic"}, "hardware 'magic'"),
    ({"hardware": ("active", "rubber")}, "hardware ('active', 'rubber')"),
    ({"duration": -1.0}, "duration must be in (0, 3600] s"),
    ({"seed": -2}, "seed must be an integer >= 0"),
    ({"vehicle": {"cab.mass_typo": 1.0}}, "unknown vehicle key(s) cab.mass_typo"),
    ({"road": {"depth": 0.1}}, "unknown option(s) depth for less"),
    ({"switches": ((1.0, "lqr_q10"),)}, "not one of the controllers"),
    ({"controllers": ("lqr_q10",), "switches": ((30.0, "lqr_q10"),)}, "not in [0, duration)"),
    ({"fallback": "lqr_q10"}, "fallback 'lqr_q10' is not one of the controllers"),
    ({"sensor_noise": math.nan}, "sensor_noise must be finite"),
])
def test_bad_cases_are_refused(kwargs, words):
    args = {"scenario": "less", **kwargs}
    with pytest.raises(ValueError) as exc:
        Case(**args)
    assert words in str(exc.value)


def test_no_cases_and_bad_workers():
    with pytest.raises(ValueError, match="no cases"):
        simulate([])
    with pytest.raises(ValueError, match="not cabrig_study.engine.Case"):
        simulate(["less"])
    with pytest.raises(ValueError, match="workers"):
        simulate([Case("less", duration=0.1)], workers=0)


def test_rig_sh_defaults():
    c = Case("long_dip", "skyhook_semi_c5")
    assert c.duration_s == 5.0 and c.hardware_pair == ("semi_active", "semi_active")
    assert c.vehicle_configuration == "rig" and c.fallback_name == "skyhook_semi_c5"
    assert Case("lane_change_1s").vehicle_configuration == "driving"
    assert Case("less", "lqr_q10", controllers=("passive",)).fallback_name == "passive"
    assert c.plant_speed == pytest.approx(70 / 3.6)   # plant_node's default: rig.sh passes
    assert c.road_scenario(c.vehicle_dict()).speed == pytest.approx(40 / 3.6)  # no --speed


def test_deterministic_and_the_bag_is_the_record(tmp_path):
    case = Case("badly", "modal_semi_h10_r10_p5", seed=5, duration=1.0, sensor_noise=0.05,
                sensor_latency_steps=2, noise_seed=7)
    (a,) = simulate([case], bag_dir=tmp_path, progress=False)
    (b,) = simulate([case], progress=False, workers=1)
    assert a["av"] == b["av"] and a["damper"] == b["damper"]
    back = evaluate_bag(tmp_path / case.label)
    assert back == a
    other = simulate([Case("badly", "modal_semi_h10_r10_p5", seed=5, duration=1.0)],
                     progress=False)[0]
    assert other["av"] != a["av"]   # the noise reaches the controller and the record


def test_batched_variants_are_the_protocol_loop():
    """The compiled batch (engine.batch, one Core of N variants) against the per-step loop of
    the graph's cores (engine.loop, what test_engine_equivalence holds against rig.sh)."""
    from test_engine_equivalence import assert_same_record

    from cabrig_study.engine.run import _one

    cases = [Case("less", "skyhook_semi_c5", seed=s, duration=0.6, gains={"c_sky": 2e3 * (1 + s)})
             for s in range(2)]
    cases += [Case("badly", "lqr_q10", seed=s, duration=0.6, gains={"q_scale": 5.0 + s})
              for s in range(2)]
    cases += [Case("badly", "modal_semi_h10_r10_p5", seed=1, duration=0.6),
              Case("lane_change_1s", "modal_active_h100_r50_p100", duration=0.6),
              Case("less", "passive", seed=3, duration=0.6),
              Case("long_dip", "skyhook_active_c20", duration=0.6, hardware="active")]
    batched = simulate(cases, progress=False, workers=1)
    for case, got in zip(cases, batched, strict=True):
        assert_same_record(got, _one((case, None, None)), case.label)
    # in threads of this process (the compiled parts release the GIL): the same records, to
    # the bit (JSON: repr of every float, NaN included)
    threaded = simulate(cases, progress=False, workers=2)
    assert json.dumps(threaded) == json.dumps(batched)


def test_the_loop_readings_are_the_plants_to_the_bit():
    """The compiled loop computes the readings as it steps (engine.batch, kernel.reading); they
    are the plant's own sensor outputs (Core.outputs, a kernel of its own) of the loop's
    states to the bit, and what run_batch gives comfort_eval."""
    import numpy as np

    from cab_plant.core import COLUMNS, IMU_COLUMNS
    from cab_plant.params import IMUS
    from cabrig_common import names as N
    from cabrig_study.engine.batch import READ_ACC, READ_ORIENTATION, Shared, loop_batch, run_batch

    cases = [Case("badly", "skyhook_semi_c5", seed=s, duration=0.5, gains={"c_sky": 4e3 * s})
             for s in range(1, 4)]
    _, u, got, X, SS = loop_batch(cases, record=True)
    plant = Shared().core(cases[0], cases[0].vehicle_dict(), 1)   # outputs() of one variant
    assert set(READ_ACC) == {"b_pillar", "floor_front_right", "cab_cog", "front_axle"}
    assert set(READ_ORIENTATION) == {"cab_cog", "chassis_cog"}
    for i in range(len(cases)):
        road = u[:, i].copy()
        road[0] = 0.0   # at t = 0 no step's road yet (Core.reset)
        want = plant.outputs((X[i], road, SS[i], np.zeros(X.shape[1], bool)), parallel=False)
        for key in ("stroke", "rel_v", "damper_force", "end_stop_force"):
            np.testing.assert_array_equal(got[key][i], want[:, COLUMNS[key]], err_msg=key)
        for name in READ_ACC:
            o = IMU_COLUMNS[name]
            np.testing.assert_array_equal(got["acc"][name][i], want[:, o:o + 3], err_msg=name)
        for name in READ_ORIENTATION:
            o = IMU_COLUMNS[name]
            np.testing.assert_array_equal(got["orientation"][name][i], want[:, o + 6:o + 10],
                                          err_msg=name)
    assert np.abs(got["damper_force"]).max() > 100   # the loop did drive the dampers
    (run, *_) = run_batch(cases)
    np.testing.assert_array_equal(run[IMUS["cab_cog"][0]]["orientation"],
                                  got["orientation"]["cab_cog"][0])
    np.testing.assert_array_equal(run[N.DAMPER_APPLIED]["effort"], got["damper_force"][0])


def test_a_switch_logged_off_its_step_is_placed_on_it(tmp_path):
    """The recorder logs /cab/controller/active at its receive clock, up to its lead off the
    switch step; comfort_eval places the switch on the step the damper command shows."""
    from cabrig_common.names import DT_NS
    from cabrig_study.engine.bag import write_bag
    from cabrig_study.engine.loop import run_case

    case = Case("less", "passive", seed=1, duration=1.5, controllers=("skyhook_active_c20",),
                switches=((0.5, "skyhook_active_c20"),))
    rec = run_case(case)
    (first, (stamp, name)) = rec.active
    assert stamp == 200 * DT_NS
    for shift in (-30, 25):
        rec.active = [first, (stamp + shift * DT_NS, name)]
        write_bag(rec, tmp_path / f"shift{shift}")
        got = evaluate_bag(tmp_path / f"shift{shift}")
        assert [s["start_s"] for s in got["segments"]] == [0.0, 0.5]
        assert [s["controller"] for s in got["segments"]] == ["passive", name]
