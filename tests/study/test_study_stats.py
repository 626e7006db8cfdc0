"""The study over several seeds, without the node graph: synthetic bags named as the runner
names them, each controller paired with the passive run of its seed; the report's statistics;
the seed options of cabrig_study."""

import json

import numpy as np
import pytest

from cabrig_common import names as N
from cabrig_study import cli, plan
from cabrig_study.report import comfort_table, write_report
from cabrig_study.results import cases, evaluate_study
from comfort_eval.stats import mean_ci, paired_change
from comfort_eval.synthetic import write_bag

FS = 200.0
T = np.arange(int(2.0 * FS) + 1) / FS  # 2.0 s span
ROUGH = {1: 0.9, 2: 1.0, 3: 1.25}  # the seed's road roughness
GAIN = {1: 0.70, 2: 0.74, 3: 0.72}  # skyhook_active_c20's av / passive's av per seed


def _bag(path, scale):
    acc = np.stack([scale * 0.2 * np.sin(2 * np.pi * 2 * T), scale * 0.1 * np.sin(
        2 * np.pi * 3 * T), 9.81 + scale * 0.5 * np.sin(2 * np.pi * 4 * T)], axis=1)
    effort = np.full((T.size, 4), 800.0 * scale)
    write_bag(path, {N.IMU_B_PILLAR: {"acc": acc}, N.DAMPER_APPLIED: {
        "position": 0 * effort, "velocity": 0 * effort, "effort": effort}}, FS)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    runs = plan.default_study(seeds=tuple(ROUGH), duration_s=2.0, roads=("less",),
                              presets=("skyhook_active_c20",))
    for r in runs:
        _bag(d / r.name, ROUGH[r.seed] * (GAIN[r.seed] if r.controller != "passive" else 1.0))
    return d, runs, evaluate_study(runs, d, jobs=1)


def test_each_run_is_paired_with_the_passive_run_of_its_seed(study):
    d, runs, results = study
    assert sorted(r.name for r in runs) == sorted(
        f"less__{p}__s{s}" for p in ("passive", "skyhook_active_c20") for s in ROUGH)
    sky = {r["seed"]: r for r in results if r["preset"] == "skyhook_active_c20"}
    for seed, g in GAIN.items():
        assert sky[seed]["change_pct"] == pytest.approx(100 * (g - 1), abs=1e-3)
    c = cases(results)["less", "skyhook_active_c20"]
    assert c.change.n == 3 and c.seeds == [1, 2, 3]
    truth = paired_change([sky[s]["av"] for s in ROUGH],
                          [r["av"] for s in ROUGH for r in results
                           if r["preset"] == "passive" and r["seed"] == s])
    assert c.change.mean == pytest.approx(truth.mean) and c.change.low == pytest.approx(
        truth.low)
    assert c.change.mean == pytest.approx(-28.0, abs=1e-3)
    # paired: the roughness of the seed does not widen the interval of the change
    assert c.change.half_width == pytest.approx(mean_ci([-30, -26, -28]).half_width, rel=1e-3)
    assert c.av.half_width > 0.1 * c.av.mean


def test_report_gives_mean_interval_and_n(study):
    d, _, results = study
    path, rows, findings = write_report(results, d, "t", ["note"])
    table = comfort_table(rows)
    sky = next(ln for ln in table.splitlines() if "skyhook_active_c20" in ln)
    cells = [c.strip() for c in sky.strip("|").split("|")]
    assert cells[3] == "3"  # n
    assert cells[5].startswith("-28.0 ± ") and " ± " in cells[4] and " ± " in cells[7]
    assert cells[6] == "-32.0"  # thesis, Table 5.1, less road
    md = path.read_text()
    assert "Student-t confidence interval" in md and sky in md
    js = json.loads((d / "report" / "results.json").read_text())
    row = next(r for r in js["comfort_table"] if r["preset"] == "skyhook_active_c20")
    assert row["n"] == 3 and row["seeds"] == [1, 2, 3]
    assert row["change_ci"][0] < -28.0 < row["change_ci"][1]
    assert "paired" in row["change_method"] and js["confidence"] == 0.95
    assert (d / "report" / "comfort_change.png").stat().st_size > 1000
    # three seeds: -28.0 +- 5.0 % lies inside the 15-40 % band of the active-gain finding
    active = next(f for f in findings if f.key == "active_gain")
    assert active.status == "reproduced" and "(n = 3)" in active.evidence[0]


def test_a_missing_passive_seed_is_an_error(study):
    d, runs, _ = study
    without = [r for r in runs if not (r.controller == "passive" and r.seed == 2)]
    with pytest.raises(ValueError, match="no passive benchmark run for less seed 2"):
        evaluate_study(without, d, jobs=1)
    more = plan.default_study(seeds=(1, 9), duration_s=2.0, roads=("less",), presets=())
    with pytest.raises(ValueError, match=r"1 run\(s\) not recorded .*less__passive__s9"):
        evaluate_study(more, d, jobs=1)


@pytest.mark.parametrize("argv, seeds", [
    ([], (1, 2, 3, 4)), (["--seed", "5"], (5, 6, 7, 8)), (["--seeds", "2"], (1, 2)),
    (["--seed", "3", "--seeds", "1"], (3,)), (["--seed-list", "9,2,4"], (9, 2, 4)),
])
def test_seed_options(argv, seeds):
    runs = cli.build_runs(cli.parser().parse_args(argv))
    assert tuple(dict.fromkeys(r.seed for r in runs)) == seeds
    assert len(runs) == 12 * len(seeds)


@pytest.mark.parametrize("argv", [["--seeds", "0"], ["--seed-list", "1,2", "--seeds", "2"],
                                  ["--seed-list", "3", "--seed", "3"], ["--seed-list", "1,x"],
                                  ["--seed-list", "2,2"]])
def test_bad_seed_options_exit_2(argv, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:  # --report-only: a regression runs no node graph
        code = cli.main([*argv, "--report-only", "--out", str(tmp_path)])
        raise SystemExit(code)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err
