"""Compiled kernels of the truck model (numba): hardware laws, end stops, the step of every
variant, the open-loop run and the sensor outputs.

The model's per-step work is a few small matrix-vector products and a handful of formulas per
corner; as NumPy calls each costs about a microsecond of call overhead, compiled it is a few
microseconds in all. The kernels are compiled on first use and cached next to this file (or in
NUMBA_CACHE_DIR). Arrays (N variants, 4 corners fl fr rl rr):
  kinds (4,) hardware code per corner (index into hardware.KINDS)
  P     (N, 4, NPAR) hardware parameters per corner (columns C_LIN ... C_NOM)
  S     (N, 4, 3) hardware state per corner: valve damping c, actuator force, last command
  TX/TF (N, 4, L) passive curve per corner (v, f; extended by damper_curve), TN (N, 4) lengths
  stop  (N, 4) end stops per variant: clearance, k_stop, progression, c_stop
  z     (N, NZ) [x (NX = 33), road at the substep's start (9), at its end (9), corner forces (4)]
  TT    (NT, 2, NZ, NX) step matrices (normal, near a stop), Srel (NS, NX, 8) [stroke, rel_v],
  Y     (NY, 36, NOUT_Y) sensor outputs of [x, road, force beyond the linear part]; NT, NS, NY
        are 1 (shared by all variants) or N.
"""

import math

import numpy as np
from numba import njit, prange

from cab_plant.linear import NU_F, NU_ROAD, NX
from cab_plant.params import IMU_NAMES

PASSIVE, PASSIVE_LINEAR, SEMI_ACTIVE, SEMI_ACTIVE_IDEAL, ACTIVE, ACTIVE_IDEAL = range(6)
# hardware parameter columns; C_NOM = damping handled in the linear model, F_FRIC / V_FRIC the
# seal friction and its regularisation velocity
(C_LIN, C_MIN, C_MAX, TAU_VALVE, C_FS, C_FS_IDEAL, F_MAX, TAU_ACT, C_PAR, C_NOM, F_FRIC,
 V_FRIC) = range(12)
NPAR = 12
ST_C, ST_F_ACT, ST_F_CMD = range(3)
NZ = NX + 2 * NU_ROAD + NU_F
N_IMU = len(IMU_NAMES)
# sensor output columns: upper_z, upper_v, lower_z, lower_v (4 each: the sensor matrix's first
# N_MOUNT outputs), stroke, rel_v, damper force, end-stop force (4 each), then per IMU specific
# force (3), angular velocity (3), quaternion x y z w (4)
N_MOUNT = 16
OUT_STROKE, OUT_REL_V, OUT_DAMPER, OUT_STOP = 16, 20, 24, 28
OUT_IMU = 32
NOUT = OUT_IMU + 10 * N_IMU
# variants (or output rows) per work item, each with its own work buffers; *_parallel kernels
# share the items among the cores (worth it from a few blocks on)
BLOCK = 32


@njit(cache=True)
def curve(v, tx, tf, n):
    """The passive curve (v, f tables of n points, v increasing) at v: piecewise linear, the
    end values beyond the table (np.interp's arithmetic)."""
    if v <= tx[0]:
        return tf[0]
    if v >= tx[n - 1]:
        return tf[n - 1]
    lo, hi = 0, n - 1          # tx[lo] <= v < tx[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tx[mid] <= v:
            lo = mid
        else:
            hi = mid
    if tx[lo] == v:
        return tf[lo]
    return (tf[lo + 1] - tf[lo]) / (tx[lo + 1] - tx[lo]) * (v - tx[lo]) + tf[lo]


@njit(cache=True)
def friction(P, i, c, v):
    """Seal friction of corner c (variant i): -F_FRIC tanh(v / V_FRIC), N (0 for ideal kinds)."""
    return -P[i, c, F_FRIC] * math.tanh(v / P[i, c, V_FRIC])


