"""plant_with_recorder: plant_node and bag_recorder_node composed into one process (issue 15).

As rosbag2's recorder is a composable node that shares a component container with the nodes it
records, this executable runs cab_plant's `PlantNode` with comfort_eval's `BagRecorderNode`
as its companion, spun by one executor. Both are the nodes as they are (names plant_node and
bag_recorder, their topics, parameters and /diagnostics); the recorder still subscribes to
every topic it records, so it stores what any publisher sends on them, and the plant's
back-pressure on its progress works as between two processes. What changes is the cost: the
plant's nine per-step messages reach the recorder inside the process (Fast DDS intra-process
delivery), not through shared memory and another process's wake-up (docs/study.md measures it).
The plant ends the run; the recorder then stores what is still in flight (at most
`recorder_node.DRAIN_MAX`) and closes the bag. A stop signal does the same; a second one closes
at once. A killed process leaves the bag unclosed, as a killed recorder does:
`comfort_eval repair DIR`.
"""

from cab_plant.node.main import PlantNode
from cab_plant.node.params import HELP as PLANT_HELP
from cabrig_common.node_runner import main_for
from comfort_eval.recorder_node import HELP as RECORDER_HELP
from comfort_eval.recorder_node import BagRecorderNode

HELP = f"""\
plant_with_recorder: plant_node and bag_recorder_node in one process (cabrig_study.compose).

usage: plant_with_recorder [--help] [--ros-args -p NAME:=VALUE ... --params-file FILE]

Every -p applies to both nodes; each takes the parameters it declares (their names differ).
A params file addresses them as plant_node and bag_recorder.

{PLANT_HELP}

{RECORDER_HELP}"""


def compose() -> PlantNode:
    """The plant node with the recorder as its companion (the plant first: a configuration it
    refuses leaves no bag directory behind)."""
    plant = PlantNode()
    try:
        plant.companions.append(BagRecorderNode(host=plant))
    except BaseException:
        plant.destroy_node()
        raise
    return plant


main = main_for(compose, HELP)
