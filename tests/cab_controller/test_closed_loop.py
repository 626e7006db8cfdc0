"""Closed loop through the real node graph: plant + road rig (`less`) + controllers +
damper_mux, lockstep, 3 s. Three graphs run at the same time in three ROS domains (same road,
same seed):
  A  passive hardware (the plant's own passive dampers), passive controller selected;
  B  active hardware, passive controller selected (the passive law through the actuators);
  C  active hardware, skyhook_active_c20 selected.
B reproduces the benchmark A (up to the actuator's lag), and with active hardware active
skyhook lowers the r.m.s. of the cab's heave velocity against passive (C against B).

Wall-clock timeouts are generous so that a loaded machine cannot turn a run into a fail-safe or
fallback run; the test checks that neither happened. Each graph's probe stores every state
without loss: it reports its progress like the bag recorder does (/bag_recorder/progress) and
the plant runs with wait_for_recorder:=true (back-pressure, docs/architecture.md).
"""

import numpy as np
from conftest import DomainClaim, wait_for
from rosgraph_msgs.msg import Clock
from rosutil import TestNode
from sensor_msgs.msg import JointState

from cab_controller.geometry import CabGeometry
from cabrig_common import msgs, names, qos

DURATION = 3.0  # s of sim time per run
SIM = {"use_sim_time": True}
EXE = {"passive": "passive_controller", "skyhook_active_c20": "skyhook_controller"}
GRAPHS = {  # name: (hardware, controllers running, the one selected)
    "A": ("passive", ("passive",), "passive"),
    "B": ("active", ("passive", "skyhook_active_c20"), "passive"),
    "C": ("active", ("passive", "skyhook_active_c20"), "skyhook_active_c20"),
}


def start_graph(nodes, monkeypatch, domain: int, graph: str):
    """Start one graph in `domain`; returns (probe, plant, mux)."""
    hardware, controllers, active = GRAPHS[graph]
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))  # inherited by the processes and the probe
    probe = TestNode(f"closed_loop_probe_{graph}")
    progress = probe.node.create_publisher(Clock, names.RECORDER_PROGRESS, qos.EVENTS)
    probe.received[names.STATE] = []

    def store(msg):  # runs in the probe's executor thread
        probe.received[names.STATE].append(msg)
        progress.publish(Clock(clock=msg.header.stamp))

    probe.node.create_subscription(JointState, names.STATE, store, qos.STREAM)
    # The plant waits for the state subscriptions of every controller, the mux and the probe,
    # so none misses state 0.
    plant = nodes.start("plant_node", params={**SIM, "hardware_front": hardware,
                                              "duration": DURATION, "step_timeout": 10.0,
                                              "startup_timeout": 120.0,
                                              "state_subscribers": len(controllers) + 2,
                                              "wait_for_recorder": True})
    nodes.start("road_rig_node", params={**SIM, "scenario": "less", "seed": 3})
    procs = [nodes.start(EXE[c], params={**SIM, "preset": c}) for c in controllers]
    topics = [names.controller_command_topic(c) for c in controllers]
    assert wait_for(lambda: all(probe.node.count_publishers(t) for t in topics), 60.0), [
        nodes.output(p)[-1000:] for p in procs]
    mux = nodes.start("damper_mux", params={
        **SIM, "controllers": f"[{', '.join(controllers)}]", "initial": active,
        "fallback": "passive", "command_timeout": 5.0})
    return probe, plant, mux


def heave_velocity_rms(probe) -> tuple[float, int]:
    """r.m.s. of the cab CoG heave velocity (eq 2.37) over the states the probe saw, m/s."""
    P = CabGeometry.from_vehicle().modal_estimator()
    up = np.array([msgs.read_joint_state(m, names.STATE_NAMES, ("velocity",))["velocity"][:4]
                   for m in probe.messages(names.STATE)])
    return float(np.sqrt(np.mean((up @ P[0]) ** 2))), len(up)


def test_passive_benchmark_and_active_skyhook_lowers_heave_velocity(nodes, monkeypatch,
                                                                     ros_domain):
    runs, claims = {}, [DomainClaim() for _ in list(GRAPHS)[1:]]  # A runs in ros_domain
    domains = [ros_domain, *(c.domain for c in claims)]
    try:
        for domain, graph in zip(domains, GRAPHS, strict=True):
            runs[graph] = start_graph(nodes, monkeypatch, domain, graph)
        rms = {}
        for graph, (probe, plant, mux) in runs.items():
            plant.wait(120)
            log = nodes.output(plant)
            assert plant.returncode == 0, log[-2000:]
            # every step under command, no starvation, nothing held: no warning at all
            assert "[WARN]" not in log and "[ERROR]" not in log, log[-3000:]
            assert "falling back" not in nodes.output(mux), nodes.output(mux)[-2000:]
            value, n = heave_velocity_rms(probe)
            assert n == round(DURATION / names.DT) + 1, n  # the probe stored every state
            rms[graph] = value
    finally:
        for probe, _, _ in runs.values():
            probe.close()
        nodes.stop_all()
        for claim in claims:
            claim.release()
    print(f"heave velocity r.m.s. over {DURATION} s of `less`: passive hardware {rms['A']:.4f}, "
          f"active + passive law {rms['B']:.4f}, active + skyhook_active_c20 {rms['C']:.4f} m/s")
    assert rms["A"] > 1e-3  # the road excites the cab
    assert abs(rms["B"] - rms["A"]) < 0.1 * rms["A"]  # the benchmark, through a 15 Hz actuator
    assert rms["C"] < 0.9 * rms["B"]
