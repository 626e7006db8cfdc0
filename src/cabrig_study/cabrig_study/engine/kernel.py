"""The closed loop of N variants compiled (numba): per step the mount velocities of each
variant's state (the sensor matrix's mount columns, the plant's sums without their zero terms,
so the same numbers as its published state), the law's command (cab_controller.laws in array
form, `pack`) and cab_plant.kernel.step. The readings comfort_eval evaluates
(cab_plant.kernel.reading) are computed at every instant as the loop passes it.
"""

import math

import numpy as np
from numba import njit

from cab_controller.laws import LqrLaw, ModalSkyhookLaw, PassiveLaw, SkyhookLaw
from cab_plant import kernel
from cab_plant.linear import NX

PASSIVE, LINEAR, LQR = 0, 1, 2


def pack(laws: list) -> tuple:
    """The laws of N variants of one family as arrays: (kind, Gv (N, 4, 4), Gp (N, 4, 4),
    integrator a (N, 2, 2), b (N, 2), c (N, 2), d (N,), v0 (N,), semi, curves (4, 2, M)).
    Forces F = Gv u + Gp y (y the pseudo-integrator's positions, LQR), or the passive curve of
    v_rel; semi-active: gated (F v_rel <= 0) and shaped by 1 - exp(-|v_rel| / v0)."""
    n = len(laws)
    first = laws[0]
    gv, gp = np.zeros((n, 4, 4)), np.zeros((n, 4, 4))
    ia, ib, ic, idd = np.zeros((n, 2, 2)), np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
    v0 = np.array([law.gains.get("v0", 0.0) for law in laws])
    kind = {PassiveLaw: PASSIVE, SkyhookLaw: LINEAR, ModalSkyhookLaw: LINEAR, LqrLaw: LQR}
    kind = kind[type(first)]
    curves = np.zeros((4, 2, 1))
    for i, law in enumerate(laws):
        if isinstance(law, SkyhookLaw):
            gv[i] = -law.gains["c_sky"] * np.eye(4)
        elif isinstance(law, ModalSkyhookLaw):
            gv[i] = law._gain
        elif isinstance(law, LqrLaw):
            gv[i], gp[i] = law._gv, law._gp
            it = law.integrator
            ia[i], ib[i], ic[i], idd[i] = it._a, it._b, it._c, it._d
    if kind == PASSIVE:
        (vf, ff), (vr, fr) = first.curves
        m = max(vf.size, vr.size)
        curves = np.zeros((4, 2, m))
        for c, (v, f) in enumerate(((vf, ff), (vf, ff), (vr, fr), (vr, fr))):
            curves[c, 0] = np.concatenate([v, v[-1] + 1.0 + np.arange(m - v.size)])
            curves[c, 1] = np.concatenate([f, np.full(m - f.size, f[-1])])
    return kind, gv, gp, ia, ib, ic, idd, v0, bool(first.semi_active), curves


@njit(cache=True)
def _command(kind, i, u, lo, gv, gp, ia, ib, ic, idd, v0, semi, curves, xi, y, out):
    """The law of variant i for upper velocities u (4,), lower lo (4,) into out (4,)."""
    if kind == PASSIVE:
        for c in range(4):
            out[c] = np.interp(u[c] - lo[c], curves[c, 0], curves[c, 1])
        return
    if kind == LQR:   # eq 4.3, Tustin: y = c x + d u; x = a x + b u
        for c in range(4):
            y[c] = ic[i, 0] * xi[i, 0, c] + ic[i, 1] * xi[i, 1, c] + idd[i] * u[c]
        for c in range(4):
            x0, x1 = xi[i, 0, c], xi[i, 1, c]
            xi[i, 0, c] = ia[i, 0, 0] * x0 + ia[i, 0, 1] * x1 + ib[i, 0] * u[c]
            xi[i, 1, c] = ia[i, 1, 0] * x0 + ia[i, 1, 1] * x1 + ib[i, 1] * u[c]
    for c in range(4):
        f = 0.0
        if kind == LQR:
            for j in range(4):
                f += gp[i, c, j] * y[j]
            g = 0.0
            for j in range(4):
                g += gv[i, c, j] * u[j]
            f += g
        else:
            for j in range(4):
                f += gv[i, c, j] * u[j]
        if semi:
            v_rel = u[c] - lo[c]
            if f * v_rel > 0.0:
                f = 0.0
            elif v0[i] != 0.0:
                f *= -math.expm1(-abs(v_rel) / v0[i])
        out[c] = f


@njit(cache=True, nogil=True)
def closed_loop(z, TT, Srel, kinds, P, S, TX, TF, TN, stop, roads, Ym, kind, gv, gp, ia, ib,
                ic, idd, v0, semi, curves, substeps, stop_substeps, dt, read, C, A, Q, X, SS):
    """Steps 0 ... K of N variants (roads (K + 1, N, 9); the model's arrays as
    Core.kernel_arrays gives them, Ym its mount_velocity_columns); the readings of every
    instant k of variant i into row i (K + 1) + k of C, A, Q (cab_plant.kernel.reading; `read`
    = Core.reading_arrays), computed while the state is at hand. X (N, K + 1, NX) and SS
    (N, K + 1, 4, 3) get the state and hardware state of every instant unless they are empty.
    Without the GIL (threads may run other groups meanwhile)."""
    n = z.shape[0]
    steps = roads.shape[0] - 1
    v = np.empty(8)
    y = np.empty(4)
    xi = np.zeros((n, 2, 4))
    cmd = np.empty((n, 4))
    r_srel, r_y, r_kinds, r_p, r_tx, r_tf, r_tn, r_stop, g = read
    buffers = kernel.read_buffers(r_y[0].size - 1, r_y[6].size)
    no_road = np.zeros((n, roads.shape[2]))   # the readings at t = 0 see no step's road yet
    exact = np.zeros(n, np.bool_)
    record = X.shape[0] > 0
    for k in range(steps + 1):
        road = roads[k] if k else no_road
        for i in range(n):
            if record:
                X[i, k] = z[i, :NX]
                SS[i, k] = S[i]
            kernel.reading(i, i if r_p.shape[0] > 1 else 0, i, i * (steps + 1) + k, z, road,
                           S, exact, r_srel, r_y, r_kinds, r_p, r_tx, r_tf, r_tn, r_stop, g,
                           C, A, Q, buffers)
            kernel._sparse_matvec(z[i], Ym[0], Ym[1], Ym[2], 0, v)
            _command(kind, i, v[:4], v[4:], gv, gp, ia, ib, ic, idd, v0, semi, curves, xi,
                     y, cmd[i])
        if k < steps:
            kernel.step(z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmd, roads[k],
                        roads[k + 1], False, substeps, stop_substeps, dt)
