"""The node processes of one graph run: which executables, in which order, with which ROS
arguments (docs/study.md has the table). Pure: no process is started here."""

from dataclasses import dataclass, replace

from cabrig_common import names

from .options import RunSpec

# the recorder announces its progress (which lets the plant start) only once these publishers
# exist and are matched, so that it records every message from step 0 (every controller's too)
RECORDER_WAITS_FOR = (names.STATE, names.ROAD_POSTS, names.STEERING, names.DAMPER_COMMAND)


@dataclass(frozen=True)
class NodeCommand:
    label: str          # log file name and the name in messages (a controller: its preset)
    package: str
    executable: str
    ros_args: tuple[str, ...]
    rt_priority: int = 0   # SCHED_FIFO priority of its process (0: the normal scheduler)

    def argv(self, use_ros2: bool) -> list[str]:
        """The command line: `ros2 run <pkg> <exe> ...` or the console script."""
        head = ["ros2", "run", self.package, self.executable] if use_ros2 else [self.executable]
        return [*head, "--ros-args", *self.ros_args]


def _p(name: str, value) -> tuple[str, str]:
    return "-p", f"{name}:={value}"


def _ros_list(items) -> str:
    """['a', 'b'] as a ROS string-array literal."""
    return "[" + ", ".join(f"'{x}'" for x in items) + "]"


def commands(spec: RunSpec) -> list[NodeCommand]:
    """Start order: the recorder (standalone) and the mux before the plant steps; the plant
    last (it waits for the recorder's progress and a damper command publisher, then for the
    road samples). In lockstep the recorder is composed into the plant's process
    (cabrig_study.compose; not with --standalone-recorder): the plant's command line then
    carries the recorder's parameters (their names differ from the plant's). In realtime it
    keeps a process of its own (in the plant's it holds up the 400 Hz timer), and the mux with
    its hosted controllers is composed into the plant's process instead (not with
    --standalone-mux): the plant's command line carries the mux's parameters (docs/study.md)."""
    mode = "realtime" if spec.realtime else "lockstep"
    common = (*_p("mode", mode), *_p("use_sim_time", str(not spec.realtime).lower()))
    if spec.params_file:
        common += ("--params-file", str(spec.params_file))
    mux = (*_p("controllers", _ros_list(spec.controllers)), *_p("initial", spec.select),
           *_p("fallback", spec.fallback))
    standalone = spec.controllers if spec.standalone else ()
    if not spec.standalone:   # the controller nodes in the mux's process
        mux += _p("hosted", _ros_list(spec.controllers))
    road = _p("scenario", spec.scenario)
    # Step 0 waits until every standalone controller, the mux and the recorder subscribe to
    # the state.
    plant = (*_p("duration", f"{spec.duration:g}"), *_p("hardware_front", spec.hw_front),
             *_p("hardware_rear", spec.hw_rear), *_p("configuration", spec.configuration),
             *_p("state_subscribers", len(standalone) + 2))
    if spec.seed is not None:
        road += _p("seed", spec.seed)
    if spec.speed is not None:
        road += _p("speed", f"{spec.speed:g}")
        plant += _p("speed", f"{spec.speed:g}")
    if not spec.realtime:
        plant += _p("step_timeout", f"{spec.step_timeout:g}")
        mux += _p("command_timeout", f"{spec.step_timeout / 2:g}")
    plant += _p("wait_for_recorder", str(not spec.realtime).lower())
    waits = (*RECORDER_WAITS_FOR, *map(names.controller_command_topic, spec.controllers))
    if spec.schedule:  # controller_select's publisher too: its first request precedes step 0
        waits += (names.CONTROLLER_SELECT,)
    recorder = (*_p("bag", spec.bag), *_p("wait_for_topics", _ros_list(waits)))
    with_mux = spec.realtime and not spec.standalone_mux
    out = [] if with_mux else [NodeCommand("damper_mux", "cab_controller", "damper_mux",
                                           (*common, *mux))]
    composed = not (spec.standalone_recorder or spec.realtime)
    if not composed:
        out.insert(0, NodeCommand("recorder", "comfort_eval", "bag_recorder_node",
                                  (*common, *recorder)))
    for name, exe in zip(spec.controllers, spec.executables, strict=True):
        if name not in standalone:
            continue
        out.append(NodeCommand(name, "cab_controller", exe,
                               (*common, "-r", f"__node:={name}", *_p("preset", name))))
    out.append(NodeCommand("road_rig", "road_rig", "road_rig_node", (*common, *road)))
    if spec.schedule:
        schedule = [f"{t:g}:{n}" for t, n in spec.schedule]
        out.append(NodeCommand("controller_select", "cab_controller", "controller_select",
                               (*common, *_p("schedule", _ros_list(schedule)),
                                *_p("subscribers", 2))))   # mux + recorder
    if with_mux:
        out.append(NodeCommand("plant", "cabrig_study", "plant_with_mux",
                               (*common, *plant, *mux)))
    elif not composed:
        out.append(NodeCommand("plant", "cab_plant", "plant_node", (*common, *plant)))
    else:
        out.append(NodeCommand("plant", "cabrig_study", "plant_with_recorder",
                               (*common, *plant, *recorder)))
    loop = {"damper_mux", "road_rig", "plant", *standalone}   # the 400 Hz loop's nodes
    return [replace(c, rt_priority=spec.rt_priority) if c.label in loop else c for c in out]


def bag_keeper(cmds: list[NodeCommand]) -> str:
    """The label of the process that holds the bag: stopped last, so that it closes it."""
    return "recorder" if any(c.label == "recorder" for c in cmds) else "plant"