@njit(cache=True)
def _lag(tau, h):
    """Exact first-order lag over h: x(h) = target + (x0 - target) e, mean over h =
    target + (x0 - target) mean."""
    e = math.exp(-h / tau)
    return e, (tau / h) * (1.0 - e)


@njit(cache=True)
def hold(kind, P, S, TX, TF, TN, i, c, cmd, v, failsafe, h):
    """Corner c of variant i: advance its hardware state S[i, c] by h under the command; return
    the force beyond -C_NOM v_rel to hold over the step (the mean of a lagged force over the
    step). (Arrays and indices rather than views: a view costs reference counting.)"""
    S[i, c, ST_F_CMD] = cmd
    if kind == PASSIVE:
        return curve(v, TX[i, c], TF[i, c], TN[i, c]) + P[i, c, C_LIN] * v + friction(P, i, c, v)
    if kind == PASSIVE_LINEAR:
        return 0.0
    if kind == ACTIVE_IDEAL:
        return curve(v, TX[i, c], TF[i, c], TN[i, c]) if failsafe else cmd
    if kind == SEMI_ACTIVE_IDEAL:
        if failsafe:
            return -P[i, c, C_FS_IDEAL] * v
        return cmd if cmd * v < 0.0 else 0.0
    if kind == SEMI_ACTIVE:
        if failsafe:
            target = P[i, c, C_FS]
        else:
            # c = -F/v where F v < 0, else 0 (then c_min): -F v / v^2 without dividing by 0
            c_req = max(-cmd * v, 0.0) / max(v * v, 1e-30)
            target = min(max(c_req, P[i, c, C_MIN]), P[i, c, C_MAX])
        e, mean = _lag(P[i, c, TAU_VALVE], h)
        dc = S[i, c, ST_C] - target
        S[i, c, ST_C] = target + dc * e
        return -(target + dc * mean - P[i, c, C_NOM]) * v + friction(P, i, c, v)
    target = curve(v, TX[i, c], TF[i, c], TN[i, c]) if failsafe else cmd
    target = min(max(target, -P[i, c, F_MAX]), P[i, c, F_MAX])
    e, mean = _lag(P[i, c, TAU_ACT], h)
    df = S[i, c, ST_F_ACT] - target
    S[i, c, ST_F_ACT] = target + df * e
    return target + df * mean + friction(P, i, c, v)


@njit(cache=True)
def applied(kind, P, TX, TF, TN, i, S, r, c, failsafe, v):
    """Corner c: the force its hardware (parameters of variant i) produces at relative velocity
    v in the state S[r, c]."""
    if kind == PASSIVE:
        return curve(v, TX[i, c], TF[i, c], TN[i, c]) + friction(P, i, c, v)
    if kind == PASSIVE_LINEAR:
        return -P[i, c, C_LIN] * v
    if kind == SEMI_ACTIVE_IDEAL:
        if failsafe:
            return -P[i, c, C_FS_IDEAL] * v
        return S[r, c, ST_F_CMD] if S[r, c, ST_F_CMD] * v < 0.0 else 0.0
    if kind == ACTIVE_IDEAL:
        return curve(v, TX[i, c], TF[i, c], TN[i, c]) if failsafe else S[r, c, ST_F_CMD]
    if kind == SEMI_ACTIVE:
        return -S[r, c, ST_C] * v + friction(P, i, c, v)
    return S[r, c, ST_F_ACT] - P[i, c, C_PAR] * v + friction(P, i, c, v)


@njit(cache=True)
def stop_force(s, v, stop):
    """End-stop force (+ = bump stop pushing the cab up, - = rebound stop pulling it down):
    progressive spring k d (1 + d / progression) beyond the clearance plus damping while in
    contact, never pulling (bump) or pushing (rebound). stop = clearance, k, progression, c."""
    d = -s - stop[0]
    if d > 0.0:
        return max(stop[1] * d * (1.0 + d / stop[2]) - stop[3] * v, 0.0)
    d = s - stop[0]
    if d > 0.0:
        return -max(stop[1] * d * (1.0 + d / stop[2]) + stop[3] * v, 0.0)
    return 0.0


