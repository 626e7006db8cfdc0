"""comfort_eval report on bags written with comfort_eval.bag.BagWriter from synthetic messages."""

import json

import numpy as np
import pytest

from cabrig_common import cdr
from cabrig_common import names as N
from comfort_eval import cli, iso2631
from comfort_eval.bag import BagReader, BagWriter, typestore
from comfort_eval.evaluate import EvalError, evaluate_bag
from comfort_eval.synthetic import write_bag

FS = 400.0
DUR = 6.0
N_SAMPLES = int(DUR * FS) + 1
T = np.arange(N_SAMPLES) / FS
AMP = {"x": 0.3, "y": 0.2, "z": 0.6}
FREQ = {"x": 2.0, "y": 4.0, "z": 5.0}
# a 1 s fade-in, as a run that starts from rest (no start-up transient of the weighting filters)
ENVELOPE = np.where(T < 1.0, np.sin(np.pi / 2 * T) ** 2, 1.0)


def _bpillar(scale=1.0):
    acc = np.stack([scale * AMP[a] * ENVELOPE * np.sin(2 * np.pi * FREQ[a] * T) for a in "xyz"],
                   axis=1)
    acc[:, 2] += 9.81
    return {"acc": acc}


def _expected_aw(a, scale=1.0):
    """|W(f)| times the r.m.s. of the (slowly modulated) sine."""
    kind = iso2631.AXIS_WEIGHTING[a]
    return (scale * AMP[a] / np.sqrt(2) * np.sqrt(np.mean(ENVELOPE**2))
            * abs(iso2631.response(FREQ[a], kind)))


def _full_signals():
    z = np.zeros((N_SAMPLES, 4))
    # a lane change: one steering period from 1 to 3 s, the cab roll following 0.25 s later
    steer = np.where((T > 1) & (T < 3), 0.5 * np.sin(np.pi * (T - 1)), 0.0)
    roll = 0.04 * np.interp(T - 0.25, T, steer)
    q = np.stack([np.sin(roll / 2), 0 * T, 0 * T, np.cos(roll / 2)], axis=1)
    stops = z.copy()
    stops[(T >= 1) & (T < 1.1), 2] = 3000.0
    return {
        N.IMU_B_PILLAR: _bpillar(),
        N.IMU_FLOOR_FRONT_RIGHT: {
            "acc": np.stack([0 * T, 0.4 * ENVELOPE * np.sin(2 * np.pi * 3 * T), 9.81 + 0 * T],
                            axis=1)},
        N.IMU_CAB_COG: {"acc": np.stack([0 * T, 1.5 * np.sin(2 * np.pi * 0.5 * T),
                                         9.81 + 0 * T], axis=1), "q": q},
        N.IMU_CHASSIS_COG: {"acc": np.zeros((N_SAMPLES, 3)),
                            "q": np.tile([0.0, 0.0, 0.0, 1.0], (N_SAMPLES, 1))},
        N.IMU_FRONT_AXLE: {"acc": np.stack([0 * T, -0.8 + 0 * T, 0 * T], axis=1)},
        N.DAMPER_APPLIED: {"position": z + 0.01, "velocity": z + 0.1, "effort": z + 200.0},
        N.END_STOPS: {"effort": stops},
        N.STEERING: {"position": steer[:, None]},
    }


@pytest.fixture(scope="module")
def full_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "full"
    write_bag(path, _full_signals(), FS, switches=[(0.0, "passive")])
    return path


@pytest.fixture(scope="module")
def switch_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "switch"
    sig = _bpillar()
    sig["acc"][T >= 3.0, :2] *= 2.0  # x, y double after the switch, z unchanged
    write_bag(path, {N.IMU_B_PILLAR: sig}, FS, switches=[(0.0, "passive"), (3.0, "lqr_q10")])
    return path


def test_synthetic_cdr_matches_rosbags(full_bag):
    """The test bags' bytes and the columnar decoder both agree with rosbags."""
    store = typestore()
    bag = BagReader(full_bag)
    raws = {t: [] for t in (N.IMU_CAB_COG, N.DAMPER_APPLIED)}
    for topic, _, raw in bag.messages(topics=list(raws), raw=True):
        raws[topic].append(raw)
    imu = cdr.decode_imu(raws[N.IMU_CAB_COG][:50])
    js = cdr.decode_joint_state(raws[N.DAMPER_APPLIED][:50], N.CORNERS)
    for i in (0, 17, 49):
        m = store.deserialize_cdr(raws[N.IMU_CAB_COG][i], "sensor_msgs/msg/Imu")
        assert imu["stamp_ns"][i] == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        q, a = m.orientation, m.linear_acceleration
        np.testing.assert_array_equal(imu["orientation"][i], [q.x, q.y, q.z, q.w])
        np.testing.assert_array_equal(imu["linear_acceleration"][i], [a.x, a.y, a.z])
        j = store.deserialize_cdr(raws[N.DAMPER_APPLIED][i], "sensor_msgs/msg/JointState")
        assert list(j.name) == list(N.CORNERS)
        for f in ("position", "velocity", "effort"):
            np.testing.assert_array_equal(js[f][i], getattr(j, f))


