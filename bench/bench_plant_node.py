"""Benchmark: plant_node in lockstep with a trivial command echo and a road source.

Three processes over real topics: plant_node (lockstep, `--duration` s of sim time), a command
echo (answers every /cab/suspension/state with a zero command stamped like the state, as
damper_mux would) and a road source (keeps /road/posts and /driver/steering 40 steps ahead of
/clock, as road_rig_node does). Prints steps/s and x real time, measured by the echo between
the first and the last state it received. Target: >= 5x real time on a 2-core machine.

    unshare -n bash -c 'ip link set lo up && source scripts/env.sh && \
        python bench/bench_plant_node.py --duration 10 --hardware active'

(Run it in a network namespace of its own as shown, or with a ROS_DOMAIN_ID nobody else uses.)
"""

import argparse
import json
import math
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

LOOKAHEAD = 40


def _echo_node():
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from cab_plant.node.cdr import JointStateCdr
    from cabrig_common import names, qos
    from cabrig_common.node_runner import CabrigNode

    class Echo(CabrigNode):
        """Answers each state with a zero command stamped like it (the state's stamp bytes
        copied into a serialized command: the echo costs the round trip as little as it can);
        keeps timing figures."""

        def __init__(self):
            super().__init__("bench_echo")
            self.cmd = JointStateCdr("", names.CORNERS, ("effort",))
            self.cmd.parts[self.cmd.values["effort"]] = bytes(32)
            self.pub = self.create_publisher(JointState, names.DAMPER_COMMAND, qos.STREAM)
            self.create_subscription(JointState, names.STATE, self.on_state, qos.STREAM,
                                     raw=True)
            self.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self.on_diag, qos.EVENTS)
            self.n, self.first, self.last = 0, None, None
            self.cpu_us = []  # the plant's CPU time per step, once a second

        def on_diag(self, msg):
            for st in msg.status:
                values = {kv.key: kv.value for kv in st.values}
                if st.name == "plant_node" and "cpu_us_per_step" in values:
                    self.cpu_us.append(float(values["cpu_us_per_step"]))

        def on_state(self, raw):
            self.cmd.parts[self.cmd.stamp] = raw[4:12]   # header.stamp of the state
            self.pub.publish(self.cmd.data())
            now = time.perf_counter()
            self.first = self.first or now
            self.last = now
            self.n += 1

        def close(self):
            span = (self.last - self.first) if self.n > 1 else 0.0
            # the first second includes start-up work: take the median of the rest
            cpu = sorted(self.cpu_us[1:] or self.cpu_us)
            cpu_us = cpu[len(cpu) // 2] if cpu else None
            print(json.dumps({"states": self.n, "wall_s": span, "cpu_us": cpu_us}), flush=True)

    return Echo()


def _road_node():
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from cab_plant.node.cdr import JointStateCdr, stamp_bytes
    from cabrig_common import names, qos
    from cabrig_common.cdr import leading_stamp_ns
    from cabrig_common.node_runner import CabrigNode

    class Road(CabrigNode):
        """A 1.5 Hz, 10 mm sine on the left posts, LOOKAHEAD steps ahead of /clock (serialized
        messages, as cheap as the echo)."""

        def __init__(self):
            super().__init__("bench_road")
            self.posts = self.create_publisher(JointState, names.ROAD_POSTS, qos.STREAM_HISTORY)
            self.steer = self.create_publisher(JointState, names.STEERING, qos.STREAM_HISTORY)
            self.posts_msg = JointStateCdr("", names.POST_NAMES, ("position", "velocity"))
            self.steer_msg = JointStateCdr("", names.STEERING_NAMES, ("position",))
            self.steer_msg.parts[self.steer_msg.values["position"]] = struct.pack("<d", 0.0)
            self.create_subscription(Clock, names.CLOCK, self.on_clock, qos.STREAM, raw=True)
            self.sent = -1
            self.create_timer(0.05, self.on_match)

        def send_until(self, k_last):
            w = 2 * math.pi * 1.5
            posts, steer = self.posts_msg, self.steer_msg
            for k in range(self.sent + 1, k_last + 1):
                t = k * names.DT
                z, zd = 0.01 * math.sin(w * t), 0.01 * w * math.cos(w * t)
                stamp = stamp_bytes(k * names.DT_NS)
                posts.parts[posts.stamp] = steer.parts[steer.stamp] = stamp
                posts.parts[posts.values["position"]] = struct.pack("<4d", z, 0.0, z, 0.0)
                posts.parts[posts.values["velocity"]] = struct.pack("<4d", zd, 0.0, zd, 0.0)
                self.posts.publish(posts.data())
                self.steer.publish(steer.data())
            self.sent = max(self.sent, k_last)

        def on_match(self):
            if (self.sent < 0 and self.posts.get_subscription_count() > 0
                    and self.steer.get_subscription_count() > 0):
                self.send_until(LOOKAHEAD)

        def on_clock(self, raw):
            self.send_until(leading_stamp_ns(raw) // names.DT_NS + LOOKAHEAD)

    return Road()


def _role_main(role: str) -> int:
    from cabrig_common.node_runner import run

    factory = {"echo": _echo_node, "road": _road_node}[role]
    return run(factory, f"bench_plant_node {role} helper", argv=[sys.argv[0]])


def model_only_rate(hardware: str, steps: int = 2000) -> float:
    """steps per CPU second of the truck model alone (step + sensors), in this process."""
    import numpy as np

    from cab_plant.truck import RoadInput, TruckModel
    from cabrig_common.vehicle import load_vehicle

    model = TruckModel(load_vehicle(), hardware)
    road, cmd = RoadInput(np.zeros(4), np.zeros(4), 0.0), np.zeros(4)
    model.step(cmd, road, road)   # loads the compiled kernels
    model.sensors()
    t0 = time.process_time()
    for _ in range(steps):
        model.step(cmd, road, road)
        model.sensors()
    return steps / (time.process_time() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="s of sim time (default 10)")
    ap.add_argument("--hardware", default="active", help="hardware_front of the plant")
    ap.add_argument("--role", choices=("echo", "road"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role:
        return _role_main(args.role)
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bindir = Path(sys.executable).parent
    me = [sys.executable, __file__]
    echo = subprocess.Popen([*me, "--role", "echo"], stdout=subprocess.PIPE, text=True)
    road = subprocess.Popen([*me, "--role", "road"], stdout=subprocess.DEVNULL)
    t0 = time.perf_counter()
    plant = subprocess.Popen([str(bindir / "plant_node"), "--ros-args",
                              "-p", f"duration:={args.duration}",
                              "-p", f"hardware_front:={args.hardware}", "-p", "end_grace:=0.2"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        log, _ = plant.communicate(timeout=600)
        wall = time.perf_counter() - t0
        for p in (echo, road):
            p.send_signal(2)  # SIGINT: clean exit, the echo prints its figures
        out, _ = echo.communicate(timeout=30)
        road.wait(30)
    finally:
        for p in (plant, echo, road):   # only our own children, by PID
            if p.poll() is None:
                p.kill()
                p.wait()
    if plant.returncode != 0:
        print(log)
        print(f"plant_node exited {plant.returncode}")
        return 1
    fig = json.loads(out.strip().splitlines()[-1])
    model_rate = model_only_rate(args.hardware)
    steps = fig["states"] - 1
    rate = steps / fig["wall_s"]
    print(f"plant_node lockstep, hardware {args.hardware}, {args.duration} s sim, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared machine: "
          "figures are lower than on an idle one)")
    print(f"  steps            {steps}")
    print(f"  loop wall time   {fig['wall_s']:.2f} s (whole run incl. start-up {wall:.2f} s)")
    print(f"  steps/s          {rate:.0f}")
    print(f"  x real time      {rate * 2.5e-3:.2f}  (target >= 5)")
    print(f"  model alone      {1e6 / model_rate:.0f} us CPU/step = {model_rate * 2.5e-3:.2f} x "
          "real time on a free core (TruckModel.step + sensors, no ROS)")
    if fig["cpu_us"]:
        cpu = fig["cpu_us"]
        node_us = cpu - 1e6 / model_rate
        print(f"  plant CPU        {cpu:.0f} us/step (its /diagnostics cpu_us_per_step, median): "
              f"a free core would allow {2500 / cpu:.1f} x real time")
        print(f"  of which ROS I/O {node_us:.0f} us/step (3 messages in, 9 out, executor) "
              f"= plant CPU - model alone")
    return 0


if __name__ == "__main__":
    sys.exit(main())
