"""The options of one graph run (`scripts/rig.sh`, `python -m cabrig_study.launch`).

`parse(argv)` checks every option against the real packages (controller presets of
cab_controller, scenarios of road_rig, hardware and configuration names) and returns a `RunSpec`;
it raises `RigArgError` listing every problem at once, before anything starts.
"""

import math
from dataclasses import dataclass
from pathlib import Path

from cab_controller.presets import PRESETS
from cabrig_common.plausibility import HORIZON_S
from cabrig_common.rtsched import MAX_PRIORITY, refusal

PROG = "rig.sh"
HARDWARE = ("active", "semi_active", "active_ideal", "semi_active_ideal", "passive",
            "passive_linear")
CONFIGURATIONS = ("rig", "driving")   # cab_plant.params.CONFIGURATIONS (no cab_plant import here)
DEFAULT_STEP_TIMEOUT = 5.0            # s wall, lockstep (see --help)

USAGE = """\
usage: scripts/rig.sh --scenario S --controller NAME [--controller NAME ...] --bag DIR [options]

Starts the cabrig node graph for one run, each node as its own process (`ros2 run <pkg> <exe>`
where a ros2 CLI with the cabrig packages exists, the console scripts otherwise): the damper
mux (hosting the controller node of each --controller in its process, hot standby behind it:
one topic hop fewer per step), the road rig, controller_select (with --switch) and last the
plant, in lockstep with the bag recorder composed into its process (cabrig_study's
plant_with_recorder: the plant's messages reach the recorder without a process hop); in
realtime with the mux (and its controllers) composed into the plant's process instead
(plant_with_mux: the loop without a process hop) and the recorder its own process, started
first. Records every topic to the bag DIR, follows
the run's progress
on /diagnostics, stops every process it started (also on Ctrl-C / SIGTERM) and exits 0 when
the run completed (the plant finished --duration and the recorder closed the bag). Hot
standby with --standalone-controllers: a controller (not the fallback) that dies while the
fallback runs is an event, listed with its time at the end and in DIR/logs/events.log; a dead
plant, mux, recorder, road rig or fallback fails the run.

required:
  --scenario S          road scenario: less, badly, iso_A..iso_H, long_dip, bump, pothole,
                        lane_change_1s, lane_change_3s, sweep
  --controller NAME     controller preset (passive, skyhook_active_c20, skyhook_semi_c5,
                        modal_active_h100_r50_p100, lqr_q10, ...); repeat for hot standby
  --bag DIR             bag directory to create (must not exist); node logs go to DIR/logs/

options:
  --select NAME         controller active from the start (default: the first --controller)
  --switch T:NAME       select NAME at sim time T s (repeatable), e.g. --switch 5.0:lqr_q10
  --fallback NAME       controller the mux uses when the active one falls silent (one of the
                        --controller options; default passive if given, else the first one)
  --duration S          simulated seconds (default: the scenario's, e.g. 20 for less/badly)
  --seed N              road seed (default: the road rig's)
  --speed V             truck speed, m/s (default: the scenario's, 19.44 = 70 km/h)
  --hardware H          damper hardware at every corner: active, semi_active (realistic),
                        active_ideal, semi_active_ideal (the thesis's ideal ones), passive or
                        passive_linear (default: what the controllers need: active if any
                        is active, else semi_active if any is, else passive)
  --hardware-front H, --hardware-rear H   the same per axle of the cab
  --configuration C     vehicle configuration: rig (four-post rig, fifth-wheel ballast) or
                        driving (the semitrailer's share rolling with the tractor); default:
                        driving for the lane changes, rig for every other scenario
  --params-file FILE    ROS parameters YAML passed to every node (vehicle overrides)
  --realtime            wall-clock run (400 Hz timers) instead of lockstep sim time
  --rt-priority N       with --realtime: the plant, the mux (with its hosted controllers),
                        the road rig and standalone controllers under SCHED_FIFO priority N
                        (1..98; the recorder keeps the normal scheduler); refused before the
                        start where the OS does not allow it (needs root, CAP_SYS_NICE or
                        `ulimit -r N`)
  --standalone-controllers  each controller node its own process (as an external controller
                        runs; a killed one is a hot-standby event) instead of hosted in the
                        mux's process; the same numbers
  --standalone-recorder  lockstep: bag_recorder_node its own process, started first and
                        stopped last (a dead plant then leaves a closed bag), instead of
                        composed with the plant; the same bag (realtime: always)
  --standalone-mux      realtime: damper_mux (with its hosted controllers) its own process
                        instead of composed with the plant (the default, cabrig_study's
                        plant_with_mux: the loop's command comes back without a process hop);
                        in lockstep the mux always has its own process (plant and mux then
                        use both cores)
  --step-timeout S      lockstep: wall s the plant waits for a step's command before the
                        dampers go fail-safe (plant step_timeout; the mux's command_timeout is
                        half of it); default 5, longer than the nodes' own 1 s so that a loaded
                        machine slows a run down instead of changing its result
  --timeout S           give up (exit 1) after S wall seconds (default 120 + 20 x duration)
  --quiet               no progress line
  -h, --help            this help

environment: ROS_DOMAIN_ID (default 0); CABRIG_DDS_PROFILE (default loopback: every socket on
127.0.0.1; none to spread nodes over machines, see README); ROS_AUTOMATIC_DISCOVERY_RANGE.
exit status: 0 run completed, 1 run failed (see DIR/logs/), 2 invalid options, 130 interrupted.
"""

