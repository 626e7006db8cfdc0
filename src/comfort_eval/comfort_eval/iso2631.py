"""ISO 2631-1:1997 frequency weightings Wk (vertical) and Wd (horizontal), no rclpy.

The weightings are the standard's analog transfer functions (Annex A), a product of

* band limiting: high-pass  H_h = s^2 / (s^2 + sqrt(2) w1 s + w1^2)   (f1 = 0.4 Hz),
                 low-pass   H_l = w2^2 / (s^2 + sqrt(2) w2 s + w2^2)  (f2 = 100 Hz);
* acceleration-velocity transition
                 H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2);
* upward step (Wk only)
                 H_s = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2,

with the parameters of ISO 2631-1 Table A.2 (`WK`, `WD`). Two realisations:

* `weight()` (offline): the exact analog response multiplied onto the FFT grid of the
  zero-padded record, i.e. the linear (not circular) response of the analog filter started from
  rest. No bilinear warping: exact at every frequency below the Nyquist frequency.
* `StreamingWeighting` (live): a causal FIR whose frequency response is the analog response
  sampled on an 8192-point grid, delayed by `delay` samples (160 ms at 400 Hz) to hold the small
  non-causal part that band-limiting to the Nyquist frequency creates; run block-wise by
  overlap-add. Its output equals `weight()` delayed by `delay` samples to within 1% of the
  signal's r.m.s., sample by sample (the part of the band-limited response beyond the delay).

The thesis (Ekberg & Hansson 2015, eqs 2.1-2.19) gives the same filter forms and parameters,
except that its upward step (eq 2.19) lacks the factor (w5/w6)^2: as printed, its Wk would be
twice the standard's below ~2 Hz (0.96 instead of 0.48 at 1 Hz). This module follows ISO.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.fft import irfft, next_fast_len, rfft, rfftfreq

SQRT2 = np.sqrt(2.0)


@dataclass(frozen=True)
class WeightingParams:
    """Corner frequencies f (Hz) and quality factors Q of ISO 2631-1 Table A.2."""

    name: str
    f1: float  # band-limiting high-pass corner, Hz (Q1 = 1/sqrt(2))
    f2: float  # band-limiting low-pass corner, Hz (Q2 = 1/sqrt(2))
    f3: float  # a-v transition zero, Hz
    f4: float  # a-v transition pole pair, Hz
    q4: float
    f5: float | None = None  # upward step zero pair, Hz (None: no step)
    q5: float | None = None
    f6: float | None = None  # upward step pole pair, Hz
    q6: float | None = None


WK = WeightingParams("Wk", f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63,
                     f5=2.37, q5=0.91, f6=3.35, q6=0.91)
WD = WeightingParams("Wd", f1=0.4, f2=100.0, f3=2.0, f4=2.0, q4=0.63)
WEIGHTINGS = {"k": WK, "d": WD}
AXIS_WEIGHTING = {"x": "d", "y": "d", "z": "k"}  # seated comfort, ISO 2631-1 8.2
K_COMFORT = {"x": 1.0, "y": 1.0, "z": 1.0}  # multiplying factors k for comfort, 8.2.3

# ISO 2631-1 Annex C: overlapping bands (lower, upper, label). `comfort_label` splits each
# overlap at its geometric middle (see its docstring).
COMFORT_BANDS = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, np.inf, "extremely uncomfortable"),
)


def _params(kind) -> WeightingParams:
    if isinstance(kind, WeightingParams):
        return kind
    try:
        return WEIGHTINGS[kind]
    except KeyError:
        raise ValueError(f"unknown weighting {kind!r}; valid: {', '.join(WEIGHTINGS)}") from None


def sections(kind) -> list[tuple[np.ndarray, np.ndarray]]:
    """The analog sections (b, a) in descending powers of s whose product is the weighting."""
    p = _params(kind)
    w = [2 * np.pi * f if f else None for f in (p.f1, p.f2, p.f3, p.f4, p.f5, p.f6)]
    w1, w2, w3, w4, w5, w6 = w
    out = [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, SQRT2 * w1, w1**2])),
        (np.array([w2**2]), np.array([1.0, SQRT2 * w2, w2**2])),
        (np.array([w4**2 / w3, w4**2]), np.array([1.0, w4 / p.q4, w4**2])),
    ]
    if w5 is not None:
        # (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2
        out.append((np.array([1.0, w5 / p.q5, w5**2]), np.array([1.0, w6 / p.q6, w6**2])))
    return out


def response(f, kind) -> np.ndarray:
    """Complex frequency response W(j 2 pi f) of weighting `kind` ('k', 'd') at f (Hz)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for b, a in sections(kind):
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return h


