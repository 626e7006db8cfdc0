"""cabrig_tune: bad input refused before a trial, two workers sharing one storage, resumption,
and the chosen preset file as the controller node and the graph load it."""

import json
import subprocess

import optuna
import pytest
from conftest import BIN, REPO

from cab_controller.laws import make_law
from cabrig_study import tune
from cabrig_study.presetfile import read_preset_file

TINY = ["--preset", "skyhook_semi_c5", "--gain", "c_sky=500:20000:log", "--road", "less",
        "--train-seeds", "1", "--val-seeds", "1", "--duration", "0.5", "--workers", "1",
        "--no-progress"]


@pytest.mark.parametrize("args, message", [
    (["--preset", "nope", "--gain", "c_sky=1:2"], "unknown preset 'nope'"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_heave=1:2"], "unknown gain 'c_heave'"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=1:2e8"], "c_sky must be >= 0 and <= 1e+07"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=0:2:log"], "a log range needs LO > 0"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=5:2"], "need finite LO < HI"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=1:2", "--road", "nowhere"],
     "unknown scenario 'nowhere'"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=1:2", "--storage",
      "sqlite:////nonexistent-dir/x.db"], "cannot open the Optuna storage"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=1:2", "--storage",
      "journal:/nonexistent-dir/x.log"], "cannot open the Optuna storage"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=1:2", "--storage", "nowhere"],
     "expected an RDB URL"),
])
def test_bad_input_refused_before_any_trial(tmp_path, capsys, args, message):
    out = tmp_path / "t"
    assert tune.main([*args, "--out", str(out), "--trials", "1"]) == 2
    assert message in capsys.readouterr().err
    assert not (out / "runs.jsonl").exists()