# option -> RunSpec field; value options and flags
VALUED = ("--scenario", "--controller", "--select", "--fallback", "--switch", "--duration",
          "--seed", "--speed", "--hardware", "--hardware-front", "--hardware-rear", "--bag",
          "--params-file", "--configuration", "--timeout", "--step-timeout", "--rt-priority")
REPEATED = ("--controller", "--switch")
FLAGS = ("--realtime", "--quiet", "--standalone-controllers", "--standalone-recorder",
         "--standalone-mux")


class RigArgError(ValueError):
    """An option of rig.sh is invalid (the message has one problem per line)."""


class HelpRequested(Exception):
    """-h / --help was given."""


@dataclass(frozen=True)
class RunSpec:
    """One validated graph run."""

    scenario: str
    controllers: tuple[str, ...]
    select: str
    fallback: str
    schedule: tuple[tuple[float, str], ...]   # (sim time s, preset), sorted
    duration: float                           # s of sim time
    seed: int | None
    speed: float | None                       # m/s
    hw_front: str
    hw_rear: str
    configuration: str
    bag: Path
    params_file: Path | None = None
    realtime: bool = False
    step_timeout: float = DEFAULT_STEP_TIMEOUT   # s wall (lockstep)
    timeout: float = 0.0                         # s wall for the whole run
    quiet: bool = False
    standalone: bool = False                     # controllers as processes, not hosted
    standalone_recorder: bool = False            # the recorder a process, not with the plant
    standalone_mux: bool = False                 # realtime: the mux a process, not with it
    rt_priority: int = 0                         # SCHED_FIFO priority of the loop (0: none)

    @property
    def executables(self) -> tuple[str, ...]:
        """The controller executable of each --controller (by the preset's family)."""
        return tuple(f"{PRESETS[c].family}_controller" for c in self.controllers)


def parse_switch(text: str) -> tuple[float, str]:
    """`T:NAME` -> (T in s of sim time, NAME); RigArgError on anything else."""
    t, sep, name = text.partition(":")
    try:
        time_s = float(t)
    except ValueError:
        time_s = math.nan
    if not sep or not name or not math.isfinite(time_s) or time_s < 0:
        raise RigArgError(f"--switch {text!r}: expected T:NAME with T >= 0 in s, e.g. 5.0:lqr_q10")
    return time_s, name


