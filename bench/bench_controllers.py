"""Compute time per step of every control law (microseconds of CPU time, so that time spent
preempted on a loaded machine is not counted): the law alone, the law with a node's handling of
the state (`answer.StateAnswerer`: the state's CDR bytes in, checked, the command's bytes out, as
a standalone or hosted controller does it), and damper_mux's whole handling of one state with
the law and the passive fallback hosted (`--mux`: a real node in this process, not spun; its
three publishes reach no subscriber, so the transport's per-reader cost is not in it).

    python bench/bench_controllers.py [--steps N] [--mux]

The step budget at 400 Hz is 2500 us.
"""

import argparse
import time

import numpy as np

from cab_controller.answer import StateAnswerer
from cab_controller.laws import make_law
from cab_controller.presets import PRESETS
from cabrig_common import names
from cabrig_common.cdr import joint_state_cdr


def per_step_us(fn, inputs) -> float:
    best = float("inf")
    for _ in range(3):  # best of three passes: the least disturbed by other load
        t0 = time.process_time()
        for x in inputs:
            fn(x)
        best = min(best, (time.process_time() - t0) / len(inputs))
    return best * 1e6


def mux_us(preset: str, pos, vel) -> float:
    """damper_mux's CPU for one state (realtime mode), `preset` and passive hosted."""
    import rclpy

    from cab_controller.mux_node import MuxNode
    from cabrig_common.node_runner import apply_network_defaults

    apply_network_defaults()
    hosted = sorted({preset, "passive"})
    rclpy.init(args=["bench", "--ros-args", "--log-level", "warn", "-p", "mode:=realtime",
                     "-p", f"controllers:=[{', '.join(hosted)}]", "-p", f"initial:={preset}",
                     "-p", f"hosted:=[{', '.join(hosted)}]"])
    try:
        node = MuxNode()
        best = float("inf")
        for _ in range(3):
            total = 0
            for p, v in zip(pos, vel, strict=True):  # realtime: stamped now (the clock judges it)
                raw = joint_state_cdr(time.time_ns(), names.STATE_NAMES, position=p, velocity=v)
                t0 = time.thread_time_ns()
                node._on_state(raw)
                total += time.thread_time_ns() - t0
            best = min(best, total / len(pos) / 1e3)
        node.destroy_node()
        return best
    finally:
        rclpy.shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=4000, help="steps per pass (default 4000)")
    ap.add_argument("--mux", action="store_true", help="also damper_mux's handling of a state "
                    "with skyhook_active_c20 and passive hosted (needs rclpy)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    vel = rng.normal(0, 0.15, (args.steps, 8))
    pos = rng.normal(0, 0.01, (args.steps, 8))
    states = [(k * names.DT_NS, joint_state_cdr(k * names.DT_NS, names.STATE_NAMES,
                                                position=p, velocity=v))
              for k, (p, v) in enumerate(zip(pos, vel, strict=True))]
    print(f"{'preset':28s} {'law us/step':>12s} {'answer us/step':>15s}   (CPU time)")
    for name in PRESETS:
        law = make_law(name)
        core = per_step_us(lambda pv, law=law: law.control(pv[1][:4], pv[1][4:],
                                                           pv[0][:4] - pv[0][4:]),
                           list(zip(pos, vel, strict=True)))
        answerer = StateAnswerer(make_law(name), 0.1, sim_time=True)
        full = per_step_us(lambda s, a=answerer: a.answer(s[1], s[0]), states)  # sim clock
        print(f"{name:28s} {core:12.1f} {full:15.1f}")
    if args.mux:
        us = mux_us("skyhook_active_c20", pos, vel)
        print(f"damper_mux, one state, skyhook_active_c20 and passive hosted: {us:.1f} us")
    print(f"(step budget at {names.RATE_HZ} Hz: {names.DT * 1e6:.0f} us; best of 3 passes of "
          f"{args.steps} steps; on a shared machine the figures still vary with its load)")


if __name__ == "__main__":
    main()