@pytest.mark.parametrize("args, message", [
    (["--train-seeds", "1-3", "--val-seeds", "3-4"], "validation seeds [3] are training seeds"),
    (["--constraint", "long_dip:speed"], "unknown metric(s) speed"),
    (["--constraint", "nowhere:av"], "unknown scenario 'nowhere'"),
    (["--constraint", "long_dip"], "expected SCENARIO[@S]:METRIC"),
    (["--constraint", "long_dip@0:av"], "the duration after @ must be in (0, 3600] s"),
])
def test_bad_seeds_and_constraints_refused(tmp_path, capsys, args, message):
    out = tmp_path / "t"
    assert tune.main([*TINY[:4], *args, "--out", str(out), "--trials", "1"]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("text", ["0", "5-3", "1,1", "a-b", "-2"])
def test_bad_seed_lists_are_argparse_errors(tmp_path, text):
    with pytest.raises(SystemExit) as exc:
        tune.main([*TINY[:4], "--train-seeds", text, "--out", str(tmp_path / "t")])
    assert exc.value.code == 2


def test_realistic_sensors_constraint_cases_and_the_dav_objective(tmp_path):
    from cabrig_study.grid import case_of
    from cabrig_study.runstore import RunStore
    from comfort_eval.stats import paired_change

    out = tmp_path / "t"
    assert tune.main(["--preset", "skyhook_semi_c5", "--gain", "c_sky=500:20000:log",
                      "--road", "less", "--train-seeds", "101-102", "--val-seeds", "5-5",
                      "--duration", "0.5", "--workers", "1", "--no-progress",
                      "--sensors", "realistic", "--objective", "dav",
                      "--constraint", "long_dip@3:av,end_stop", "--enqueue-preset",
                      "--validate-chosen", "--sampler-seed", "2", "--trials", "3",
                      "--force-limit", "1e5", "--out", str(out)]) == 0
    study = optuna.load_study(study_name="tune_skyhook_semi_c5",
                              storage=f"sqlite:///{out / 'optuna.db'}")
    trials = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(trials) == 3 and trials[0].params == {"c_sky": 5000.0}  # the preset's own
    store = RunStore(out / "runs.jsonl")
    sensors = {"sensor_noise": 0.05, "sensor_latency_steps": 2}

    def run(scenario, seed, preset, gains, duration):
        case = case_of(scenario, seed, None, duration, preset, gains, None, sensors)
        assert case.noise_seed == seed
        return store.run(case)

    for t in trials:  # every objective and constraint again from the stored runs
        mine = [run("less", s, "skyhook_semi_c5", t.params, 0.5)["av"] for s in (101, 102)]
        base = [run("less", s, "passive", {}, 0.5)["av"] for s in (101, 102)]
        assert t.values[0] == pytest.approx(paired_change(mine, base).mean, rel=1e-12)
        dip, dip_p = (run("long_dip", 101, p, g, 3.0) for p, g in
                      (("skyhook_semi_c5", t.params), ("passive", {})))
        want = [(dip["av"] - dip_p["av"]) / dip_p["av"],
                (dip["end_stops"]["max_force_n"] - dip_p["end_stops"]["max_force_n"])
                / max(dip_p["end_stops"]["max_force_n"], 1.0)]
        assert t.user_attrs["constraints"][2:] == pytest.approx(want, rel=1e-12)
    doc = json.loads((out / "tune_report.json").read_text())
    ok = [t for t in study.best_trials if all(c <= 0 for c in t.user_attrs["constraints"])]
    assert doc["chosen"]["trial"] == min(ok, key=lambda t: t.values[0]).number
    assert [r["validation"] is not None for r in doc["pareto"]] == \
        [r["trial"] == doc["chosen"]["trial"] for r in doc["pareto"]]
    assert run("less", 5, "skyhook_semi_c5", doc["chosen"]["gains"], 0.5)["av"] == \
        doc["chosen"]["validation"]["av"]["mean"]


def test_resumes_its_sqlite_study_and_writes_the_chosen_preset(tmp_path, capsys):
    out = tmp_path / "t"
    assert tune.main([*TINY, "--out", str(out), "--trials", "2", "--no-report"]) == 0
    assert tune.main([*TINY, "--out", str(out), "--trials", "1", "--sampler-seed", "3"]) == 0
    study = optuna.load_study(study_name="tune_skyhook_semi_c5",
                              storage=f"sqlite:///{out / 'optuna.db'}")
    trials = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(trials) == 3
    preset, gains = read_preset_file(out / "skyhook_semi_c5_tuned.yaml")
    doc = json.loads((out / "tune_report.json").read_text())
    ok = [t for t in study.best_trials if t.values[2] <= doc["force_limit_n"]
          and t.values[1] <= doc["passive_end_stop_peak_n"]]
    best = min(ok, key=lambda t: t.values[0])
    assert doc["chosen"]["trial"] == best.number
    assert preset == "skyhook_semi_c5"
    assert gains == {"c_sky": best.params["c_sky"], "v0": 0.01}
    assert make_law(preset, None, **gains).gains == gains
    assert "(chosen)" in capsys.readouterr().out
    # other settings on the same study are refused, not mixed in
    assert tune.main([*TINY, "--out", str(out), "--duration", "1"]) == 2


def test_two_workers_share_one_journal_storage(tmp_path):
    out, journal = tmp_path / "t", tmp_path / "shared.log"
    cmd = [str(BIN / "cabrig_tune"), *TINY, "--out", str(out), "--storage", f"journal:{journal}",
           "--trials", "3", "--no-report"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    try:
        results = [(p.wait(timeout=600), p.stderr.read()) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert [rc for rc, _ in results] == [0, 0], results
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(journal)))
    trials = optuna.load_study(study_name="tune_skyhook_semi_c5", storage=storage).trials
    assert [t.state for t in trials] == [optuna.trial.TrialState.COMPLETE] * 6
    assert sorted(t.number for t in trials) == list(range(6))
    assert len({t.user_attrs["worker"] for t in trials}) == 2
    assert len({t.params["c_sky"] for t in trials}) == 6


def _tuned_file(tmp_path, c_sky: float):
    from cabrig_study.presetfile import write_preset_file

    return write_preset_file(tmp_path / "tuned.yaml", "skyhook_semi_c5", {"c_sky": c_sky},
                             "test")


def test_controller_node_loads_the_preset_file_as_it_is(tmp_path, ros_domain):
    import rclpy

    from cab_controller.nodes import ControllerNode

    path = _tuned_file(tmp_path, 3456.5)
    argv = ["skyhook_controller", "--ros-args", "-p", "preset:=skyhook_semi_c5",
            "--params-file", str(path)]
    rclpy.init(args=argv)
    try:
        node = ControllerNode("skyhook", argv)
        assert node.get_name() == "skyhook_semi_c5"
        assert node.law.gains == {"c_sky": 3456.5, "v0": 0.01}
        node.destroy_node()
    finally:
        rclpy.shutdown()


def test_rig_runs_the_preset_file_through_the_graph(tmp_path, ros_domain):
    path = _tuned_file(tmp_path, 2345.5)
    bag = tmp_path / "bag"
    p = subprocess.run([str(REPO / "scripts" / "rig.sh"), "--scenario", "less", "--controller",
                        "skyhook_semi_c5", "--params-file", str(path), "--duration", "0.5",
                        "--bag", str(bag), "--quiet"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    log = (bag / "logs" / "damper_mux.log").read_text()  # the controller hosted by the mux
    assert "skyhook_semi_c5" in log and "'c_sky': 2345.5" in log, log
