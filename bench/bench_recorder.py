"""Recorder throughput: bag_recorder_node (a separate process) records a lockstep-like stream.

    unshare -n bash -c 'ip link set lo up && source scripts/env.sh && \
        python bench/bench_recorder.py [--steps N] [--topics K] [--executor events|single]'

This process publishes, per step k (stamp k * DT_NS), /clock, /cab/suspension/state and K-2
more sensor topics (Imu), as fast as the recorder's progress allows (the plant's back-pressure,
lead 40 steps), then stops the recorder with SIGINT and checks the bag. Printed: messages per
second stored, steps per second and the ratio to real time (400 Hz), the bag size, and the
recorder's CPU time per message. Figures depend on the machine's load and the publisher in
this process (Python) is part of the loop: the recorder's own ceiling is higher.
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from cabrig_common import msgs, names, qos
from comfort_eval.bag import BagReader

MAX_LEAD = 40


class Publisher:
    def __init__(self, topics: int):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bench_publisher", context=self.context)
        from sensor_msgs.msg import JointState

        n = self.node
        self.clock = n.create_publisher(Clock, names.CLOCK, qos.STREAM)
        self.state = n.create_publisher(JointState, names.STATE, qos.STREAM)
        extra = [
            names.IMU_TOPICS[i % len(names.IMU_TOPICS)] + (f"_{i}" if i >= 5 else "")
            for i in range(max(topics - 2, 0))
        ]
        self.imus = [n.create_publisher(Imu, t, qos.STREAM) for t in extra]
        self.topics = [names.CLOCK, names.STATE, *extra]
        self.progress = -1
        self.cv = threading.Condition()
        n.create_subscription(Clock, names.RECORDER_PROGRESS, self._on_progress, qos.EVENTS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        threading.Thread(target=self._spin, daemon=True).start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                break

    def _on_progress(self, msg):
        with self.cv:
            self.progress = msgs.to_ns(msg.clock)
            self.cv.notify_all()

    def wait(self, pred, timeout):
        with self.cv:
            return self.cv.wait_for(pred, timeout)

    def run(self, steps: int):
        state = msgs.joint_state(names.STATE_NAMES, 0, position=[0.0] * 8, velocity=[0.0] * 8)
        imu = Imu()
        c = Clock()
        for k in range(steps):
            if not self.wait(lambda k=k: self.progress >= (k - MAX_LEAD) * names.DT_NS, 30):
                raise SystemExit(f"recorder stuck at progress {self.progress} ns (step {k})")
            stamp = msgs.from_ns(k * names.DT_NS)
            c.clock = stamp
            self.clock.publish(c)
            imu.header.stamp = stamp
            for p in self.imus:
                p.publish(imu)
            state.header.stamp = stamp
            self.state.publish(state)

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of process `pid` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def offline(tmp: Path, steps: int) -> None:
    """BagWriter/BagReader alone (no ROS transport): 8 JointState topics per step."""
    from comfort_eval.bag import BagWriter, serialize

    cdr = serialize(msgs.joint_state(names.STATE_NAMES, 0, position=[0.0] * 8, velocity=[0.0] * 8))
    topics = [f"/t{i}" for i in range(8)]
    t0 = time.perf_counter()
    with BagWriter(tmp / "offline") as w:
        for t in topics:
            w.add_topic(t, "sensor_msgs/msg/JointState")
        for k in range(steps):
            for t in topics:
                w.write(t, k * names.DT_NS, cdr)
    n = steps * len(topics)
    write = n / (time.perf_counter() - t0)
    r = BagReader(tmp / "offline")
    t0 = time.perf_counter()
    assert sum(1 for _ in r.messages(raw=True)) == n
    raw = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    assert sum(1 for _ in r.messages()) == n
    decoded = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    assert sum(1 for _ in r.messages([topics[0]])) == steps
    one = steps / (time.perf_counter() - t0)
    print(
        f"offline      write {write:8.0f} msg/s   read raw {raw:8.0f} msg/s   "
        f"read+deserialise {decoded:7.0f} msg/s   one topic of 8 {one:7.0f} msg/s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=4000, help="steps (default 4000 = 10 s sim)")
    ap.add_argument("--topics", type=int, default=8, help="topics per step, >= 2 (default 8)")
    ap.add_argument("--executor", choices=("events", "single"), default="events")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env = dict(os.environ, CABRIG_EXECUTOR=args.executor)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        pub = Publisher(args.topics)
        topics = "[" + ",".join(pub.topics) + "]"
        exe = str(Path(sys.executable).parent / "bag_recorder_node")
        rec = subprocess.Popen(
            [
                exe,
                "--ros-args",
                "-p",
                f"bag:={bag}",
                "-p",
                "use_sim_time:=true",
                "-p",
                f"topics:={topics}",
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            end = time.monotonic() + 60
            while pub.node.count_publishers(names.RECORDER_PROGRESS) == 0:
                if time.monotonic() > end or rec.poll() is not None:
                    raise SystemExit("recorder did not come up")
                time.sleep(0.05)
            print(
                f"recording {args.steps} steps x {args.topics} topics "
                f"({args.executor} executor in the recorder) ...",
                flush=True,
            )
            cpu0 = process_cpu_s(rec.pid)
            t0 = time.monotonic()
            pub.run(args.steps)
            last = (args.steps - 1) * names.DT_NS
            if not pub.wait(lambda: pub.progress >= last, 60):
                raise SystemExit("recorder did not store the last step")
            wall = time.monotonic() - t0
            cpu = process_cpu_s(rec.pid) - cpu0
        finally:
            rec.send_signal(signal.SIGINT)
            out, _ = rec.communicate(timeout=60)
            pub.close()
        r = BagReader(bag)
        n = args.steps * args.topics
        lost = n - sum(r.counts[t] for t in pub.topics)
        print(f"stored {n - lost} of {n} messages (lost {lost}) in {wall:.2f} s wall")
        print(
            f"throughput   {n / wall:9.0f} msg/s   {args.steps / wall:7.0f} steps/s "
            f"= {args.steps * names.DT / wall:5.1f}x real time"
        )
        print(
            f"recorder CPU {cpu / n * 1e6:9.1f} us/msg ({cpu / wall:.2f} of a core while recording)"
        )
        print(f"bag          {r.mcap_path.stat().st_size / 1e6:9.2f} MB MCAP (zstd chunks)")
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        if lost:
            print(out)
        offline(Path(tmp), args.steps)


if __name__ == "__main__":
    main()
