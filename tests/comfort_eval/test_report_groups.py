"""comfort_eval report --group: several synthetic bags per case, statistics over the seeds,
paired by seed from the bag names or unpaired; usage errors."""

import json

import numpy as np
import pytest

from cabrig_common import names as N
from comfort_eval import cli
from comfort_eval.groups import parse_group, seed_of
from comfort_eval.synthetic import write_bag

FS = 200.0
T = np.arange(int(2.0 * FS)) / FS
ROUGHNESS = {1: 0.8, 2: 1.0, 3: 1.3}  # per seed: a rougher road shakes every controller more
GAIN = 0.7  # the controller's av is 70 % of passive's on every seed: -30 %


def _bag(path, scale):
    acc = np.stack([scale * 0.3 * np.sin(2 * np.pi * 2.0 * T), scale * 0.2 * np.sin(
        2 * np.pi * 3.0 * T), 9.81 + scale * 0.6 * np.sin(2 * np.pi * 5.0 * T)], axis=1)
    write_bag(path, {N.IMU_B_PILLAR: {"acc": acc}}, FS)


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("groups")
    for seed, r in ROUGHNESS.items():
        _bag(d / f"less__passive__s{seed}", r)
        _bag(d / f"less__ctrl__s{seed}", GAIN * r)
        _bag(d / f"ctrl_run{seed}x", GAIN * r)  # no seed in the name
    return d


def _report(capsys, *argv):
    assert cli.main(["report", "--quiet", *argv]) == 0
    return capsys.readouterr().out


def test_paired_by_seed(bags, capsys):
    out = _report(capsys, "--json", "--group", f"passive={bags}/less__passive__s*",
                  "--group", f"ctrl={bags}/less__ctrl__s*", "--baseline-group", "passive")
    rep = json.loads(out)
    g = {x["name"]: x for x in rep["groups"]}
    assert g["ctrl"]["n"] == 3 and g["ctrl"]["seeds"] == [1, 2, 3]
    assert g["ctrl"]["pairing"] == "paired by seed"
    ch = g["ctrl"]["change_pct"]
    assert ch["mean"] == pytest.approx(-30.0, abs=1e-4)
    assert ch["half_width"] == pytest.approx(0.0, abs=1e-4)  # the seed's roughness cancels
    assert "paired" in ch["method"]
    assert g["passive"]["change_pct"]["mean"] == pytest.approx(0.0, abs=1e-9)
    av = [r["av"] for r in rep["runs"] if r["group"] == "ctrl"]
    assert g["ctrl"]["av"]["mean"] == pytest.approx(np.mean(av))
    assert g["ctrl"]["av"]["half_width"] > 0.1 * g["ctrl"]["av"]["mean"]  # the seeds' spread
    assert {r["seed"] for r in rep["runs"]} == {1, 2, 3}
    assert all(r["change_pct"] == pytest.approx(-30.0, abs=1e-4) for r in rep["runs"]
               if r["group"] == "ctrl")
    assert rep["baseline"] is None


def test_unpaired_when_the_names_give_no_seed(bags, capsys):
    out = _report(capsys, "--json", "--group", f"passive={bags}/less__passive__s*",
                  "--group", f"ctrl={bags}/ctrl_run*", "--baseline-group", "passive")
    g = {x["name"]: x for x in json.loads(out)["groups"]}["ctrl"]
    assert g["pairing"].startswith("unpaired: no seed in the name of")
    ch = g["change_pct"]
    assert "Welch" in ch["method"]
    assert ch["low"] < -30.0 < ch["high"]
    assert ch["half_width"] > 10  # the seeds' roughness is not removed
    assert ch["mean"] == pytest.approx(-30.0, abs=1e-4)  # equal means: ratio of means


def test_table_single_baseline_and_plain_runs(bags, capsys):
    out = _report(capsys, f"{bags}/less__ctrl__s2", "--baseline", f"{bags}/less__passive__s2",
                  "--group", f"ctrl={bags}/less__ctrl__s*")
    assert "groups: mean ± half-width of the 95 % Student-t interval" in out
    assert "against one baseline bag" in out
    assert "less__ctrl__s2" in out and "change of av [%]" in out
    plain = json.loads(_report(capsys, "--json", f"{bags}/less__ctrl__s1"))
    assert "groups" not in plain and len(plain["runs"]) == 1  # the ungrouped shape


def test_one_bag_group_has_no_interval(bags, capsys):
    out = _report(capsys, "--json", "--group", f"one={bags}/less__ctrl__s1")
    g = json.loads(out)["groups"][0]
    assert g["n"] == 1 and g["av"]["low"] is None and g["av"]["method"] == "n = 1: no interval"
    assert g["change_pct"] is None  # no baseline
    assert "(no CI)" in _report(capsys, "--group", f"one={bags}/less__ctrl__s1")


@pytest.mark.parametrize("argv, text", [
    (["--group", "nonsense"], "expected NAME=GLOB"),
    (["--group", "a=/nonexistent/*"], "no bag directory matches"),
    ([], "needs a BAG or a --group"),
    (["--group", "a={d}/less__ctrl__s*", "--group", "a={d}/ctrl_run*"], "unique"),
    (["--group", "a={d}/less__ctrl__s*", "--baseline-group", "b"], "is not a --group"),
    (["--group", "a={d}/less__ctrl__s*", "--baseline-group", "a", "--baseline",
      "{d}/less__passive__s1"], "exclude each other"),
])
def test_usage_errors_exit_2(bags, capsys, argv, text):
    with pytest.raises(SystemExit) as exc:
        cli.main(["report", *(a.format(d=bags) for a in argv)])
    assert exc.value.code == 2
    assert text in capsys.readouterr().err


def test_seed_from_the_name_and_glob_lists(bags):
    assert seed_of("bags/x/less__lqr_q10__s12") == 12
    assert seed_of("run-seed3/") == 3 and seed_of("a_s_7") == 7 and seed_of("bus3") is None
    g = parse_group(f"both={bags}/less__ctrl__s1,{bags}/ctrl_run*")
    assert [p.rsplit("/", 1)[1] for p in g.bags] == ["less__ctrl__s1", "ctrl_run1x",
                                                     "ctrl_run2x", "ctrl_run3x"]


def test_group_change_chart_with_error_bars(bags, capsys, tmp_path):
    from comfort_eval import plots

    rep = json.loads(_report(capsys, "--json", "--group", f"passive={bags}/less__passive__s*",
                             "--group", f"ctrl={bags}/ctrl_run*", "--baseline-group", "passive"))
    path = plots.group_change_chart(rep["groups"], tmp_path / "groups_change.png")
    assert path.stat().st_size > 1000
