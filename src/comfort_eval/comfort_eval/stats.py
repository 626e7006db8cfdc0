"""Statistics over road seeds: means with 95 % Student-t confidence intervals (no rclpy).

One 20 s road realisation is one sample of a random process; a study runs each case on several
seeds and reports the mean with its interval. The methods:

* `mean_ci(values)`: mean and the two-sided Student-t interval, mean +- t(1 - a/2, n - 1) s /
  sqrt(n) (s the sample standard deviation). Exact for normally distributed samples.
* `paired_change(values, baseline)`: the change of av against a baseline run *of the same road
  and seed*, d_i = 100 (v_i / b_i - 1) %, then `mean_ci(d)`. Pairing removes the seed's common
  part (a rough realisation is rough for every controller), so the interval is much narrower
  than that of two independent means; the mean of the paired changes is used, not the change
  of the mean av (a ratio of means), so that each seed's change counts alike and the interval
  is the t-interval of the very numbers averaged.
* `paired_difference(a, b)`: the same for any paired quantity, d_i = a_i - b_i.
* `welch_difference(a, b)`, `unpaired_change(values, baseline)`: independent samples (no common
  seeds): Welch's t-interval of mean(a) - mean(b) with the Welch-Satterthwaite degrees of
  freedom; the change in % divides it by the baseline's mean, treated as exact (a first-order
  approximation: the baseline mean's own error is left out of the denominator).

n = 1 gives the value with no interval (`low`, `high` None, `method` says so); Welch needs n >= 2
in both samples. Empty input, None, NaN or inf raise `StatsError` naming the value.
`decide(interval, low, high)` compares an interval with a criterion band: True (inside), False
(entirely outside), None (it straddles a limit, or there is no interval): the findings' rule.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as _st

CONFIDENCE = 0.95
NO_INTERVAL = "n = 1: no interval"
STUDENT_T = "Student t"
PAIRED = "paired t"
PAIRED_CHANGE = "paired t (per-seed change against the baseline of the same seed)"


class StatsError(ValueError):
    """Input that has no statistics: empty, None, NaN or inf values, mismatched pairs."""


@dataclass(frozen=True)
class Interval:
    """A mean with its confidence interval (low/high None when n = 1; sd None for Welch)."""

    mean: float
    low: float | None
    high: float | None
    n: int
    sd: float | None
    method: str
    confidence: float = CONFIDENCE

    @property
    def half_width(self) -> float | None:
        return None if self.low is None else (self.high - self.low) / 2.0

    def as_dict(self) -> dict:
        return {**asdict(self), "half_width": self.half_width}

    def scaled(self, factor: float, method: str | None = None) -> Interval:
        """The interval of factor x (factor > 0)."""
        return Interval(self.mean * factor, _mul(self.low, factor), _mul(self.high, factor),
                        self.n, _mul(self.sd, factor), method or self.method, self.confidence)

    def text(self, fmt: str = ".3f", unit: str = "") -> str:
        """'-24.4 % [-30.1, -18.7] (n = 4)', or '-24.4 % (n = 1, no interval)'."""
        if self.low is None:
            return f"{self.mean:{fmt}}{unit} (n = {self.n}, no interval)"
        return f"{self.mean:{fmt}}{unit} [{self.low:{fmt}}, {self.high:{fmt}}] (n = {self.n})"


def pm(mean: float, half_width: float | None, fmt: str = ".3f") -> str:
    """'0.123 ± 0.004' (mean ± half-width of the interval), the mean alone without one."""
    if half_width is None:
        return f"{mean:{fmt}}"
    return f"{mean:{fmt}} ± {half_width:{fmt.lstrip('+')}}"


def _mul(v, factor):
    return None if v is None else v * factor


def _values(values, what: str) -> np.ndarray:
    vals = list(values)
    if not vals:
        raise StatsError(f"{what}: no values")
    for i, v in enumerate(vals):
        if v is None or isinstance(v, bool):
            raise StatsError(f"{what}: value {i + 1} of {len(vals)} is {v!r}")
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise StatsError(f"{what}: value {i + 1} of {len(vals)} is not a number: "
                             f"{v!r}") from None
        if not math.isfinite(f):
            raise StatsError(f"{what}: value {i + 1} of {len(vals)} is {f}")
    return np.asarray(vals, dtype=float)


def _t(confidence: float, df: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise StatsError(f"confidence must be in (0, 1), got {confidence!r}")
    return float(_st.t.ppf(0.5 + confidence / 2.0, df))


def mean_ci(values, confidence: float = CONFIDENCE, what: str = "values",
            method: str = STUDENT_T) -> Interval:
    """Mean and Student-t interval over independent samples (e.g. one per seed); `method`
    labels what the values are (e.g. per-seed paired changes)."""
    x = _values(values, what)
    n, m = x.size, float(x.mean())
    if n == 1:
        return Interval(m, None, None, 1, None, NO_INTERVAL, confidence)
    sd = float(x.std(ddof=1))
    h = _t(confidence, n - 1) * sd / math.sqrt(n)
    return Interval(m, m - h, m + h, n, sd, method, confidence)


def _pairs(a, b, what: str) -> tuple[np.ndarray, np.ndarray]:
    a, b = list(a), list(b)
    if len(a) != len(b):
        raise StatsError(f"{what}: {len(a)} values against {len(b)} baseline values (pairs "
                         "need the same count)")
    return _values(a, what), _values(b, f"{what} (baseline)")


def paired_difference(a, b, confidence: float = CONFIDENCE, what: str = "difference") -> Interval:
    """Mean of a_i - b_i with its t-interval (pairs: the same seed in both)."""
    x, y = _pairs(a, b, what)
    return mean_ci(x - y, confidence, what, PAIRED)


def paired_change(values, baseline, confidence: float = CONFIDENCE,
                  what: str = "change of av") -> Interval:
    """Mean of the per-pair changes 100 (v_i / b_i - 1) % and its t-interval."""
    v, b = _pairs(values, baseline, what)
    if np.any(b <= 0):
        raise StatsError(f"{what}: baseline value {float(b[b <= 0][0])!r} is not > 0")
    return mean_ci(100.0 * (v / b - 1.0), confidence, what, PAIRED_CHANGE)


def welch_difference(a, b, confidence: float = CONFIDENCE,
                     what: str = "difference") -> Interval:
    """mean(a) - mean(b) of independent samples, Welch's t-interval (n >= 2 each for one)."""
    x, y = _values(a, what), _values(b, f"{what} (second sample)")
    m = float(x.mean() - y.mean())
    if x.size < 2 or y.size < 2:
        return Interval(m, None, None, min(x.size, y.size), None,
                        "n = 1 in a sample: no interval", confidence)
    vx, vy = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = math.sqrt(vx + vy)
    if se == 0.0:
        return Interval(m, m, m, min(x.size, y.size), None, "Welch t", confidence)
    df = (vx + vy) ** 2 / (vx**2 / (x.size - 1) + vy**2 / (y.size - 1))
    h = _t(confidence, df) * se
    return Interval(m, m - h, m + h, min(x.size, y.size), None, "Welch t", confidence)


