"""The study beyond the thesis: its summary and target verdicts on synthetic runs."""

import numpy as np
import pytest

from cabrig_study import beyond


def synthetic_runs(seeds, thesis_seeds):
    """passive av 1.0 + 0.1 seed; row k (its index, passive 0) 10 k % below it; long dip and
    lane change peaks chosen so that the semi-active rows meet them and the active miss."""
    runs = {}
    rows = [beyond.PASSIVE[:2]] + [r[:2] for r in beyond.ROWS]
    for k, (system, label) in enumerate(rows):
        for road in beyond.ROADS:
            for s in beyond.row_seeds(label, seeds, thesis_seeds):
                runs[system, label, road, s] = {"av": (1.0 + 0.1 * s) * (1 - 0.1 * k),
                                                "f_max": 1000.0 * (k + 1) + s, "stop_max": 0.0}
        stop, roll = {"passive": (1000.0, 0.05), "semi": (100.0 * k, 0.01),
                      "active": (5000.0, 0.06)}[system]
        runs[system, label, "long_dip", seeds[0]] = {"av": 1.0 - 0.1 * k, "stop_max": stop,
                                                     "f_max": 500.0, "roll_max": 0.0}
        runs[system, label, "lane_change_1s", seeds[0]] = {"av": 1.0, "roll_max": roll,
                                                           "f_max": 0.0, "stop_max": 0.0}
    return runs


def test_summary_pairs_by_seed_and_the_thesis_rows_use_their_seeds():
    seeds = list(range(1, 9))
    summary = beyond.summarise(synthetic_runs(seeds, 4), seeds, 4)
    row = summary["semi", "tuned law, realistic hardware"]  # k = 3: -30 % on every seed
    assert row["less"]["dav"].mean == pytest.approx(-30.0) and row["less"]["n"] == 8
    assert row["less"]["dav"].low == pytest.approx(-30.0)  # identical pairs: no spread
    thesis = summary["semi", "thesis law, ideal hardware"]
    assert thesis["badly"]["n"] == 4 and thesis["badly"]["dav"].mean == pytest.approx(-10.0)
    assert row["less"]["f_max"].mean == pytest.approx(4000.0 + np.mean(seeds))


def test_target_verdicts():
    seeds = list(range(1, 9))
    verdicts = {t: met for t, _, _, met in beyond.targets(
        beyond.summarise(synthetic_runs(seeds, 4), seeds, 4))}
    assert verdicts["tuned_semi: dav on less <= -25 %"]              # -30 %
    assert verdicts["tuned_semi: dav on badly <= -15 %"]
    assert verdicts["tuned_active: dav on less <= -40 %"]            # -60 %
    assert not verdicts["tuned_active: peak actuator force <= 3900 N"]  # 7000 N
    assert verdicts["tuned_semi: long dip end-stop peak <= passive, av improved"]  # 300 N
    assert not verdicts["tuned_active: long dip end-stop peak <= passive, av improved"]
    assert verdicts["tuned_semi: 1 s lane change peak roll <= passive"]
    assert not verdicts["tuned_active: 1 s lane change peak roll <= passive"]


def test_tuned_only_runs_passive_and_the_tuned_presets():
    rows = tuple(r for r in beyond.ROWS if r[1].startswith("tuned"))
    todo = beyond.jobs([1, 2], 10.0, 1, rows)
    assert {j[3] for j in todo} == {"passive", "tuned_semi", "tuned_active"}
    assert len(todo) == 3 * (2 * 2 + 2)  # two roads on both seeds, two flat cases once
    summary = beyond.summarise(synthetic_runs([1, 2], 1), [1, 2], 1, rows)
    assert list(summary) == [("semi", "tuned law, realistic hardware"),
                             ("active", "tuned law, realistic hardware")]
