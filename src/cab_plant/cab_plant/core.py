"""Vectorised simulation core: N truck variants stepped together (TruckModel uses N = 1).

Discretisation (docs/cab_plant.md): the linear part (springs, linear dampers, tyres, the
single-track model, the linear share c_nom of each cab damper) is discretised exactly over each
substep (matrix exponential; first-order hold on post heights, velocities and steering, i.e. the
road linearly interpolated as the lockstep protocol defines). The nonlinear cab forces (hardware
beyond c_nom, end stops) are held over each substep from the state at its start; first-order
hardware lags are integrated exactly and their mean over the substep is applied. A step uses
`substeps` substeps, and `stop_substeps` when a stop can be reached within the step.
"""

import numpy as np

from cab_plant import kernel
from cab_plant.hardware import Hardware, check_kind
from cab_plant.kinematics import NQ, NW, PHI_C, PHI_F, PSI_C, TH_C, Z_F, Kinematics, R, e
from cab_plant.linear import IDX_PSI, NU_ROAD, NX, continuous, discretise, mount_deflections
from cab_plant.params import IMU_NAMES, G, TruckParams
from cabrig_common.names import DT  # s, the output step (2.5 ms)


class Core:
    """State x (N, 33) of N variants; see cab_plant.linear for the layout. The per-step work
    runs in cab_plant.kernel."""

    def __init__(self, params: list[TruckParams], hardware_front: str, hardware_rear: str,
                 speed: float, substeps: int = 1, stop_substeps: int = 8, shared: bool = False):
        """shared: all variants have the same parameters (one set of matrices for all)."""
        check_kind(hardware_front, "front")
        check_kind(hardware_rear, "rear")
        for name, n in (("substeps", substeps), ("stop_substeps", stop_substeps)):
            if not isinstance(n, (int, np.integer)) or n < 1:
                raise ValueError(f"{name} = {n!r} must be an integer >= 1")
        try:
            speed = float(speed)
        except (TypeError, ValueError):
            speed = float("nan")
        if not (np.isfinite(speed) and speed > 0.5):
            raise ValueError(f"speed = {speed!r} m/s must be a finite number > 0.5")
        self.params = params
        self.n = len(params)
        self.speed = float(speed)
        self.dt = DT
        self.substeps, self.stop_substeps = int(substeps), max(int(stop_substeps), int(substeps))
        self.hw = Hardware(params, hardware_front, hardware_rear)
        self.c_nom = self.hw.c_nom
        same = self.n == 1 or shared
        variants = [0] if same else range(self.n)
        AB = [continuous(params[i], self.c_nom[i], self.speed) for i in variants]
        self.A = np.stack([a for a, _ in AB])
        self.B = np.stack([b for _, b in AB])
        # transposed step matrices x1 = [x, u0, u1, F] @ T, normal and near a stop
        self._TT = _common(np.stack([
            [discretise(a, b, DT / n).T for n in (self.substeps, self.stop_substeps)]
            for a, b in AB]))
        # [stroke, rel_v] = x @ Srel
        Srel = np.zeros((len(variants), NX, 8))
        for i, v in enumerate(variants):
            Jrel = mount_deflections(Kinematics(params[v]))[2]        # (4, NW) vertical
            Srel[i, :NQ, :4] = Jrel[:, :NQ].T
            Srel[i, NQ:NQ + NW, 4:8] = Jrel.T
        self._Srel = _common(Srel)
        self._z = np.zeros((self.n, kernel.NZ))   # [x, u0, u1, F] work buffer
        # sensor outputs y = [x, u_road, F] @ Y, with dw/dt = [x, u_road, F] @ Acc inside
        Y = []
        for i, (a, b) in enumerate(AB):
            S = sensor_matrix(params[i], self.speed)
            Acc = np.hstack([a[NQ:NQ + NW], b[NQ:NQ + NW]]).T        # (NX + NU, NW)
            Y.append(np.vstack([S[:NX], np.zeros((NU_ROAD + 4, S.shape[1]))]) + Acc @ S[NX:])
        self._Y = _common(np.stack(Y))
        self._read = None   # readings()' Srel by non-zeros, on first use
        self._stop = np.array([[p.cab[k] for k in ("stop_clearance", "k_stop",
                                                   "stop_progression", "c_stop")]
                               for p in params])
        self._failsafe = {flag: np.full(self.n, flag) for flag in (False, True)}
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        self._z[:] = 0.0
        self.x = self._z[:, :NX]                  # the state, a view into the work buffer
        self.t = 0.0
        self.k = 0
        self.road = np.zeros((self.n, NU_ROAD))   # road input at t (for the accelerations)
        self.hw.reset()
        self.contact_substeps = 0                 # variant steps taken with stop_substeps

    # ---------------------------------------------------------------- step
    def _model(self) -> tuple:
        hw = self.hw
        return (self._z, self._TT, self._Srel, hw.kinds, hw.P, hw.S, hw.TX, hw.TF, hw.TN,
                self._stop)

    def kernel_arrays(self) -> tuple:
        """What cab_plant.kernel.step takes before the command (z, matrices, hardware, stops),
        for compiled loops that step the model themselves (cabrig_study.engine.kernel)."""
        return self._model()

    def mount_velocity_columns(self) -> tuple:
        """[upper_v, lower_v] = x @ M of variant 0, M (NX, 8) the sensor matrix's mount
        velocity columns (they depend on the state alone) by its non-zeros (ptr, idx, val (1, nnz))
        for kernel._sparse_matvec: the same numbers as outputs()."""
        cols = np.r_[COLUMNS["upper_v"], COLUMNS["lower_v"]]
        return _by_columns(self._Y[:1, :NX, cols])

    def step(self, command: np.ndarray, road0: np.ndarray, road1: np.ndarray,
             failsafe: bool = False) -> None:
        """Integrate t -> t + dt. command (N, 4) N; road0/road1 (N, 9) [z (4), zdot (4),
        steering] at t and t + dt (linearly interpolated in between)."""
        self.hw.failsafe = failsafe
        fn = kernel.step_parallel if self.n > 2 * kernel.BLOCK else kernel.step
        self.contact_substeps += fn(*self._model(), command, road0, road1, failsafe,
                                    self.substeps, self.stop_substeps, self.dt)
        self.road = road1
        self.k += 1
        self.t = self.k * self.dt

    def run(self, commands: np.ndarray, roads: np.ndarray, failsafe: np.ndarray) -> tuple:
        """Variant 0 for K steps (commands (K, 4), roads (K + 1, 9), failsafe (K,) bool); the
        snapshot of every instant, the first now, stacked over time (see outputs). As in
        step(), the road at t is the one of the last step (roads[0] only interpolates)."""
        k = commands.shape[0]
        X, S = np.empty((k + 1, NX)), np.empty((k + 1, 4, 3))
        fs = np.concatenate([[self.hw.failsafe], failsafe])
        self.contact_substeps += kernel.run(*self._model(), commands, roads, failsafe,
                                            self.substeps, self.stop_substeps, self.dt, X, S)
        self.hw.failsafe = bool(fs[-1])
        road = np.concatenate([self.road, roads[1:]])   # the outputs at t use the road at t
        self.road = roads[-1:].copy()
        self.k += k
        self.t = self.k * self.dt
        return X, road, S, fs

    # ---------------------------------------------------------------- outputs
    def outputs(self, snapshot: tuple | None = None, parallel: bool = True) -> np.ndarray:
        """(R, kernel.NOUT) every sensor value (layout: kernel.NOUT, channels()) of each
        variant at t, or, with a snapshot of one variant stacked over time (run()), of each
        instant. parallel=False: on this thread alone (a process per core does the rest)."""
        hw = self.hw
        if snapshot is None:
            snapshot = (self.x, self.road, hw.S, self._failsafe[hw.failsafe])
        x, road, hw_state, fs = snapshot
        out = np.empty((x.shape[0], kernel.NOUT))
        big = parallel and x.shape[0] > 2 * kernel.BLOCK
        fn = kernel.outputs_parallel if big else kernel.outputs
        fn(x, road, hw_state, fs, self._Srel, self._Y, hw.kinds, hw.P, hw.TX, hw.TF, hw.TN,
           self._stop, G, out)
        return out

    def reading_arrays(self, acc, orientation, first: int = 0, n: int | None = None) -> tuple:
        """What kernel.reading takes after the instant's rows for variants first ... first +
        n - 1 (default: all) and the IMUs (names) of acc and orientation: (Srel, Y, kinds, P,
        TX, TF, TN, stop, g), for compiled loops that compute readings as they step
        (cabrig_study.engine.kernel)."""
        n = self.n - first if n is None else n
        if not (isinstance(first, (int, np.integer)) and isinstance(n, (int, np.integer))
                and 0 <= first and n >= 1 and first + n <= self.n):
            raise ValueError(f"readings of variants {first!r} ... + {n!r}: the core has {self.n}")
        for name in (*acc, *orientation):
            if name not in IMU_NAMES:
                raise ValueError(f"unknown IMU {name!r}; valid: {', '.join(IMU_NAMES)}")
        if self._read is None:
            self._read = _by_columns(self._Srel)
        hw = self.hw

        def rows(a):   # the variants' parameter rows
            return a if a.shape[0] == 1 else a[first:first + n]

        Y = _read_matrix(rows(self._Y), [IMU_NAMES.index(k) for k in acc],
                         [IMU_NAMES.index(k) for k in orientation])
        ptr, idx, val = self._read
        return ((ptr, idx, rows(val)), Y, hw.kinds,
                *(rows(a) for a in (hw.P, hw.TX, hw.TF, hw.TN, self._stop)), G)

    def readings(self, X: np.ndarray, road: np.ndarray, hw_state: np.ndarray,
                 failsafe: np.ndarray, first: int = 0, acc=IMU_NAMES,
                 orientation=IMU_NAMES) -> dict:
        """What the plant publishes of the dampers, end stops and IMUs at K instants of each
        of the variants first ... first + N - 1: X (N, K, NX), road (N, K, 9), hw_state
        (N, K, 4, 3), failsafe (N, K) bool, as run() gives them for one variant. A dict of
        READING_FIELDS -> (N, K, 4) and "acc" / "orientation": {IMU name: (N, K, 3) / (N, K, 4)}
        for the IMUs named in acc / orientation. The same numbers as outputs() (the same sums,
        fewer of them). The kernel releases the GIL (threads may compute other variants
        meanwhile)."""
        n, k = X.shape[:2]
        if X.shape != (n, k, NX) or road.shape != (n, k, NU_ROAD) or \
                hw_state.shape != (n, k, 4, 3) or failsafe.shape != (n, k):
            raise ValueError(f"readings: X {X.shape}, road {road.shape}, hw_state "
                             f"{hw_state.shape}, failsafe {failsafe.shape} do not match "
                             f"(N, K, {NX}), (N, K, {NU_ROAD}), (N, K, 4, 3), (N, K)")
        arrays = self.reading_arrays(acc, orientation, first, n)
        C, A, Q = reading_outputs(n * k, len(acc), len(orientation))
        kernel.readings(k, *(np.ascontiguousarray(a).reshape(n * k, *a.shape[2:])
                             for a in (X, road, hw_state, failsafe)), *arrays, C, A, Q)
        return reading_fields(C.reshape(4, n, k, 4), acc, A.reshape(-1, n, k, 3), orientation,
                              Q.reshape(-1, n, k, 4))