def unpaired_change(values, baseline, confidence: float = CONFIDENCE,
                    what: str = "change of av") -> Interval:
    """100 (mean(v) - mean(b)) / mean(b) % with Welch's interval, the baseline mean taken as
    exact (first order)."""
    b = _values(baseline, f"{what} (baseline)")
    mb = float(b.mean())
    if mb <= 0:
        raise StatsError(f"{what}: baseline mean {mb!r} is not > 0")
    iv = welch_difference(values, b, confidence, what)
    return iv.scaled(100.0 / mb, iv.method + " / baseline mean")


def decide(iv: Interval, low: float | None = None, high: float | None = None) -> bool | None:
    """Is the quantity within [low, high] (either may be open)? True when the whole interval
    lies inside, False when it lies wholly outside, None when it straddles a limit or there is
    no interval (n = 1)."""
    if iv.low is None:
        return None
    lo, hi = (-math.inf if low is None else low), (math.inf if high is None else high)
    if lo <= iv.low and iv.high <= hi:
        return True
    if iv.high < lo or iv.low > hi:
        return False
    return None


def combine(decisions) -> bool | None:
    """All True: True; any False: False; else None (undecided parts, none failed)."""
    decisions = list(decisions)
    if any(d is False for d in decisions):
        return False
    return True if decisions and all(d is True for d in decisions) else None