@njit(cache=True)
def _matvec(v, M, out):
    """out = v @ M (row-wise accumulation: contiguous rows, vectorised)."""
    out[:] = 0.0
    for r in range(M.shape[0]):
        vr = v[r]
        row = M[r]
        for c in range(out.size):
            out[c] += vr * row[c]


@njit(cache=True, inline="always")  # inlined: ~10 % faster (fewer view reference counts)
def _step_variant(i, z, T2, srel, kinds, P, S, TX, TF, TN, stop, cmd, r0, r1, failsafe,
                  substeps, stop_substeps, dt, sv, x1):
    """Variant i from t to t + dt (z = its row, T2 its two step matrices; road linearly
    interpolated between r0 and r1): substeps substeps, or stop_substeps with the end stops
    when a stop can be reached within the step (|stroke| + 2 dt |rel_v| >= clearance at a
    corner). sv (8,), x1 (NX,): work buffers. Returns whether it was near a stop."""
    _matvec(z, srel, sv)
    near = False
    for c in range(4):
        near = near or abs(sv[c]) + 2.0 * dt * abs(sv[4 + c]) >= stop[i, 0]
    n = stop_substeps if near else substeps
    T = T2[1] if near else T2[0]
    h = dt / n
    for j in range(n):
        if j:
            _matvec(z, srel, sv)
        for q in range(NU_ROAD):
            z[NX + q] = r0[q] + (r1[q] - r0[q]) * (j / n) if j else r0[q]
            z[NX + NU_ROAD + q] = r0[q] + (r1[q] - r0[q]) * ((j + 1) / n) if j + 1 < n else r1[q]
        for c in range(4):
            s, v = sv[c], sv[4 + c]
            f = hold(kinds[c], P, S, TX, TF, TN, i, c, cmd[c], v, failsafe, h)
            if near:
                f += stop_force(s, v, stop[i])
            z[NX + 2 * NU_ROAD + c] = f
        _matvec(z, T, x1)
        z[:NX] = x1
    return near


@njit(cache=True)
def _step_block(b, z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmd, r0, r1, failsafe, substeps,
                stop_substeps, dt):
    """Variants b * BLOCK ... of step(); returns how many were near a stop."""
    sv, x1 = np.empty(8), np.empty(NX)
    near = 0
    for i in range(b * BLOCK, min(z.shape[0], (b + 1) * BLOCK)):
        near += _step_variant(i, z[i], TT[i if TT.shape[0] > 1 else 0],
                              Srel[i if Srel.shape[0] > 1 else 0], kinds, P, S, TX, TF, TN,
                              stop, cmd[i], r0[i], r1[i], failsafe, substeps, stop_substeps, dt,
                              sv, x1)
    return near


