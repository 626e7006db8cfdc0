"""Evaluate one bag: ISO 2631-1 comfort, dampers, end stops, handling, per segment (no rclpy).

    from comfort_eval.evaluate import evaluate_bag
    run = evaluate_bag("bags/run1", baseline_av=None)   # one `runs[]` record of the report JSON

The bag is streamed (`comfort_eval.bag.BagReader.messages(raw=True)`), the topics used are
decoded in batches into compact arrays (`cabrig_common.cdr.decode_imu`, `decode_joint_state`),
never kept as message objects: a 1 h bag at 400 Hz needs a few hundred MB. Sample times are the
header stamps (sim time in lockstep). A switch on `/cab/controller/active` (std_msgs/String, no
stamp) is placed at its log time mapped onto the IMU's stamps through the IMU's own log times,
so it is right whichever log-time policy the recorder used.

Errors (`EvalError`, the text names the bag and the problem): a missing/empty/corrupt/truncated
bag (from `comfort_eval.bag`), no IMU topic or no IMU samples, stamps that are not strictly
increasing, NaN/inf samples, messages that do not carry the expected joints or do not hold
their layout. A metric whose topic is not in the bag is None; the rest is still computed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cabrig_common import cdr
from cabrig_common import names as N

from . import switch_steps
from .bag import BagError, BagReader
from .iso2631 import AXIS_WEIGHTING, weight
from .metrics import AXES, rms, running_rms, vibration_summary
from .metrics_handling import peak, response_delay, roll_pitch
from .metrics_suspension import damper_summary, end_stop_summary

IMU = "sensor_msgs/msg/Imu"
JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"
BATCH = 4096  # messages of one topic decoded at once
UNIFORM_TOLERANCE = 1e-3  # relative deviation of a sample period tolerated before resampling

# topic -> (type, how to reduce a decoded batch to the columns kept)
_TOPICS = {
    N.IMU_FLOOR_FRONT_RIGHT: IMU,
    N.IMU_CAB_COG: IMU,
    N.IMU_CHASSIS_COG: IMU,
    N.IMU_FRONT_AXLE: IMU,
    N.DAMPER_APPLIED: JOINT_STATE,
    N.END_STOPS: JOINT_STATE,
    N.STEERING: JOINT_STATE,
    N.CONTROLLER_ACTIVE: STRING,
}


class EvalError(Exception):
    """A bag that cannot be evaluated; the message names the bag and the problem."""


# the Imu fields each role's metrics read: the vibration IMU (ISO 2631), the floor's and the
# front axle's lateral acceleration, the cab CoG's attitude and lateral acceleration, the
# chassis CoG's attitude (the cab's relative roll)
ROLE_FIELDS = {"vibration": ("linear_acceleration",), "floor": ("linear_acceleration",),
               "axle": ("linear_acceleration",), "cog": ("linear_acceleration", "orientation"),
               "attitude": ("orientation",)}
_IMU_ROLES = {N.IMU_FLOOR_FRONT_RIGHT: "floor", N.IMU_CAB_COG: "cog",
              N.IMU_CHASSIS_COG: "attitude", N.IMU_FRONT_AXLE: "axle"}


def imu_fields(imu_topic: str = N.IMU_B_PILLAR) -> dict:
    """{IMU topic: the Imu fields evaluate_run reads of it} (for in-process runs that compute
    no more than what is read: run_from_arrays takes these alone)."""
    return {t: ROLE_FIELDS[r] for t, r in {imu_topic: "vibration", **_IMU_ROLES}.items()}


def _imu_columns(role: str):
    """decoded Imu batch (cdr.decode_imu) -> (stamps, the columns `role` keeps)."""
    def reduce(d):
        if role == "vibration":
            return d["stamp_ns"], {"acc": d["linear_acceleration"]}
        if role in ("floor", "axle"):
            return d["stamp_ns"], {"acc_y": d["linear_acceleration"][:, 1]}
        q = d["orientation"]
        norm = np.sqrt(np.einsum("ij,ij->i", q, q))
        if np.any(~(np.abs(norm - 1.0) < 0.01)):  # also NaN
            i = int(np.flatnonzero(~(np.abs(norm - 1.0) < 0.01))[0])
            raise cdr.LayoutError(
                f"orientation of message {i} (of its batch) is not a unit quaternion "
                f"(norm {norm[i]:.3g}; 0 = the IMU does not report orientation)")
        roll, pitch = roll_pitch(q)  # attitude as two float32 columns
        if role == "attitude":
            return d["stamp_ns"], {"roll": roll, "pitch": pitch}
        return d["stamp_ns"], {"roll": roll, "pitch": pitch,
                               "acc_y": d["linear_acceleration"][:, 1]}

    return cdr.decode_imu, reduce


def _joint_columns(joints, fields):
    """decoded JointState batch -> (stamps, the fields)."""
    def reduce(d):
        return d["stamp_ns"], {f: d[f] for f in fields}

    return lambda raws: cdr.decode_joint_state(raws, joints, fields), reduce


@dataclass
class Series:
    """One topic as arrays: t (s from the run's origin, float64) and named float32 columns."""

    t: np.ndarray
    cols: dict

    def window(self, a: float, b: float, last: bool) -> Series:
        """The samples in [a, b) ([a, b] if `last`) as views (no copies)."""
        i0, i1 = _span(self.t, a, b, last)
        return Series(self.t[i0:i1], {k: v[i0:i1] for k, v in self.cols.items()})


def _span(t, a: float, b: float, last: bool) -> tuple[int, int]:
    i1 = np.searchsorted(t, b, "right" if last else "left")
    return int(np.searchsorted(t, a, "left")), int(i1)


class _Accumulator:
    """Batches raw messages of one topic, decodes them into arrays preallocated for the
    topic's message count (from the bag's summary; grown if the summary was short)."""

    def __init__(self, topic, reader, capacity: int, keep_log=False):
        self.topic, (self.decode, self.reduce), self.keep_log = topic, reader, keep_log
        self.capacity = max(1, capacity)
        self.pending: list = []
        self.stamps = np.empty(self.capacity, np.int64)
        self.log = np.empty(self.capacity if keep_log else 0, np.int64)
        self.cols: dict = {}
        self.count = 0

    def add(self, raw, log_ns, where):
        if self.keep_log:
            if self.count + len(self.pending) >= self.log.size:
                self.log = np.concatenate([self.log, np.empty_like(self.log)])
            self.log[self.count + len(self.pending)] = log_ns
        self.pending.append(raw)
        if len(self.pending) >= BATCH:
            self.flush(where)

    def _grow(self, need: int):
        if need <= self.capacity:
            return
        self.capacity = max(need, 2 * self.capacity)
        self.stamps = np.resize(self.stamps, self.capacity)
        self.cols = {k: np.resize(v, (self.capacity, *v.shape[1:])) for k, v in self.cols.items()}

    def flush(self, where):
        if not self.pending:
            return
        try:
            decoded = self.decode(self.pending)
        except (cdr.LayoutError, ValueError, IndexError) as exc:
            raise EvalError(f"{where}: {self.topic}: cannot decode ({exc})") from None
        self.put(decoded, where)
        self.pending = []

    def put(self, decoded: dict, where):
        """Keep the columns of a decoded batch (stamp_ns and the decoded fields)."""
        try:
            stamps, cols = self.reduce(decoded)
        except (cdr.LayoutError, ValueError, IndexError) as exc:
            raise EvalError(f"{where}: {self.topic}: cannot decode ({exc})") from None
        n, i0 = len(stamps), self.count
        self._grow(i0 + n)
        for name, v in cols.items():
            if not np.isfinite(v).all():
                bad = ~np.isfinite(v)
                i = int(np.flatnonzero(bad.reshape(len(v), -1).any(axis=1))[0])
                raise EvalError(
                    f"{where}: {self.topic}: NaN/inf {name} in message {i0 + i} "
                    f"(stamp {stamps[i] * 1e-9:.4f} s)"
                )
            if name not in self.cols:
                self.cols[name] = np.empty((self.capacity, *v.shape[1:]), np.float32)
            self.cols[name][i0 : i0 + n] = v
        self.stamps[i0 : i0 + n] = stamps
        self.count += n

    def series(self, where, t0_ns) -> Series:
        stamps = self.stamps[: self.count]
        d = np.diff(stamps)
        if d.size and (d <= 0).any():
            i = int(np.flatnonzero(d <= 0)[0]) + 1
            raise EvalError(
                f"{where}: {self.topic}: stamps are not strictly increasing at message {i} "
                f"({stamps[i] * 1e-9:.6f} s after {stamps[i - 1] * 1e-9:.6f} s)"
            )
        del d
        t = (stamps - t0_ns) * 1e-9
        cols = {k: v[: self.count] for k, v in self.cols.items()}
        self.stamps, self.cols = np.empty(0, np.int64), {}
        return Series(t, cols)


@dataclass
class RunData:
    """The arrays of one bag that the metrics need (`series[topic]` is None when absent)."""

    bag: str
    imu_topic: str
    fs: float
    series: dict
    switches: list = field(default_factory=list)  # [(t_s, controller name)]

    @property
    def imu(self) -> Series:
        return self.series[self.imu_topic]


def load_run(path, imu_topic: str = N.IMU_B_PILLAR, progress=None) -> RunData:
    """Stream the bag at `path` into a RunData. `progress(fraction, sim_s)` is called now and
    then (about twice a second) on long bags."""
    where = str(path)
    try:
        bag = BagReader(path)
    except BagError as exc:
        raise EvalError(str(exc)) from None
    if imu_topic not in bag.topics:
        raise EvalError(
            f"{where}: no IMU topic {imu_topic} ({IMU}); topics in the bag: "
            f"{', '.join(sorted(bag.topics)) or 'none'}"
        )
    wanted = {imu_topic: IMU, **{t: ty for t, ty in _TOPICS.items() if t in bag.topics}}
    commands = []   # only for runs with switches (switch_steps)
    if bag.counts.get(N.CONTROLLER_ACTIVE, 0) > 1:
        commands = switch_steps.command_topics(bag.topics)
        wanted.update(dict.fromkeys(commands, JOINT_STATE))
    for topic, ty in wanted.items():
        if bag.topics[topic] != ty:
            raise EvalError(f"{where}: {topic} is {bag.topics[topic]}, expected {ty}")
    if bag.counts.get(imu_topic, 0) == 0:
        raise EvalError(f"{where}: no messages on the IMU topic {imu_topic}")
    reducers = _readers(imu_topic, commands)
    acc = {t: _Accumulator(t, reducers[t], bag.counts[t], keep_log=t == imu_topic)
           for t in wanted if t != N.CONTROLLER_ACTIVE and bag.counts.get(t, 0) > 0}
    active = []  # (log_ns, name)
    total = max(1, sum(bag.counts.get(t, 0) for t in wanted))
    done, next_report = 0, time.monotonic() + 0.5
    try:
        for topic, log_ns, raw in bag.messages(topics=list(wanted), raw=True):
            if topic == N.CONTROLLER_ACTIVE:
                active.append((log_ns, cdr.decode_string(raw)))
            else:
                acc[topic].add(raw, log_ns, where)
            done += 1
            if progress and done % 2048 == 0 and time.monotonic() >= next_report:
                progress(done / total, (log_ns - bag.start_ns) * 1e-9)
                next_report = time.monotonic() + 0.5
    except BagError as exc:
        raise EvalError(str(exc)) from None
    for a in acc.values():
        a.flush(where)
    run = _finish(where, imu_topic, acc, active)
    if progress:
        progress(1.0, (bag.end_ns - bag.start_ns) * 1e-9)
    return run


def _readers(imu_topic: str, commands=()) -> dict:
    """topic -> (decode raw messages, reduce the decoded batch to the columns kept)."""
    return {
        **{t: _joint_columns(N.CORNERS, ("effort",)) for t in commands},
        imu_topic: _imu_columns("vibration"),
        **{t: _imu_columns(r) for t, r in _IMU_ROLES.items()},
        N.DAMPER_APPLIED: _joint_columns(N.CORNERS, ("position", "velocity", "effort")),
        N.END_STOPS: _joint_columns(N.CORNERS, ("effort",)),
        N.STEERING: _joint_columns(N.STEERING_NAMES, ("position",)),
    }


def _finish(where: str, imu_topic: str, acc: dict, active: list) -> RunData:
    t0_ns = int(acc[imu_topic].stamps[0])
    series = {t: None for t in (imu_topic, *_TOPICS) if t != N.CONTROLLER_ACTIVE}
    for topic, a in acc.items():
        series[topic] = a.series(where, t0_ns)
    imu = series[imu_topic]
    if imu.t.size < 2:
        raise EvalError(f"{where}: {imu_topic} has {imu.t.size} sample; need at least 2")
    switches = _switch_times(active, acc[imu_topic].log[: imu.t.size], imu, t0_ns)
    switches = switch_steps.snap(switches, series)
    fs, series[imu_topic] = _uniform(imu)
    return RunData(where, imu_topic, fs, series, switches)


def run_from_arrays(name: str, decoded: dict, active: list,
                    imu_topic: str = N.IMU_B_PILLAR) -> RunData:
    """The RunData that `load_run` makes of a bag holding these messages, from arrays: decoded
    {topic: what cdr.decode_imu / decode_joint_state give for all its messages}, the log
    time of each message = its stamp (the recorder's default), and `active` [(log_ns, name)]
    of /cab/controller/active. For in-process runs (cabrig_study.engine)."""
    if imu_topic not in decoded or decoded[imu_topic]["stamp_ns"].size == 0:
        raise EvalError(f"{name}: no messages on the IMU topic {imu_topic}")
    readers = _readers(imu_topic, switch_steps.command_topics(decoded))
    acc = {}
    for topic, d in decoded.items():
        n = d["stamp_ns"].size
        if topic not in readers or n == 0:
            continue
        a = acc[topic] = _Accumulator(topic, readers[topic], n, keep_log=topic == imu_topic)
        a.put(d, name)
        if a.keep_log:
            a.log = d["stamp_ns"]
    return _finish(name, imu_topic, acc, active)


def _uniform(s: Series) -> tuple[float, Series]:
    """Sample rate and the series on a uniform time grid (linear interpolation if needed)."""
    d = np.diff(s.t)
    dt = round(float(np.median(d)) * 1e9) * 1e-9  # the stamps are integer ns
    if np.max(np.abs(d - dt)) <= UNIFORM_TOLERANCE * dt:
        return 1.0 / dt, s
    t = s.t[0] + dt * np.arange(int(np.floor((s.t[-1] - s.t[0]) / dt)) + 1)
    cols = {k: np.stack([np.interp(t, s.t, c) for c in np.atleast_2d(v.T)], axis=-1).squeeze()
            for k, v in s.cols.items()}
    return 1.0 / dt, Series(t, cols)


def _switch_times(active, imu_log_ns, imu_raw: Series, t0_ns) -> list:
    """[(t_s, name)] of the controller changes; the first one holds from the start of the data.

    A message's log time is mapped onto the stamps through the IMU's (log time, stamp) pairs.
    """
    out = []
    log_s = (imu_log_ns - t0_ns) * 1e-9
    for log_ns, name in active:
        if out and out[-1][1] == name:
            continue
        out.append((float(np.interp((log_ns - t0_ns) * 1e-9, log_s, imu_raw.t)), name))
    if out:
        out[0] = (float(imu_raw.t[0]), out[0][1])
    return out


# -- metrics ---------------------------------------------------------------------------
def weighted_signals(run: RunData) -> tuple[dict, dict]:
    """Weighted B-pillar accelerations per axis and their 1 s running r.m.s. (whole run)."""
    acc = run.imu.cols["acc"]
    w = {a: weight(acc[:, i], run.fs, AXIS_WEIGHTING[a]).astype(np.float32)
         for i, a in enumerate(AXES)}
    return w, {a: running_rms(w[a], run.fs).astype(np.float32) for a in AXES}


def _floor_weighted(run: RunData):
    s = run.series.get(N.IMU_FLOOR_FRONT_RIGHT)
    if s is None or s.t.size < 2:
        return None
    fs, s = _uniform(s)
    return Series(s.t, {"aw_y": weight(s.cols["acc_y"], fs, "d").astype(np.float32)})


def _damper(s: Series | None) -> dict:
    if s is None or s.t.size == 0:
        return {"max_force_n": None, "rms_force_n": None, "energy_j": None,
                "dissipated_j": None, "corners": None}
    return damper_summary(s.t, s.cols["effort"], s.cols["velocity"])


def _end_stops(stops: Series | None, applied: Series | None) -> dict:
    has_f = stops is not None and stops.t.size > 0
    has_s = applied is not None and applied.t.size > 0
    return end_stop_summary(
        stops.t if has_f else None,
        stops.cols["effort"] if has_f else None,
        applied.cols["position"] if has_s else None,
    )


def _handling(cab: Series | None, chassis: Series | None, axle: Series | None,
              steering: Series | None) -> dict:
    out = dict.fromkeys(("cab_roll_max_rad", "cab_roll_relative_max_rad", "cab_pitch_max_rad",
                         "cab_lateral_acc_max_mps2", "front_axle_lateral_acc_max_mps2",
                         "roll_delay_s"))
    if axle is not None and axle.t.size:
        out["front_axle_lateral_acc_max_mps2"] = peak(axle.cols["acc_y"])
    if cab is None or cab.t.size == 0:
        return out
    roll, pitch = cab.cols["roll"], cab.cols["pitch"]
    out["cab_roll_max_rad"] = peak(roll)
    out["cab_pitch_max_rad"] = peak(pitch)
    out["cab_lateral_acc_max_mps2"] = peak(cab.cols["acc_y"])
    if chassis is not None and chassis.t.size > 1:
        out["cab_roll_relative_max_rad"] = peak(
            roll - np.interp(cab.t, chassis.t, chassis.cols["roll"]))
    if steering is not None and steering.t.size > 1:
        out["roll_delay_s"] = response_delay(steering.t, steering.cols["position"][:, 0],
                                             cab.t, roll)
    return out


def change_pct(av: float | None, baseline_av: float | None) -> float | None:
    """Change of av against the baseline's av, percent (negative: better comfort)."""
    if av is None or baseline_av is None or baseline_av <= 0:
        return None
    return 100.0 * (av - baseline_av) / baseline_av


def _metrics(run: RunData, w: dict, running: dict, floor, a: float, b: float, last: bool,
             baseline_av) -> dict:
    i0, i1 = _span(run.imu.t, a, b, last)
    vib = vibration_summary({k: v[i0:i1] for k, v in w.items()},
                            {k: v[i0:i1] for k, v in running.items()}, run.fs)

    def win(topic):
        s = run.series.get(topic)
        return None if s is None else s.window(a, b, last)

    floor_w = floor.window(a, b, last) if floor is not None else None
    return {
        **vib,
        "floor_aw_y": rms(floor_w.cols["aw_y"]) if floor_w is not None and floor_w.t.size else None,
        "change_pct": change_pct(vib["av"], baseline_av),
        "damper": _damper(win(N.DAMPER_APPLIED)),
        "end_stops": _end_stops(win(N.END_STOPS), win(N.DAMPER_APPLIED)),
        "handling": _handling(win(N.IMU_CAB_COG), win(N.IMU_CHASSIS_COG),
                              win(N.IMU_FRONT_AXLE), win(N.STEERING)),
    }


def _copied(d: dict) -> dict:
    """A copy of a record's nested dicts (their values are numbers, strings, None)."""
    return {k: _copied(v) if isinstance(v, dict) else v for k, v in d.items()}


def evaluate_run(run: RunData, baseline_av: float | None = None) -> dict:
    """The `runs[]` record of a loaded run (see the design's "Evaluator JSON")."""
    w, running = weighted_signals(run)
    floor = _floor_weighted(run)
    t = run.imu.t
    start, end = float(t[0]), float(t[-1])
    whole = _metrics(run, w, running, floor, start, end, True, baseline_av)
    record = {
        "bag": run.bag,
        "duration_s": end - start,
        "imu_topic": run.imu_topic,
        "sample_rate_hz": run.fs,
        "controller": None,
        **whole,
        "segments": [],
    }
    if run.switches:
        names = [n for _, n in run.switches]
        record["controller"] = names[0] if len(names) == 1 else " -> ".join(names)
        bounds = [s for s, _ in run.switches] + [end]
        for i, (a, name) in enumerate(run.switches):
            b = bounds[i + 1]
            if b <= a:
                continue
            last = i == len(run.switches) - 1
            # a segment over the whole run (one controller throughout) has the run's numbers
            seg = (_copied(whole) if (a, b, last) == (start, end, True) else
                   _metrics(run, w, running, floor, a, b, last, baseline_av))
            record["segments"].append({"controller": name, "start_s": a - start,
                                       "end_s": b - start, "duration_s": b - a, **seg})
    return record


def evaluate_bag(path, baseline_av: float | None = None, imu_topic: str = N.IMU_B_PILLAR,
                 progress=None) -> dict:
    """Evaluate the bag directory `path`: one `runs[]` record (raises EvalError)."""
    return evaluate_run(load_run(Path(path), imu_topic, progress), baseline_av)
