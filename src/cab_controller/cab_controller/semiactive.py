"""Semi-active force gating (thesis eqs 2.76, 2.77, 2.78, 2.79) and the no-jerk shape function
(2.80, 2.81).

A semi-active damper can only dissipate: its force on the cab opposes the relative velocity
v_rel = v_upper - v_lower (+ extension), F * v_rel <= 0. The skyhook force -c_sky v_upper
meets this exactly when v_upper * v_rel >= 0, the "high state" of eq 2.76; otherwise the command
is 0 ("low state"). For the modal laws (eq 2.79) the desired corner force is not proportional to
that corner's own velocity, so the condition is taken in its general form, F_des * v_rel <= 0
(for the individual skyhook the two are identical). The damper coefficient that realises the
force is c_sa = -F / v_rel >= 0 (eq 2.78, with the sign of a damper); the hardware does that.
"""

import numpy as np


def no_jerk(v_rel, v0: float) -> np.ndarray:
    """Shape factor f = 1 - exp(-|v_rel| / v0) of eq 2.80 (v_rel, v0 in m/s).

    f -> 0 as v_rel -> 0 and f -> 1 for |v_rel| >> v0. v0 = 0 gives f = 1 (no shaping), the
    limit in the thesis; v0 = inf gives f = 0.
    """
    v_rel = np.asarray(v_rel, dtype=float)
    if v0 == 0.0:
        return np.ones_like(v_rel)
    return -np.expm1(-np.abs(v_rel) / v0)


def gate(f_desired, v_rel) -> np.ndarray:
    """The desired forces a damper can produce (F * v_rel <= 0, eq 2.76/2.79), 0 elsewhere."""
    f_desired = np.asarray(f_desired, dtype=float)
    return np.where(f_desired * np.asarray(v_rel, dtype=float) <= 0.0, f_desired, 0.0)


def semi_active(f_desired, v_rel, v0: float) -> np.ndarray:
    """Gated and jerk-mitigated semi-active force F_sa f(v_rel) (eqs 2.79, 2.81), N."""
    return gate(f_desired, v_rel) * no_jerk(v_rel, v0)