def reading_outputs(rows: int, n_acc: int, n_orientation: int) -> tuple:
    """The arrays kernel.reading fills for `rows` rows: C (4, rows, 4), A (n_acc, rows, 3),
    Q (n_orientation, rows, 4)."""
    return np.empty((4, rows, 4)), np.empty((n_acc, rows, 3)), np.empty((n_orientation, rows, 4))


def reading_fields(C, acc, A, orientation, Q) -> dict:
    """kernel.reading's arrays by name (views, leading axis the field): READING_FIELDS, "acc"
    and "orientation" {IMU name: its array}."""
    return {**dict(zip(READING_FIELDS, C, strict=True)), "acc": dict(zip(acc, A, strict=True)),
            "orientation": dict(zip(orientation, Q, strict=True))}


def _four(first: int) -> slice:
    return slice(first, first + 4)


# the sensor outputs' columns: the mounts in sensor_matrix's order, the rest as the kernel writes
COLUMNS = {"upper_z": _four(0), "upper_v": _four(4), "lower_z": _four(8), "lower_v": _four(12),
           "stroke": _four(kernel.OUT_STROKE), "rel_v": _four(kernel.OUT_REL_V),
           "damper_force": _four(kernel.OUT_DAMPER), "end_stop_force": _four(kernel.OUT_STOP)}