def _tail_samples(fs: float) -> int:
    # The slowest pole (the 0.4 Hz high-pass, time constant 0.56 s) decays by 1e-15 in 20 s.
    return int(20 * fs)


def weight(x, fs: float, kind) -> np.ndarray:
    """Frequency-weighted signal of x (sampled at fs Hz), the analog filter started from rest.

    The record mean is removed first (the weighting blocks DC anyway; removing it keeps the
    gravity offset of an accelerometer from ringing in at the start).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n == 0:
        return x.copy()
    nfft = next_fast_len(n + _tail_samples(fs), real=True)
    spec = rfft(x - x.mean(), nfft)
    spec *= _grid_response(nfft, float(fs), kind)
    return irfft(spec, nfft)[:n]


@lru_cache(maxsize=16)
def _grid_response(nfft: int, fs: float, kind) -> np.ndarray:
    """response() on the rfft grid of nfft points (the same for every run of a length: many
    runs of a study or a sweep evaluate it once)."""
    h = response(rfftfreq(nfft, 1.0 / fs), kind)
    h.setflags(write=False)
    return h


def fir(kind, fs: float, taps: int = 8192, delay: int = 64) -> np.ndarray:
    """Causal FIR (length `taps`) of the weighting, delayed by `delay` samples."""
    f = rfftfreq(taps, 1.0 / fs)
    h = response(f, kind) * np.exp(-2j * np.pi * f * delay / fs)
    h[0] = 0.0
    return irfft(h, taps)


class StreamingWeighting:
    """Causal weighting of a sample stream by overlap-add of the `fir()` response.

    `push(x)` takes any number of new samples and returns as many weighted samples (delayed by
    `delay` samples). The first sample is taken as the offset to remove (a causal stand-in for
    the record mean that `weight()` removes).
    """

    def __init__(self, kind, fs: float, taps: int = 8192, delay: int = 64):
        self.h = fir(kind, fs, taps, delay)
        self.delay = delay
        self._tail = np.zeros(taps - 1)
        self._offset = None
        self._spectra = {}  # FFT length -> FFT of h

    def push(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        if self._offset is None:
            self._offset = x[0]
        n = x.size
        nfft = next_fast_len(n + self.h.size - 1, real=True)
        if nfft not in self._spectra:
            self._spectra = {nfft: rfft(self.h, nfft)}
        y = irfft(rfft(x - self._offset, nfft) * self._spectra[nfft], nfft)[: n + self.h.size - 1]
        y[: self._tail.size] += self._tail
        self._tail = y[n:].copy()
        return y[:n]


def combined(aw: dict, k: dict = K_COMFORT) -> float:
    """Vibration total value a_v = sqrt(sum (k_i a_wi)^2) (ISO 2631-1 eq 9, thesis eq 2.20)."""
    return float(np.sqrt(sum((k[a] * aw[a]) ** 2 for a in ("x", "y", "z"))))


def comfort_label(av: float) -> str:
    """ISO 2631-1 Annex C reaction to the vibration total value `av` (m/s^2).

    The standard's bands overlap (0.5-0.63, 0.8-1.0, 1.25-1.6, 2.0-2.5 m/s^2 belong to two
    bands each). A value in an overlap takes the lower band up to the overlap's geometric
    middle (e.g. sqrt(0.5 * 0.63) = 0.561) and the upper band above it; outside the overlaps
    the standard's bands apply as printed (below 0.315: "not uncomfortable").
    """
    if not np.isfinite(av) or av < 0:
        raise ValueError(f"a comfort value must be a finite number >= 0, got {av!r}")
    label = COMFORT_BANDS[0][2]
    for (_, upper, _), (lower, _, name) in zip(COMFORT_BANDS, COMFORT_BANDS[1:], strict=False):
        boundary = np.sqrt(lower * upper) if lower < upper else lower
        if av >= boundary:
            label = name
    return label
