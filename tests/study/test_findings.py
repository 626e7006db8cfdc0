"""The thesis's findings are decided from the numbers (on their 95 % intervals over seeds):
the same check flips with the numbers, and an interval across the criterion is inconclusive."""

import pytest

from cabrig_study import findings as F
from cabrig_study.plan import default_study, full_study, hardware, is_random, seed_list
from cabrig_study.results import cases
from cabrig_study.thesis import BEST_OF_FAMILY, THESIS

SEED_EFFECT = (-1.0, -0.5, 0.5, 1.0)  # per-seed offset of every preset's change (a rough seed)


def rec(scenario, preset, change, force=1000.0, seed=1, **extra):
    return {"scenario": scenario, "preset": preset, "hardware": hardware(preset), "seed": seed,
            "change_pct": change, "av": 1.0 + change / 100, "damper": {"max_force_n": force},
            **extra}


def comfort(values, spread=0.5, noise=None):
    """values: {preset: (change on less, change on badly)}, on four seeds: each change plus the
    seed's common offset x spread (plus noise[preset][seed index] if given)."""
    return [rec(road, p, ch[i] + spread * e + (noise or {}).get(p, (0,) * 4)[k], seed=k + 1)
            for p, ch in values.items() for i, road in enumerate(("less", "badly"))
            for k, e in enumerate(SEED_EFFECT)]


THESIS_LIKE = {p: (t.change_pct["less"], t.change_pct["badly"]) for p, t in THESIS.items()}


def test_thesis_transcription_and_best_of_family():
    assert len(THESIS) == 17  # Tables 5.1, 5.3, 5.5, 5.7, 5.9: 4 + 4 + 3 + 3 + 3 subcases
    assert THESIS["skyhook_semi_c5"].change_pct == {"badly": -10, "less": -21}  # Table 5.3
    assert THESIS["lqr_q20"].max_force_kn == {"badly": 3.2, "less": 0.97}  # Table 5.10
    assert set(BEST_OF_FAMILY.values()) == {
        "skyhook_active_c20", "skyhook_semi_c5", "modal_active_h100_r50_p100",
        "modal_semi_h10_r10_p5", "lqr_q10"}


def test_the_thesis_own_numbers_reproduce_its_comfort_findings():
    results = comfort({"passive": (0, 0), **THESIS_LIKE})
    got = {f.key: f.status for f in F.check_all(results)}
    for key in ("active_gain", "semi_smaller", "semi_optimum", "modal_vs_individual",
                "lqr_close"):
        assert got[key] == F.REPRODUCED, key
    assert got["handling_roll"] == F.NOT_CHECKED and got["long_dip_end_stops"] == F.NOT_CHECKED


def test_checks_flip_with_the_numbers():
    numbers = dict(THESIS_LIKE)
    numbers["skyhook_active_c20"] = numbers["skyhook_active_c50"] = (-60, -55)  # too good
    numbers["skyhook_semi_c1"] = (-40, -30)  # optimum at the end of the range
    numbers["lqr_q1"] = numbers["lqr_q10"] = numbers["lqr_q20"] = (-5, -3)
    got = {f.key: f for f in F.check_all(comfort({"passive": (0, 0), **numbers}))}
    assert got["active_gain"].status == F.NOT_REPRODUCED
    assert got["semi_optimum"].status == F.NOT_REPRODUCED
    assert got["lqr_close"].status == F.NOT_REPRODUCED
    assert any("-60.0" in e for e in got["active_gain"].evidence)


def test_handling_and_long_dip_from_metrics():
    def lane(p, roll, delay):
        return rec("lane_change_1s", p, 0.0,
                   handling={"cab_roll_max_rad": roll, "roll_delay_s": delay})

    def dip(p, force):
        return rec("long_dip", p, 0.0, end_stops={"max_force_n": force, "max_stroke_m": 0.03})

    ok = [lane("passive", 0.02, 0.10), lane("skyhook_active_c50", 0.015, 0.2),
          dip("passive", 100.0), dip("skyhook_active_c20", 900.0)]
    got = {f.key: f.status for f in F.check_all(ok)}
    assert got["handling_roll"] == F.REPRODUCED and got["long_dip_end_stops"] == F.REPRODUCED
    bad = [lane("passive", 0.02, 0.10), lane("skyhook_active_c50", 0.025, 0.05),
           dip("passive", 1000.0), dip("skyhook_active_c20", 10.0)]
    got = {f.key: f.status for f in F.check_all(bad)}
    assert got["handling_roll"] == F.NOT_REPRODUCED
    assert got["long_dip_end_stops"] == F.NOT_REPRODUCED