IMU_COLUMNS = {name: kernel.OUT_IMU + 10 * i for i, name in enumerate(IMU_NAMES)}
# readings()' corner fields (kernel.reading's C)
READING_FIELDS = ("stroke", "rel_v", "damper_force", "end_stop_force")


def channels(out: np.ndarray) -> dict:
    """The sensor outputs (..., kernel.NOUT) by name: COLUMNS (..., 4) and imu: name ->
    (specific force (..., 3), angular velocity (..., 3), quaternion x y z w (..., 4))."""
    d = {key: out[..., cols] for key, cols in COLUMNS.items()}
    d["imu"] = {name: (out[..., b:b + 3], out[..., b + 3:b + 6], out[..., b + 6:b + 10])
                for name, b in IMU_COLUMNS.items()}
    return d


def _by_columns(M: np.ndarray) -> tuple:
    """M (NM, R, C) by its non-zero entries, column after column (kernel._sparse_matvec):
    ptr (C + 1,), row indices idx (nnz,) and values (NM, nnz) of the entries non-zero in any
    of the NM matrices."""
    cols, rows = np.nonzero(np.any(M != 0, axis=0).T)     # column-major, rows increasing
    ptr = np.searchsorted(cols, np.arange(M.shape[2] + 1)).astype(np.int64)
    return ptr, rows.astype(np.int64), np.ascontiguousarray(M[:, rows, cols])


