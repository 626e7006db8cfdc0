"""Reading a rig bag's raw messages: comfort_eval's reader against the mcap and rosbags readers.

Every reader yields (topic, log time, CDR bytes) of all topics in log-time order, which is what
the evaluator needs (`BagReader.messages(raw=True)`); the time is CPU time (process_time, the
best of `--repeat`: the machine is shared). Printed per reader: CPU s, MB/s of message data,
x real time of the bag, and the ratio to comfort_eval's reader.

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

from comfort_eval.bag import BagReader


def cabrig(path: Path):
    yield from BagReader(path).messages(raw=True)


def mcap_library(path: Path):
    """mcap's indexed reader, messages in log-time order."""
    (mcap_path,) = path.glob("*.mcap")
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            yield channel.topic, message.log_time, message.data


def mcap_library_file_order(path: Path):
    """mcap's indexed reader in file order (not what the evaluator needs: for the ratio)."""
    (mcap_path,) = path.glob("*.mcap")
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            yield channel.topic, message.log_time, message.data


def rosbags_reader(path: Path):
    """rosbags.rosbag2.Reader (its own MCAP storage reader), log-time order."""
    with Reader(path) as r:
        for conn, log_ns, data in r.messages():
            yield conn.topic, log_ns, data


READERS = {"comfort_eval.bag": cabrig, "mcap make_reader (log-time order)": mcap_library,
           "mcap make_reader (file order)": mcap_library_file_order,
           "rosbags.rosbag2.Reader": rosbags_reader}


def measure(read, path: Path, repeat: int) -> tuple[float, int, int, list]:
    """(best CPU s, messages, data bytes, the first 1000 (topic, log time) in order)."""
    best = None
    for _ in range(repeat):
        t0 = time.process_time()
        n = size = 0
        head = []
        for topic, log_ns, data in read(path):
            n += 1
            size += len(data)
            if n <= 1000:
                head.append((topic, log_ns))
        dt = time.process_time() - t0
        best = dt if best is None else min(best, dt)
    return best, n, size, head


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="length of the written bag, s")
    ap.add_argument("--bag", type=Path, help="read this bag instead of writing one")
    ap.add_argument("--repeat", type=int, default=3, help="runs per reader (the best counts)")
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
        ref = ref_head = None
        for name, read in READERS.items():
            dt, n, size, head = measure(read, path, args.repeat)
            if ref is None:
                ref, ref_head = dt, head
            order = "" if "file order" in name or head == ref_head else "  (order differs)"
            print(f"{name:36s} {dt:6.2f} s CPU  {n} msgs  {size / 1e6 / dt:6.1f} MB/s  "
                  f"{span / dt:6.1f}x real time  {dt / ref:4.2f}x comfort_eval's time{order}")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