def test_study_plans():
    runs = default_study()
    assert len(runs) == 48 and {r.scenario for r in runs} == {"less", "badly"}  # 12 x 4 seeds
    assert {r.seed for r in runs} == {1, 2, 3, 4}
    assert all(r.duration_s == 20.0 for r in runs)
    assert "less__skyhook_active_c20__s3" in {r.name for r in runs}
    full = full_study()
    assert {r.scenario for r in full} == {"less", "badly", "lane_change_1s", "lane_change_3s",
                                         "long_dip"}
    assert sum(r.scenario == "less" for r in full) == 18 * 4  # passive + 17 subcases, 4 seeds
    # deterministic scenarios (the seed changes nothing) run once, on the first seed
    assert {r.seed for r in full if r.scenario in ("lane_change_1s", "long_dip")} == {1}
    assert sum(r.scenario == "long_dip" for r in full) == 5
    assert len({r.name for r in full}) == len(full)
    assert is_random("less") and is_random("badly") and not is_random("long_dip")
    assert not is_random("lane_change_3s")
    assert [r.seed for r in default_study(seeds=(7, 3), roads=("less",), presets=())] == [7, 3]
    assert seed_list(5, 3) == (5, 6, 7)
    with pytest.raises(ValueError):
        seed_list(1, 0)
    with pytest.raises(ValueError):
        default_study(seeds=(2, 2))


def test_findings_are_decided_on_the_interval():
    """The same mean change of -16 % (inside the 15-40 % band) is reproduced with a narrow
    interval, inconclusive with a wide one that reaches across -15 %, not reproduced when the
    whole interval is outside, and inconclusive with one seed (no interval)."""
    def active(change, spread):
        return [r for r in comfort({"passive": (0, 0), "skyhook_active_c20": (change, change)},
                                   spread) if r["preset"] in ("passive", "skyhook_active_c20")]

    def status(results):
        return F.active_gain(results).status

    assert status(active(-16.0, 0.2)) == F.REPRODUCED
    wide = active(-16.0, 3.0)
    assert status(wide) == F.INCONCLUSIVE
    f = F.active_gain(wide)
    assert "undecided" in " ".join(f.evidence) and "(n = 4)" in f.evidence[0]
    assert f.why.startswith("A 95 % interval straddles")
    assert status(active(-10.0, 1.0)) == F.NOT_REPRODUCED
    one_seed = [r for r in active(-25.0, 0.0) if r["seed"] == 1]
    assert status(one_seed) == F.INCONCLUSIVE
    assert "no interval" in F.active_gain(one_seed).evidence[0]


def test_pairing_by_seed_decides_comparisons():
    """LQR 2 points behind skyhook on every seed: the paired difference decides it (within the
    5-point tolerance) although both changes vary by +-10 points between seeds; when the
    difference itself scatters across the tolerance the finding is inconclusive."""
    both = {"passive": (0, 0), "skyhook_active_c20": (-30, -25), "lqr_q10": (-28, -23)}
    paired = comfort(both, spread=10.0)
    got = F.lqr_close(paired)
    assert got.status == F.REPRODUCED, got.evidence
    c = cases(paired)
    assert c["less", "lqr_q10"].change.half_width > 10  # each change alone: wide
    scatter = comfort(both, spread=10.0, noise={"lqr_q10": (-9, 9, -6, 6)})
    assert F.lqr_close(scatter).status == F.INCONCLUSIVE
    far = comfort({**both, "lqr_q10": (-10, -5)}, spread=10.0)
    assert F.lqr_close(far).status == F.NOT_REPRODUCED
