"""plant_node's parameters (validated, with units) and its --help text, built from the same list."""

import textwrap

from cab_plant.hardware import KINDS
from cab_plant.params import CONFIGURATIONS
from cabrig_common.params import Param, duration, in_range, integer, one_of
from cabrig_common.plausibility import HORIZON_S

HARDWARE = KINDS  # passive, passive_linear, semi_active, semi_active_ideal, active, active_ideal
# Sections of the vehicle description the truck model reads (declared as parameters so that
# --params-file overrides them; read at start only).
VEHICLE_PREFIXES = (
    "cab.", "passive_damper.", "hardware.", "chassis.", "frame.", "axle_front.", "axle_rear.",
    "handling.", "sensors.", "driving.",
)


def _hardware_rear(v):
    return None if v == "" else one_of(HARDWARE)(v)


PARAMS = (
    Param("mode", "lockstep", "lockstep (steps when the command for the published state came; "
          "publishes /clock) or realtime (400 Hz wall timer)", one_of(("lockstep", "realtime")),
          read_only=True),
    Param("duration", 0.0, "s, sim time to run; stops after publishing the state at t = duration "
          "and exits 0; 0 = run until stopped", duration(HORIZON_S)),
    Param("hardware_front", "passive", "cab damper hardware of the front corners: "
          + ", ".join(HARDWARE), one_of(HARDWARE), read_only=True),
    Param("hardware_rear", "", "hardware of the rear corners (same choices); empty = as the front",
          _hardware_rear, read_only=True),
    Param("configuration", "rig", "vehicle configuration: rig (the four-post rig with the "
          "fifth-wheel ballast: comfort and obstacle runs) or driving (the semitrailer's "
          "fifth-wheel share rolling with the tractor: lane changes)", one_of(CONFIGURATIONS),
          read_only=True),
    Param("speed", 70 / 3.6, "m/s, forward speed for the handling model (match the road rig's)",
          in_range(0.5, 100.0), read_only=True),
    Param("step_timeout", 1.0, "s (wall), lockstep: wait this long for the command and road "
          "samples of a step, then step with the dampers fail-safe / the road held (reported)",
          duration(3600.0, 1e-3)),
    Param("startup_timeout", 30.0, "s (wall), wait this long for the first road samples, a "
          "command publisher and the state subscribers, then exit 2", duration(3600.0, 0.1)),
    Param("state_subscribers", 1, "matched subscribers of /cab/suspension/state to wait for "
          "before step 0 (every controller, the mux, the recorder), so none misses state 0",
          integer(1, 1000), read_only=True),
    Param("stale_after", 0.01, "s, realtime: a command (by its stamp) or road sample (by arrival) "
          "older than this is stale: dampers fail-safe / road held (reported); a command stamped "
          "further ahead of the wall clock is refused", duration(1.0, 1e-3)),
    Param("wait_for_recorder", False, "lockstep: also wait for a /bag_recorder/progress publisher "
          "and every subscriber of the step's topics to match, and never run more than "
          "recorder_max_lead steps ahead of what it has stored",
          read_only=True),
    Param("recorder_max_lead", 40, "steps, how far the published state may run ahead of the "
          "recorder's progress", integer(1, 100_000)),
    Param("end_grace", 0.5, "s (wall), wait after the last state before exiting",
          duration(60.0)),
    Param("failsafe_after", 4, "invalid commands in a row before the dampers go fail-safe; until "
          "then the last valid command is held", integer(1, 1_000_000)),
    Param("sensor_noise", 0.0, "m/s2, accelerometer white-noise sigma of the truck model (other "
          "signals scaled, see docs/cab_plant.md); 0 = exact", in_range(0.0, 100.0),
          read_only=True),
    Param("sensor_latency_steps", 0, "steps, delay of every published sensor value (stamps stay "
          "current)", integer(0, 10_000), read_only=True),
    Param("seed", 0, "seed of the sensor noise (runs are reproducible)", integer(0, 2**63 - 1),
          read_only=True),
)


def _help() -> str:
    lines = [
        "plant_node: the truck and its cab suspension on a four-post rig (cab_plant).",
        "",
        "usage: plant_node [--help] [--ros-args -p NAME:=VALUE ... --params-file FILE]",
        "",
        "Publishes /cab/suspension/state (400 Hz), /cab/damper/applied, /cab/end_stops, the IMUs",
        "/cab/imu/{b_pillar,floor_front_right,cog}, /chassis/imu/{cog,front_axle}, /diagnostics",
        "and, in lockstep, /clock. Subscribes /cab/damper/command, /road/posts, /driver/steering",
        "and, with wait_for_recorder, /bag_recorder/progress.",
        "",
        "parameters:",
    ]
    for p in PARAMS:
        default = repr(p.default) if isinstance(p.default, str) else p.default
        if p.name == "speed":
            default = f"{p.default:.4f}"
        lines.append(f"  {p.name} (default {default}{', read-only' if p.read_only else ''})")
        lines += textwrap.wrap(p.description, 96, initial_indent="      ",
                               subsequent_indent="      ")
    lines += [
        "  vehicle keys " + " ".join(f"{s}*" for s in VEHICLE_PREFIXES),
        "      the vehicle description (cabrig_common config/vehicle.yaml, units there);",
        "      override with --params-file; read at start only",
        "",
        "Exit status: 0 at the end of duration or on SIGINT/SIGTERM, 2 on an invalid parameter",
        "or a start-up timeout.",
    ]
    return "\n".join(lines)


HELP = _help()
