"""Reading a rig bag's raw messages: comfort_eval's reader against the mcap and rosbags readers.

Every reader yields (topic, log time, CDR bytes) in log-time order, which is what the evaluator
needs (`BagReader.messages(raw=True)`): of all topics, then of the 9 topics the evaluator
reads. The time is CPU time (process_time, the best of `--repeat` rounds of all readers: the
machine is shared). Printed per reader: CPU s, MB/s of message data, x real time of the bag,
and the ratio to comfort_eval's reader.

    python bench/bench_bag_read.py [--seconds 20] [--bag DIR]

Without `--bag`, a `--seconds` long bag with the 11 topics of a rig run is written with
comfort_eval.synthetic (as bench_eval.py does) into a temporary directory.
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from cabrig_common import names as N
from comfort_eval.bag import BagReader


def cabrig(path: Path, topics):
    yield from BagReader(path).messages(topics, raw=True)


def mcap_library(path: Path, topics):
    """mcap's indexed reader, messages in log-time order."""
    (mcap_path,) = path.glob("*.mcap")
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics, log_time_order=True):
            yield channel.topic, message.log_time, message.data


def mcap_library_file_order(path: Path, topics):
    """mcap's indexed reader in file order (not what the evaluator needs: for the ratio)."""
    (mcap_path,) = path.glob("*.mcap")
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics, log_time_order=False):
            yield channel.topic, message.log_time, message.data


def rosbags_reader(path: Path, topics):
    """rosbags.rosbag2.Reader (its own MCAP storage reader), log-time order."""
    with Reader(path) as r:
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        for conn, log_ns, data in r.messages(conns):
            yield conn.topic, log_ns, data


READERS = {"comfort_eval.bag": cabrig, "mcap make_reader (log-time order)": mcap_library,
           "mcap make_reader (file order)": mcap_library_file_order,
           "rosbags.rosbag2.Reader": rosbags_reader}
# what comfort_eval.evaluate reads: 9 of the 12 topics
EVALUATOR = [N.IMU_B_PILLAR, N.IMU_FLOOR_FRONT_RIGHT, N.IMU_CAB_COG, N.IMU_CHASSIS_COG,
             N.IMU_FRONT_AXLE, N.DAMPER_APPLIED, N.END_STOPS, N.STEERING, N.CONTROLLER_ACTIVE]


def measure(read, path: Path, topics) -> tuple[float, int, int, list]:
    """(CPU s, messages, data bytes, the first 1000 (topic, log time) in order)."""
    t0 = time.process_time()
    n = size = 0
    head = []
    for topic, log_ns, data in read(path, topics):
        n += 1
        size += len(data)
        if n <= 1000:
            head.append((topic, log_ns))
    return time.process_time() - t0, n, size, head


def report(path: Path, topics, repeat: int, span: float) -> None:
    best = {}
    for _ in range(repeat):  # rounds of every reader: changes of the load hit them alike
        for name, read in READERS.items():
            dt, n, size, head = measure(read, path, topics)
            if name not in best or dt < best[name][0]:
                best[name] = (dt, n, size, head)
    ref, _, _, ref_head = best["comfort_eval.bag"]
    for name, (dt, n, size, head) in best.items():
        order = "" if "file order" in name or head == ref_head else "  (order differs)"
        print(f"  {name:36s} {dt:6.2f} s CPU  {n} msgs  {size / 1e6 / dt:6.1f} MB/s  "
              f"{span / dt:6.1f}x real time  {dt / ref:4.2f}x comfort_eval's time{order}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="length of the written bag, s")
    ap.add_argument("--bag", type=Path, help="read this bag instead of writing one")
    ap.add_argument("--repeat", type=int, default=5, help="rounds (the best of each reader counts)")
    args = ap.parse_args()
    tmp = None
    path = args.bag
    if path is None:
        from bench_eval import FS, signals

        from comfort_eval.synthetic import write_bag

        tmp = Path(tempfile.mkdtemp(prefix="bench_bag_read_"))
        path = tmp / "bag"
        write_bag(path, signals(args.seconds + 1 / FS), FS, switches=[(0.0, "passive")])
    try:
        span = BagReader(path).duration
        mib = sum(p.stat().st_size for p in path.glob("*.mcap")) / 1e6
        print(f"bag {path.name}: {span:.1f} s, {mib:.1f} MB on disk")
        for label, topics in (("all topics", None), ("the evaluator's 9 topics", EVALUATOR)):
            print(label)
            report(path, topics, args.repeat, span)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