def test_json_values(full_bag):
    r = evaluate_bag(full_bag)
    for key in ("bag", "duration_s", "imu_topic", "controller", "aw", "av", "comfort", "vdv",
                "mtvv", "crest_factor", "floor_aw_y", "change_pct", "damper", "end_stops",
                "handling", "segments"):
        assert key in r
    assert r["duration_s"] == pytest.approx(DUR)
    assert r["imu_topic"] == N.IMU_B_PILLAR and r["controller"] == "passive"
    for a in "xyz":
        assert r["aw"][a] == pytest.approx(_expected_aw(a), rel=0.02), a
        assert r["crest_factor"][a] == pytest.approx(np.sqrt(2) * r["mtvv"][a] / r["aw"][a],
                                                     rel=0.03)
        assert r["mtvv"][a] == pytest.approx(_expected_aw(a) / np.sqrt(np.mean(ENVELOPE**2)),
                                             rel=0.02)
        assert r["vdv"][a] == pytest.approx(
            (np.sum((r["mtvv"][a] * np.sqrt(2) * ENVELOPE) ** 4 * 3 / 8) / FS) ** 0.25, rel=0.03)
    assert r["av"] == pytest.approx(iso2631.combined(r["aw"]))
    assert r["comfort"] == iso2631.comfort_label(r["av"])
    assert r["floor_aw_y"] == pytest.approx(
        0.4 / np.sqrt(2) * np.sqrt(np.mean(ENVELOPE**2)) * abs(iso2631.response(3, "d")), rel=0.02)
    assert r["change_pct"] is None
    d = r["damper"]
    assert d["max_force_n"] == pytest.approx(200.0) and d["rms_force_n"] == pytest.approx(200.0)
    assert d["energy_j"] == pytest.approx(4 * 200 * 0.1 * N_SAMPLES / FS, rel=1e-5)
    e = r["end_stops"]
    assert e["max_force_n"] == 3000.0 and e["contact_time_s"] == pytest.approx(0.1)
    assert e["max_stroke_m"] == pytest.approx(0.01)
    h = r["handling"]
    assert h["cab_roll_max_rad"] == pytest.approx(0.02, rel=1e-4)
    assert h["cab_roll_relative_max_rad"] == pytest.approx(0.02, rel=1e-4)
    assert h["cab_pitch_max_rad"] == pytest.approx(0.0, abs=1e-9)
    assert h["cab_lateral_acc_max_mps2"] == pytest.approx(1.5, rel=1e-4)
    assert h["front_axle_lateral_acc_max_mps2"] == pytest.approx(0.8)
    # the steering leads the roll by 0.25 s
    assert h["roll_delay_s"] == pytest.approx(0.25, abs=2 / FS)
    assert len(r["segments"]) == 1 and r["segments"][0]["controller"] == "passive"


def test_a_segment_over_the_whole_run_has_the_runs_numbers(full_bag):
    """One controller throughout: its segment is the run's window [start, end] (evaluated
    once, copied), and a copy of its own."""
    from comfort_eval.evaluate import _floor_weighted, _metrics, load_run, weighted_signals

    r = evaluate_bag(full_bag)
    run = load_run(full_bag)
    w, running = weighted_signals(run)
    want = _metrics(run, w, running, _floor_weighted(run), float(run.imu.t[0]),
                    float(run.imu.t[-1]), True, None)
    (seg,) = r["segments"]
    assert {k: seg[k] for k in want} == want == {k: r[k] for k in want}
    seg["damper"]["corners"]["fl"]["max_force_n"] = -1.0
    seg["aw"]["x"] = -1.0
    assert r["damper"]["corners"]["fl"]["max_force_n"] == 200.0 and r["aw"]["x"] > 0


def test_missing_topics_are_null(tmp_path):
    write_bag(tmp_path / "only_imu", {N.IMU_B_PILLAR: _bpillar()}, FS)
    r = evaluate_bag(tmp_path / "only_imu")
    assert r["controller"] is None and r["segments"] == []
    assert r["floor_aw_y"] is None
    assert all(v is None for k, v in r["damper"].items())
    assert all(r["end_stops"][k] is None for k in ("max_force_n", "contact_time_s",
                                                   "max_stroke_m"))
    assert all(v is None for v in r["handling"].values())
    assert r["aw"]["z"] == pytest.approx(_expected_aw("z"), rel=0.02)


def test_segments_by_active_controller_and_baseline(switch_bag, tmp_path):
    base = tmp_path / "base"
    write_bag(base, {N.IMU_B_PILLAR: _bpillar()}, FS)
    base_av = evaluate_bag(base)["av"]
    r = evaluate_bag(switch_bag, baseline_av=base_av)
    assert r["controller"] == "passive -> lqr_q10"
    s1, s2 = r["segments"]
    assert (s1["controller"], s2["controller"]) == ("passive", "lqr_q10")
    assert s1["start_s"] == 0.0 and s1["end_s"] == pytest.approx(3.0)
    assert s2["end_s"] == pytest.approx(DUR) and s2["duration_s"] == pytest.approx(3.0)
    fade = np.sqrt(np.mean(ENVELOPE[T < 3.0] ** 2))  # the first segment holds the fade-in
    assert s2["aw"]["x"] / s1["aw"]["x"] == pytest.approx(2.0 / fade, rel=0.03)
    assert s2["aw"]["z"] / s1["aw"]["z"] == pytest.approx(1.0 / fade, rel=0.03)
    assert s1["change_pct"] < 0 < s2["change_pct"]
    assert r["change_pct"] == pytest.approx(100 * (r["av"] / base_av - 1))
    assert r["change_pct"] > 5