@njit(cache=True)
def step(z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmd, r0, r1, failsafe, substeps,
         stop_substeps, dt):
    """Every variant from t to t + dt (cmd, r0, r1 (N, ...)); returns how many were near a
    stop (stepped with stop_substeps)."""
    near = 0
    for b in range((z.shape[0] + BLOCK - 1) // BLOCK):
        near += _step_block(b, z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmd, r0, r1,
                            failsafe, substeps, stop_substeps, dt)
    return near


@njit(cache=True, parallel=True)
def step_parallel(z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmd, r0, r1, failsafe, substeps,
                  stop_substeps, dt):
    """step() with the blocks of variants shared among the cores."""
    near = 0
    for b in prange((z.shape[0] + BLOCK - 1) // BLOCK):
        near += _step_block(b, z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmd, r0, r1,
                            failsafe, substeps, stop_substeps, dt)
    return near


@njit(cache=True)
def run(z, TT, Srel, kinds, P, S, TX, TF, TN, stop, cmds, roads, failsafe, substeps,
        stop_substeps, dt, X, SS):
    """Variant 0 for K steps (cmds (K, 4), roads (K + 1, 9), failsafe (K,)), recording the
    state X (K + 1, NX) and hardware state SS (K + 1, 4, 3) at every instant, the first now.
    Returns the number of steps near a stop."""
    X[0] = z[0, :NX]
    SS[0] = S[0]
    sv, x1 = np.empty(8), np.empty(NX)
    near = 0
    for k in range(cmds.shape[0]):
        near += _step_variant(0, z[0], TT[0], Srel[0], kinds, P, S, TX, TF, TN, stop, cmds[k],
                              roads[k], roads[k + 1], failsafe[k], substeps, stop_substeps, dt,
                              sv, x1)
        X[k + 1] = z[0, :NX]
        SS[k + 1] = S[0]
    return near


@njit(cache=True, inline="always")
def _force(a0, a1, a2, cp, sp, ct, s_t, g):
    """Specific force in the sensor frame R^T (a + g e_z), R = Ry(th) Rx(phi); a = a0 a1 a2
    (heading frame), cp, sp = cos, sin phi, ct, s_t = cos, sin th."""
    vz = a2 + g
    return (ct * a0 - s_t * vz, cp * a1 + sp * s_t * a0 + sp * ct * vz,
            -sp * a1 + cp * s_t * a0 + cp * ct * vz)


@njit(cache=True, inline="always")
def _orientation(cr, sr, ch, sh, cy, sy):
    """The quaternion x y z w of Rz(psi) Ry(th) Rx(phi) from the cosines and sines of phi/2
    (cr, sr), th/2 (ch, sh), psi/2 (cy, sy)."""
    return (sr * ch * cy - cr * sh * sy, cr * sh * cy + sr * ch * sy,
            cr * ch * sy - sr * sh * cy, cr * ch * cy + sr * sh * sy)


@njit(cache=True)
def imu_reading(a, ang, g, out):
    """Specific force in the sensor frame (_force) into out[0:3] and the orientation quaternion
    x y z w (_orientation) into out[3:7]; a = ax, ay, az (heading frame), ang = phi, th, phi/2,
    th/2, psi/2 (rad)."""
    out[0], out[1], out[2] = _force(a[0], a[1], a[2], math.cos(ang[0]), math.sin(ang[0]),
                                    math.cos(ang[1]), math.sin(ang[1]), g)
    out[3], out[4], out[5], out[6] = _orientation(
        math.cos(ang[2]), math.sin(ang[2]), math.cos(ang[3]), math.sin(ang[3]),
        math.cos(ang[4]), math.sin(ang[4]))


@njit(cache=True)
def imu_readings(a, ang, g, out):
    """imu_reading for each row of a (M, 3), ang (M, 5) into out (M, 7)."""
    for r in range(a.shape[0]):
        imu_reading(a[r], ang[r], g, out[r])


@njit(cache=True, inline="always")
def _corners(r, i, X, U, S, FS, sv, kinds, P, TX, TF, TN, stop, w, o, col):
    """Row r (parameters of variant i; sv its [stroke, rel_v]): w = [x, road, force beyond
    the linear part] for the sensor matrix, and stroke, rel_v, damper force, end-stop force
    (4 each) into o[col:]."""
    for q in range(NX):   # element by element: a slice assignment costs more than the row
        w[q] = X[r, q]
    for q in range(NU_ROAD):
        w[NX + q] = U[r, q]
    for c in range(4):
        s, v = sv[c], sv[4 + c]
        d = applied(kinds[c], P, TX, TF, TN, i, S, r, c, FS[r], v)
        f_stop = stop_force(s, v, stop[i])
        w[NX + NU_ROAD + c] = d + f_stop + P[i, c, C_NOM] * v
        o[col + c] = s
        o[col + 4 + c] = v
        o[col + 8 + c] = d
        o[col + 12 + c] = f_stop


@njit(cache=True, inline="always")
def _sparse_matvec(v, ptr, idx, val, m, out):
    """out = v @ M from M's non-zero entries by columns (column c: rows idx[ptr[c]:ptr[c + 1]],
    increasing, values val[m, ptr[c]:ptr[c + 1]]): _matvec's sums in _matvec's order, without
    the zero terms (which change no finite sum, nor its sign of zero). For a sparse M with
    few columns (Srel: 64 of 264 entries)."""
    for c in range(out.size):
        acc = 0.0
        for j in range(ptr[c], ptr[c + 1]):
            acc += v[idx[j]] * val[m, j]
        out[c] = acc


@njit(cache=True, inline="always")
def _imu(y, first, angles, k, g, a, ang, f):
    """IMU k's reading (imu_reading into f) from y's IMU rows (core.IMU_ROWS, each over the
    IMUs) from column `first`, its five angle rows from row `angles` on."""
    for m in range(3):
        a[m] = y[first + m * N_IMU + k]
    for m in range(5):
        ang[m] = y[first + (angles + m) * N_IMU + k]
    imu_reading(a, ang, g, f)


@njit(cache=True)
def _buffers(ny):
    """Work buffers of an outputs or readings block: w = [x, road, forces], [stroke, rel_v],
    the sensor matrix's ny outputs, an IMU's acceleration, angles and reading."""
    return (np.empty(NX + NU_ROAD + NU_F), np.empty(8), np.empty(ny), np.empty(3), np.empty(5),
            np.empty(7))


@njit(cache=True)
def _outputs_block(b, X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, out):
    """Rows b * BLOCK ... of outputs()."""
    w, sv, y, a, ang, f = _buffers(Y.shape[2])
    for r in range(b * BLOCK, min(X.shape[0], (b + 1) * BLOCK)):
        o = out[r]
        i = r if P.shape[0] > 1 else 0
        _matvec(X[r], Srel[r if Srel.shape[0] > 1 else 0], sv)
        _corners(r, i, X, U, S, FS, sv, kinds, P, TX, TF, TN, stop, w, o, OUT_STROKE)
        _matvec(w, Y[r if Y.shape[0] > 1 else 0], y)
        o[:N_MOUNT] = y[:N_MOUNT]
        for k in range(N_IMU):
            col = OUT_IMU + 10 * k
            for m in range(3):
                o[col + 3 + m] = y[N_MOUNT + (3 + m) * N_IMU + k]
            _imu(y, N_MOUNT, 6, k, g, a, ang, f)
            o[col:col + 3] = f[:3]
            o[col + 6:col + 10] = f[3:]


@njit(cache=True)
def outputs(X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, out):
    """Sensor values of each row (a variant, or an instant of one variant): X (R, NX) states,
    U (R, 9) road, S (R, 4, 3) hardware states, FS (R,) fail-safe flags -> out (R, NOUT).
    Parameter rows are per row when there are R of them, else the first."""
    for b in range((X.shape[0] + BLOCK - 1) // BLOCK):
        _outputs_block(b, X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, out)


@njit(cache=True, parallel=True)
def outputs_parallel(X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, out):
    """outputs() with the blocks of rows shared among the cores."""
    for b in prange((X.shape[0] + BLOCK - 1) // BLOCK):
        _outputs_block(b, X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, out)


# readings(): what the plant publishes on /cab/damper/applied and /cab/end_stops (stroke, rel_v,
# damper force, end-stop force) and, of chosen IMUs, their linear_acceleration (specific force)
# and orientation, each field an array of its own (structure of arrays). Of the sensor matrix
# only the columns read_columns(): per IMU of its specific force ax ay az phi th, per IMU of its
# orientation phi/2 th/2 psi/2; each distinct column once (the cab's IMUs share their angles),
# by its non-zero entries.
READ_ACC_ROWS, READ_QUAT_ROWS = (0, 1, 2, 6, 7), (8, 9, 10)


def read_columns(acc, quat) -> np.ndarray:
    """Columns of the sensor outputs (NOUT_Y) that readings() uses for the specific force of the
    IMUs `acc` and the orientation of the IMUs `quat` (IMU indices)."""
    return np.array([N_MOUNT + m * N_IMU + k for k in acc for m in READ_ACC_ROWS]
                    + [N_MOUNT + m * N_IMU + k for k in quat for m in READ_QUAT_ROWS],
                    dtype=np.int64)


@njit(cache=True)
def read_buffers(ny, nt):
    """Work buffers of reading(): w = [x, road, forces], [stroke, rel_v], the ny distinct
    outputs, cosines and sines of the nt angles, the corners' 16 values."""
    return (np.empty(NX + NU_ROAD + NU_F), np.empty(8), np.empty(ny), np.empty(nt),
            np.empty(nt), np.empty(16))


@njit(cache=True, inline="always")
def reading(r, i, v, o, X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, C, A, Q, buffers):
    """Readings row o (C (4, R, 4) stroke, rel_v, damper force, end-stop force; A (NA, R, 3)
    specific forces, Q (NQ, R, 4) orientations) of the instant in row r of X, U, S, FS (as for
    outputs()), parameters of variant i, matrix rows of variant v: Srel by its non-zeros
    (ptr, idx, val (NS, nnz)), Y = (ptr, idx, val (NY, nnz)) of the distinct columns, then
    per IMU of A the columns of ax ay az (NA, 3) and the angles of phi, th (NA, 2), per IMU of
    Q the angles of phi/2 th/2 psi/2 (NQ, 3), and the column of each angle (NT,)
    (Core.reading_arrays). The same sums as outputs() of these columns (without their zero
    terms)."""
    w, sv, y, cs, sn, o16 = buffers
    ptr, idx, val = Srel
    _sparse_matvec(X[r], ptr, idx, val, v if val.shape[0] > 1 else 0, sv)
    _corners(r, i, X, U, S, FS, sv, kinds, P, TX, TF, TN, stop, w, o16, 0)
    for q in range(4):
        for c in range(4):
            C[q, o, c] = o16[4 * q + c]
    yptr, yidx, yval, acc_at, acc_ang, quat_ang, angle = Y
    _sparse_matvec(w, yptr, yidx, yval, v if yval.shape[0] > 1 else 0, y)
    for t in range(angle.size):
        cs[t], sn[t] = math.cos(y[angle[t]]), math.sin(y[angle[t]])
    for j in range(A.shape[0]):   # element by element: a view costs reference counting
        p, q = acc_ang[j, 0], acc_ang[j, 1]
        A[j, o, 0], A[j, o, 1], A[j, o, 2] = _force(
            y[acc_at[j, 0]], y[acc_at[j, 1]], y[acc_at[j, 2]], cs[p], sn[p], cs[q], sn[q], g)
    for j in range(Q.shape[0]):
        p, q, m = quat_ang[j, 0], quat_ang[j, 1], quat_ang[j, 2]
        Q[j, o, 0], Q[j, o, 1], Q[j, o, 2], Q[j, o, 3] = _orientation(
            cs[p], sn[p], cs[q], sn[q], cs[m], sn[m])


@njit(cache=True, nogil=True)
def readings(per, X, U, S, FS, Srel, Y, kinds, P, TX, TF, TN, stop, g, C, A, Q):
    """reading() of each row, rows v * per ... (v + 1) * per - 1 being instants of variant v
    (its parameter rows, when there are more than one): X (R, NX), U (R, 9), S (R, 4, 3),
    FS (R,) -> C, A, Q (., R, .). Without the GIL: threads may compute other variants
    meanwhile."""
    buffers = read_buffers(Y[0].size - 1, Y[6].size)
    for r in range(X.shape[0]):
        v = r // per
        reading(r, v if P.shape[0] > 1 else 0, v, r, X, U, S, FS, Srel, Y, kinds, P, TX, TF,
                TN, stop, g, C, A, Q, buffers)