def _read_matrix(Y: np.ndarray, acc: list, quat: list) -> tuple:
    """kernel.reading's Y for the IMUs (indices) acc and quat from the sensor matrices
    Y (NY, ., NOUT_Y): their read_columns, each distinct one once, by non-zeros; where each
    IMU's values and angles are among them."""
    cols = kernel.read_columns(acc, quat)
    sel = Y[:, :, cols]
    _, first, slot = np.unique(sel.transpose(2, 0, 1).reshape(cols.size, -1), axis=0,
                               return_index=True, return_inverse=True)
    slot = slot.reshape(-1)
    ptr, idx, val = _by_columns(sel[:, :, first])
    na = len(acc)
    of_acc, of_quat = slot[:5 * na].reshape(na, 5), slot[5 * na:].reshape(len(quat), 3)
    angle = np.unique(np.concatenate([of_acc[:, 3:].ravel(), of_quat.ravel()]))
    return (ptr, idx, val, np.ascontiguousarray(of_acc[:, :3]),
            np.searchsorted(angle, of_acc[:, 3:]), np.searchsorted(angle, of_quat), angle)


def _common(M: np.ndarray) -> np.ndarray:
    """(1, ...) when all variants' matrices are equal, else M (N, ...)."""
    return M[:1] if np.all(M == M[:1]) else M


# IMU rows of the sensor outputs (each over the IMUs): point acceleration in the heading frame,
# body rates, body roll and pitch, half roll, half pitch, half heading
IMU_ROWS = ("ax", "ay", "az", "phi_dot", "theta_dot", "r", "phi", "theta", "phi/2", "theta/2",
            "psi/2")


