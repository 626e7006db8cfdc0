"""comfort_eval.stats: the intervals cover the truth at the stated rate; paired vs unpaired;
n = 1; bad input."""

import math

import numpy as np
import pytest

from comfort_eval import stats as S

DRAWS = 2000
N = 4


def _coverage(intervals, truth):
    return np.mean([iv.low <= truth <= iv.high for iv in intervals])


def test_t_interval_covers_the_mean_at_95_percent():
    rng = np.random.default_rng(20151)
    mu, sd = 0.15, 0.02  # e.g. av of one case over road seeds
    samples = rng.normal(mu, sd, size=(DRAWS, N))
    cover = _coverage([S.mean_ci(x) for x in samples], mu)
    assert abs(cover - 0.95) <= 0.015, cover
    # the test can fail: the normal-quantile interval (1.96 s / sqrt(n)) is too narrow for n = 4
    z = np.mean([abs(x.mean() - mu) <= 1.96 * x.std(ddof=1) / math.sqrt(N) for x in samples])
    assert z < 0.95 - 0.015, z


def test_hand_computed_interval():
    iv = S.mean_ci([1.0, 2.0, 3.0, 4.0])
    # mean 2.5, s = sqrt(5/3) = 1.29099, t(0.975, 3) = 3.18245: half-width 2.05426
    assert iv.mean == pytest.approx(2.5)
    assert iv.sd == pytest.approx(1.290994, rel=1e-6)
    assert iv.half_width == pytest.approx(2.054261, rel=1e-6)
    assert (iv.n, iv.method) == (4, S.STUDENT_T)
    assert iv.text(".2f", " %") == "2.50 % [0.45, 4.55] (n = 4)"
    assert S.pm(iv.mean, iv.half_width, "+.1f") == "+2.5 ± 2.1"
    assert S.pm(0.5, None, ".2f") == "0.50"
    assert S.mean_ci([1.0, 2.0, 3.0, 4.0], confidence=0.5).half_width < iv.half_width


def _paired_draw(rng, change):
    """Four seeds: a common road-roughness factor (30 % spread) times a small per-run scatter."""
    road = 1.0 + 0.3 * rng.standard_normal(N)
    base = 0.15 * np.abs(road)
    ctrl = base * (1 + change / 100) * (1 + 0.02 * rng.standard_normal(N))
    return ctrl, base


def test_paired_change_covers_the_true_change_and_is_narrower_than_unpaired():
    rng = np.random.default_rng(7)
    change = -30.0
    draws = [_paired_draw(rng, change) for _ in range(DRAWS)]
    paired = [S.paired_change(c, b) for c, b in draws]
    assert abs(_coverage(paired, change) - 0.95) <= 0.015
    assert all(iv.method == S.PAIRED_CHANGE for iv in paired[:3])
    unpaired = [S.unpaired_change(c, b) for c, b in draws]
    # the seed's roughness is common to both runs: pairing removes it
    ratio = np.median([u.half_width / p.half_width for u, p in zip(unpaired, paired,
                                                                   strict=True)])
    assert ratio > 5, ratio
    assert "Welch" in unpaired[0].method


def test_welch_covers_the_difference_of_independent_means():
    rng = np.random.default_rng(11)
    a = rng.normal(1.0, 0.1, size=(DRAWS, N))
    b = rng.normal(1.3, 0.3, size=(DRAWS, N + 2))  # unequal variances and sizes
    cover = _coverage([S.welch_difference(x, y) for x, y in zip(a, b, strict=True)], -0.3)
    # Welch's degrees of freedom are an approximation (slightly conservative here: 0.96)
    assert abs(cover - 0.95) <= 0.02, cover
    # clearly different means: the interval excludes 0
    assert S.welch_difference([1.0, 1.1], [2.0, 2.1]).high < 0


def test_paired_difference_and_change_by_hand():
    iv = S.paired_change([0.9, 1.8], [1.0, 2.0])  # -10 % on both seeds
    assert (iv.mean, iv.low, iv.high) == pytest.approx((-10.0, -10.0, -10.0))
    d = S.paired_difference([3.0, 5.0, 4.0], [1.0, 2.0, 3.0])
    assert d.mean == pytest.approx(2.0) and d.method == S.PAIRED
    # the mean of the paired changes, not the change of the means (a ratio of means)
    ch = S.paired_change([1.0, 1.0], [0.5, 2.0])
    assert ch.mean == pytest.approx((100.0 - 50.0) / 2)
    assert ch.mean != pytest.approx(100 * (1.0 / 1.25 - 1))


def test_one_sample_has_no_interval():
    iv = S.mean_ci([0.123])
    assert (iv.mean, iv.low, iv.high, iv.n, iv.sd) == (0.123, None, None, 1, None)
    assert iv.method == S.NO_INTERVAL and iv.half_width is None
    assert iv.text(".3f") == "0.123 (n = 1, no interval)"
    assert iv.as_dict()["half_width"] is None
    assert S.paired_change([0.9], [1.0]).low is None
    assert S.welch_difference([1.0], [1.0, 2.0]).low is None
    assert S.decide(iv, 0.0, 1.0) is None  # no interval, no decision


@pytest.mark.parametrize("values, text", [
    ([], "no values"), ([1.0, None], "value 2 of 2 is None"),
    ([1.0, float("nan"), 2.0], "value 2 of 3 is nan"), ([float("inf")], "is inf"),
    (["x"], "not a number"),
])
def test_bad_values_are_refused(values, text):
    with pytest.raises(S.StatsError, match=text):
        S.mean_ci(values, what="av")


def test_bad_pairs_are_refused():
    with pytest.raises(S.StatsError, match="2 values against 3 baseline"):
        S.paired_change([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(S.StatsError, match="not > 0"):
        S.paired_change([1.0], [0.0])
    with pytest.raises(S.StatsError, match=r"baseline\): value 1 of 1 is nan"):
        S.paired_difference([1.0], [float("nan")])
    with pytest.raises(S.StatsError, match="confidence"):
        S.mean_ci([1.0, 2.0], confidence=1.5)


def test_decide_and_combine():
    iv = S.mean_ci([-20.0, -22.0, -24.0])  # -22 +- 4.97
    assert S.decide(iv, -40, -15) is True
    assert S.decide(iv, -21, -15) is None  # straddles -21
    assert S.decide(iv, -10, 0) is False
    assert S.decide(iv, high=-10) is True and S.decide(iv, low=-10) is False
    assert S.combine([True, True]) is True
    assert S.combine([True, None]) is None
    assert S.combine([None, False, True]) is False
    assert S.combine([]) is None
