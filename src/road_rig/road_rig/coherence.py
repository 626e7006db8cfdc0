"""Coherency of the left and right wheel tracks of a road, rho(n) = G_LR(n) / Gd(n).

`isotropic` is the model of an isotropic road surface (Dodds & Robson 1973; Kamash & Robson
1978): for a 2-D spectrum proportional to |kappa|^-(w+1) with waviness w = 2, two parallel
tracks B apart have the real cross-PSD rho(n) Gd(n) with

    rho(n) = (2 pi n B) K1(2 pi n B),

K1 the modified Bessel function of the second kind of order 1; rho(0) = 1, and rho falls to
0.05 at n B ~ 0.5. The squared coherence is gamma^2 = rho^2. `independent` (rho = 0) and
`identical` (rho = 1) are the limiting cases, useful for tests and pure-heave inputs.
"""

import numpy as np


def isotropic(n, track_width: float) -> np.ndarray:
    """rho(n) of the isotropic w = 2 road for tracks `track_width` m apart; n in cycles/m."""
    from scipy.special import k1  # here: scipy's import only where a road is generated

    u = 2.0 * np.pi * np.abs(np.asarray(n, dtype=float)) * track_width
    out = np.ones_like(u)
    pos = u > 0
    out[pos] = u[pos] * k1(u[pos])
    return out


def independent(n, track_width: float) -> np.ndarray:
    """rho = 0: uncorrelated tracks."""
    return np.zeros_like(np.asarray(n, dtype=float))


def identical(n, track_width: float) -> np.ndarray:
    """rho = 1: both tracks the same."""
    return np.ones_like(np.asarray(n, dtype=float))


MODELS = {"isotropic": isotropic, "independent": independent, "identical": identical}