def test_cli_json_table_and_plots(full_bag, switch_bag, tmp_path, capsys):
    plots = tmp_path / "plots"
    assert cli.main(["report", str(full_bag), str(switch_bag), "--baseline", str(full_bag),
                     "--json", "--plots", str(plots), "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["bag"] for r in out["runs"]] == [str(full_bag), str(switch_bag)]
    assert out["runs"][0]["change_pct"] == pytest.approx(0.0, abs=1e-9)
    for name in ("full_spectra", "full_time", "full_handling", "full_end_stops",
                 "switch_spectra", "switch_time", "change"):
        png = plots / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert not (plots / "switch_handling.png").exists()
    assert cli.main(["report", str(switch_bag)]) == 0
    table = capsys.readouterr().out
    assert "av [m/s2]" in table and "segments of switch" in table and "lqr_q10" in table


def test_console_script_help():
    import subprocess
    import sys
    from pathlib import Path

    exe = str(Path(sys.executable).parent / "comfort_eval")
    for args in (["--help"], ["report", "--help"], ["repair", "--help"]):
        out = subprocess.run([exe, *args], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0 and "usage: comfort_eval" in out.stdout, args
    out = subprocess.run([exe, "report"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "BAG" in out.stderr


def _error(path, capsys) -> str:
    assert cli.main(["report", str(path), "--quiet"]) == 1
    return capsys.readouterr().err


def test_error_missing_and_not_a_bag(tmp_path, capsys):
    assert "no such bag directory" in _error(tmp_path / "nope", capsys)
    (tmp_path / "plain").mkdir()
    assert "metadata.yaml: missing" in _error(tmp_path / "plain", capsys)


def test_error_empty_bag(tmp_path, capsys):
    with BagWriter(tmp_path / "empty") as w:
        w.add_topic(N.IMU_B_PILLAR, "sensor_msgs/msg/Imu")
    err = _error(tmp_path / "empty", capsys)
    assert str(tmp_path / "empty") in err and "empty" in err


def test_error_truncated_then_repaired(tmp_path, capsys):
    path = tmp_path / "cut"
    sig = {N.IMU_B_PILLAR: {"acc": np.zeros((int(4 * FS), 3))}}
    write_bag(path, sig, FS)
    mcap = next(path.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])
    err = _error(path, capsys)
    assert "truncated" in err and "comfort_eval repair" in err
    assert cli.main(["repair", str(path)]) == 0
    assert "recovered" in capsys.readouterr().out
    r = evaluate_bag(path)
    assert 0 < r["duration_s"] < 4.0


def test_error_no_imu_topic(tmp_path, capsys):
    write_bag(tmp_path / "noimu", {N.DAMPER_APPLIED: {"effort": np.zeros((10, 4))}}, FS)
    err = _error(tmp_path / "noimu", capsys)
    assert "no IMU topic /cab/imu/b_pillar" in err and N.DAMPER_APPLIED in err


def test_error_nan_sample(tmp_path, capsys):
    sig = _bpillar()
    sig["acc"][1234, 1] = np.nan
    write_bag(tmp_path / "nan", {N.IMU_B_PILLAR: sig}, FS)
    err = _error(tmp_path / "nan", capsys)
    assert "NaN/inf acc in message 1234" in err and N.IMU_B_PILLAR in err


def test_error_non_monotonic_stamps(tmp_path, capsys):
    path = tmp_path / "backwards"
    with BagWriter(path) as w:
        w.add_topic(N.IMU_B_PILLAR, "sensor_msgs/msg/Imu")
        for k in range(100):
            stamp = (k if k != 50 else 40) * N.DT_NS
            w.write(N.IMU_B_PILLAR, k * N.DT_NS, cdr.imu_cdr(stamp, "b_pillar", (0.0, 0.0, 9.81)))
    err = _error(path, capsys)
    assert "not strictly increasing at message 50" in err and str(path) in err


def test_evaluate_bag_raises_eval_error(tmp_path):
    with pytest.raises(EvalError, match="no such bag directory"):
        evaluate_bag(tmp_path / "missing")


def test_error_orientation_not_reported(tmp_path, capsys):
    n = 800
    write_bag(tmp_path / "q0", {N.IMU_B_PILLAR: {"acc": np.zeros((n, 3))},
                                N.IMU_CAB_COG: {"acc": np.zeros((n, 3)), "q": np.zeros((n, 4))}},
              FS)
    err = _error(tmp_path / "q0", capsys)
    assert N.IMU_CAB_COG in err and "not a unit quaternion" in err
