"""Nodes composed into the plant's process (issue 15): `plant_with_recorder` (rig.sh's lockstep
default) and `plant_with_mux` (its realtime default).

As rosbag2's recorder and ros2_control's controller manager are nodes that share a process with
the nodes they serve (a component container; gz_ros2_control runs the controller manager
inside the simulator), these executables run cab_plant's `PlantNode` with companions, spun by
one executor. Every node is the node as it is (its name, topics, parameters and /diagnostics);
each still subscribes to what it takes, so it also takes what another publisher sends on those
topics. What changes is the cost: the plant's messages reach a companion inside the process
(Fast DDS intra-process delivery), not through shared memory and another process's wake-up
(docs/study.md measures both).

- plant_with_recorder: comfort_eval's `BagRecorderNode`. The plant ends the run; the recorder
  then stores what is still in flight (at most `recorder_node.DRAIN_MAX`) and closes the bag. A
  stop signal does the same; a second one closes at once. A killed process leaves the bag
  unclosed, as a killed recorder does: `comfort_eval repair DIR`.
- plant_with_mux: cab_controller's `MuxNode` with the controller nodes it hosts. The 400 Hz
  loop (state -> the active controller's law -> the damper command) then runs without a
  process hop: in realtime the command comes back within the plant's process instead of
  through two deliveries between processes. A killed process ends plant and mux together.
"""

from cab_controller.mux_node import HELP as MUX_HELP
from cab_controller.mux_node import MuxNode
from cab_plant.node.main import PlantNode
from cab_plant.node.params import HELP as PLANT_HELP
from cabrig_common.node_runner import main_for
from comfort_eval.recorder_node import HELP as RECORDER_HELP
from comfort_eval.recorder_node import BagRecorderNode

USAGE = """\
{exe}: plant_node and {other} in one process (cabrig_study.compose).

usage: {exe} [--help] [--ros-args -p NAME:=VALUE ... --params-file FILE]

Every -p applies to every node of the process; each takes the parameters it declares.
{shared}A params file addresses them by node name ({names}).

{plant}

{companion}"""

RECORDER_USAGE = USAGE.format(
    exe="plant_with_recorder", other="bag_recorder_node", shared="",
    names="plant_node, bag_recorder", plant=PLANT_HELP, companion=RECORDER_HELP)
MUX_USAGE = USAGE.format(
    exe="plant_with_mux", other="damper_mux (with its hosted controllers)",
    shared="Both declare mode and stale_after; they mean the same in both (a stale command).\n",
    names="plant_node, damper_mux, the hosted controllers' presets", plant=PLANT_HELP,
    companion=MUX_HELP)


def _compose(*companions) -> PlantNode:
    """The plant node with the companions built by `companions` (the plant first: a
    configuration it refuses builds nothing else, e.g. no bag directory)."""
    plant = PlantNode()
    try:
        for make in companions:
            node = make(plant)
            plant.companions += [node, *node.companions]
    except BaseException:
        for node in (*plant.companions, plant):
            node.destroy_node()
        raise
    return plant


def with_recorder() -> PlantNode:
    return _compose(lambda plant: BagRecorderNode(host=plant))


def with_mux() -> PlantNode:
    return _compose(lambda plant: MuxNode())


main = main_for(with_recorder, RECORDER_USAGE)
mux_main = main_for(with_mux, MUX_USAGE)