def sensor_matrix(p: TruckParams, speed: float) -> np.ndarray:
    """(NX + NW, 16 + 11 * 5): [x, dw/dt] -> upper_z, upper_v, lower_z, lower_v (4 each) and,
    per IMU (rows IMU_ROWS, each over the IMUs): the point acceleration in the heading frame (the
    point's map on dw/dt, plus v r laterally: cab_plant.kinematics), the body's rates, its angles
    and the half angles of its orientation (small rotations)."""
    kin = Kinematics(p)
    k = len(IMU_NAMES)
    nr = len(IMU_ROWS)
    S = np.zeros((NX + NW, 16 + nr * k))
    for i in range(4):
        for col, V in ((i, kin.mount(i)[0]), (8 + i, kin.mount(i)[1])):
            S[:NQ, col] = V[2, :NQ]
            S[NQ:NQ + NW, col + 4] = V[2]
    ax, ay, az, phid, thd, r, phi, th, phi2, th2, psi2 = range(nr)
    for i, name in enumerate(IMU_NAMES):
        pos = p.sensor_pos[name]
        if name in ("b_pillar", "floor_front_right", "cab_cog"):
            V = kin.cab_point(pos)
            rates = (e(PHI_C), e(TH_C), e(PSI_C) + e(R))
            heading = e(PSI_C)
        elif name == "chassis_cog":
            V = kin.frame_point(pos[0], pos[1], p.h_cg + pos[2])
            rates = (kin.frame_roll(pos[0]), kin.frame_pitch(pos[0]), e(R))
            heading = np.zeros(NW)
        else:  # front_axle: the axle's heave and roll, the truck's heading, no pitch
            V = kin.axle_point(p.a + pos[0], pos[1], Z_F, pos[2])
            rates = (e(PHI_F), np.zeros(NW), e(R))
            heading = np.zeros(NW)
        a = np.zeros((NX + NW, nr))
        a[NX:, [ax, ay, az]] = V.T
        a[NQ + R, ay] += speed                      # centripetal v r
        for row, rate in zip((phid, thd, r), rates, strict=True):
            a[NQ:NQ + NW, row] = rate
        for row, half, rate in ((phi, phi2, rates[0]), (th, th2, rates[1])):
            a[:NQ, row] = rate[:NQ]
            a[:NQ, half] = 0.5 * rate[:NQ]
        a[:NQ, psi2] = 0.5 * heading[:NQ]
        a[IDX_PSI, psi2] += 0.5
        S[:, [16 + row * k + i for row in range(nr)]] = a
    return S


def imu_kinematics(acc: np.ndarray, ang: np.ndarray) -> np.ndarray:
    """(N, 7, ...) specific force in the sensor frame (3) and orientation quaternion x y z w (4)
    from acc (N, 3, ...) the point acceleration ax ay az in the heading frame and ang (N, 5, ...)
    = phi, th, phi/2, th/2, psi/2 (rad) (cab_plant.kernel.imu_reading element-wise)."""
    a = np.ascontiguousarray(np.moveaxis(acc, 1, -1).reshape(-1, 3), dtype=float)
    w = np.ascontiguousarray(np.moveaxis(ang, 1, -1).reshape(-1, 5), dtype=float)
    out = np.empty((a.shape[0], 7))
    kernel.imu_readings(a, w, G, out)
    tail = acc.shape[2:]
    return np.moveaxis(out.reshape((acc.shape[0],) + tail + (7,)), -1, 1)


def specific_force(ax, ay, az, phi, th) -> np.ndarray:
    """(N, 3, ...) accelerometer reading in the sensor frame: R^T (a + g e_z),
    R = Ry(th) Rx(phi) (element-wise on arrays of equal shape)."""
    zero = np.zeros_like(phi)
    return imu_kinematics(np.stack([ax, ay, az], axis=1),
                          np.stack([phi, th, 0.5 * phi, 0.5 * th, zero], axis=1))[:, :3]


def quaternion(phi, th, psi) -> np.ndarray:
    """(N, 4, ...) x, y, z, w of R = Rz(psi) Ry(th) Rx(phi); psi broadcasts against phi, th."""
    zero = np.zeros((phi.shape[0], 3) + phi.shape[1:])
    half_psi = np.broadcast_to(0.5 * psi, phi.shape)
    return imu_kinematics(zero, np.stack([phi, th, 0.5 * phi, 0.5 * th, half_psi], axis=1))[:, 3:]