def default_hardware(controllers) -> str:
    """The most capable hardware any of the controllers needs: active if any is an active
    preset, else the realistic semi_active valve if any is semi-active, else passive."""
    presets = [PRESETS[c] for c in controllers]
    if any(p.family != "passive" and not p.semi_active for p in presets):
        return "active"
    return "semi_active" if any(p.semi_active for p in presets) else "passive"


MAX_SPEED = 100.0      # m/s, the plant's and the road rig's limit
MAX_SEED = 2**63 - 1


def _positive(value, what, hi: float = HORIZON_S, unit: str = "") -> float:
    """A number in (0, hi] (the nodes' own limits: durations up to the plausibility horizon)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or v <= 0:
        raise RigArgError(f"{what} must be a positive number{unit}, got {value!r}")
    if v > hi:
        raise RigArgError(f"{what} must be at most {hi:g}{unit and ' s'}, got {value!r}")
    return v


def split(argv) -> dict:
    """Command line -> {option: value | [values] | True}; RigArgError on the first
    malformed option (as the shell parser of rig.sh did), HelpRequested for -h/--help."""
    opts: dict = {}
    args = list(argv)
    while args:
        opt = args.pop(0)
        if opt.startswith("--") and "=" in opt:
            opt, value = opt.split("=", 1)
            args.insert(0, value)
        if opt in ("-h", "--help"):
            raise HelpRequested
        if opt in FLAGS:
            opts[opt] = True
            continue
        if opt not in VALUED:
            raise RigArgError(f"unknown option '{opt}' (see --help)")
        if not args or args[0].startswith("--"):
            raise RigArgError(f"{opt} needs a value (see --help)")
        value = args.pop(0)
        if opt in ("--timeout", "--step-timeout"):
            _positive(value, opt, unit=" of seconds")
        if opt in REPEATED:
            opts.setdefault(opt, []).append(value)
        else:
            opts[opt] = value
    return opts


def check(o: dict, scenarios: dict) -> RunSpec:
    """The validated run; RigArgError naming every problem at once. `scenarios`: name ->
    default duration (s)."""
    problems = []

    def guard(fn, *args):
        try:
            return fn(*args)
        except RigArgError as exc:
            problems.append(str(exc))
            return None

    scenario = o.get("--scenario")
    if not scenario:
        problems.append("--scenario is required")
    elif scenario not in scenarios:
        problems.append(f"unknown scenario {scenario!r}; valid: {', '.join(scenarios)}")
    controllers = o.get("--controller", [])
    if not controllers:
        problems.append("at least one --controller NAME is required")
    for c in controllers:
        if c not in PRESETS:
            problems.append(f"unknown controller preset {c!r}; valid: {', '.join(PRESETS)}")
    if len(set(controllers)) != len(controllers):
        problems.append("each --controller may be given once")
    select = o.get("--select") or (controllers[0] if controllers else None)
    if o.get("--select") and select not in controllers:
        problems.append(f"--select {select!r} is not one of the --controller options")
    fallback = o.get("--fallback")
    if fallback and fallback not in controllers:
        problems.append(f"--fallback {fallback!r} is not one of the --controller options")
    fallback = fallback or ("passive" if "passive" in controllers else select)
    switches = [s for s in (guard(parse_switch, x) for x in o.get("--switch", [])) if s]
    for t, name in switches:
        if name not in controllers:
            problems.append(f"--switch {t:g}:{name}: {name!r} is not a --controller")
    duration = None
    if "--duration" in o:
        duration = guard(_positive, o["--duration"], "--duration")
    elif scenario in scenarios:
        duration = scenarios[scenario]
    for t, _ in switches:
        if duration is not None and t >= duration:
            problems.append(f"--switch at {t:g} s is not before the end ({duration:g} s)")
    speed = guard(_positive, o["--speed"], "--speed", MAX_SPEED) if "--speed" in o else None
    seed = o.get("--seed")
    if seed is not None and not (seed.isdigit() and int(seed) <= MAX_SEED):
        problems.append(f"--seed must be an integer in 0 .. {MAX_SEED}, got {seed!r}")
    hw = {}
    for side in ("front", "rear"):
        h = o.get(f"--hardware-{side}") or o.get("--hardware")
        if h is not None and h not in HARDWARE:
            problems.append(f"unknown hardware {h!r}; valid: {', '.join(HARDWARE)}")
        hw[side] = h
    configuration = o.get("--configuration")
    if configuration is not None and configuration not in CONFIGURATIONS:
        problems.append(f"unknown vehicle configuration {configuration!r}; valid: "
                        + ", ".join(CONFIGURATIONS))
    params_file = o.get("--params-file")
    if params_file and not Path(params_file).is_file():
        problems.append(f"--params-file {params_file!r} does not exist")
    if "--standalone-mux" in o and "--realtime" not in o:
        problems.append("--standalone-mux needs --realtime (in lockstep the mux always runs in "
                        "a process of its own)")
    rt_priority = o.get("--rt-priority")
    if rt_priority is not None:
        if "--realtime" not in o:
            problems.append("--rt-priority needs --realtime (lockstep runs wait for each other "
                            "anyway)")
        elif not rt_priority.isdigit():
            problems.append(f"--rt-priority must be an integer in 1 .. {MAX_PRIORITY}, got "
                            f"{rt_priority!r}")
        elif why := refusal(int(rt_priority)):
            problems.append(f"--rt-priority {rt_priority}: {why}")
    bag = o.get("--bag")
    if not bag:
        problems.append("--bag DIR is required")
    elif Path(bag).exists():
        problems.append(f"bag directory {bag!r} already exists (choose a new one)")
    elif not Path(bag).resolve().parent.is_dir():
        problems.append(f"the parent directory of --bag {bag!r} does not exist")
    if problems:
        raise RigArgError("\n".join(problems))
    auto_hw = default_hardware(controllers)
    return RunSpec(
        scenario=scenario, controllers=tuple(controllers), select=select, fallback=fallback,
        schedule=tuple(sorted(switches)), duration=duration,
        seed=int(seed) if seed is not None else None, speed=speed,
        hw_front=hw["front"] or auto_hw, hw_rear=hw["rear"] or auto_hw,
        configuration=configuration or default_configuration(scenario),
        bag=Path(bag).resolve(),
        params_file=Path(params_file).resolve() if params_file else None,
        realtime="--realtime" in o,
        step_timeout=float(o.get("--step-timeout", DEFAULT_STEP_TIMEOUT)),
        timeout=float(o["--timeout"]) if "--timeout" in o else 120.0 + 20.0 * duration,
        quiet="--quiet" in o, standalone="--standalone-controllers" in o,
        standalone_recorder="--standalone-recorder" in o, standalone_mux="--standalone-mux" in o,
        rt_priority=int(rt_priority) if rt_priority and rt_priority.isdigit() else 0)


def scenario_durations() -> dict:
    """Scenario name -> its default duration (s of sim time), from road_rig."""
    from road_rig.scenarios import SCENARIOS

    return {name: s.default_duration for name, s in SCENARIOS.items()}


def default_configuration(scenario: str) -> str:
    """The vehicle configuration a scenario runs on: `driving` for the lane changes (the
    semitrailer's share rolling with the tractor), `rig` (four-post rig, fifth-wheel ballast)
    for every other scenario."""
    from road_rig.scenarios import SCENARIOS

    return "driving" if SCENARIOS[scenario].kind == "lane_change" else "rig"


def parse(argv) -> RunSpec:
    """Command line -> RunSpec (RigArgError, HelpRequested)."""
    return check(split(argv), scenario_durations())
