"""rig_monitor: prints the sim time a run has reached, from the plant's /diagnostics (1 Hz).

Started by scripts/rig.sh as `python -m cabrig_study.monitor --ros-args -p duration:=20`;
prints `rig.sh: t = 5.00 / 20 s sim (2.9x real time), 4 s wall` once a second while the plant
reports progress. Cheap: it only takes the nodes' 1 Hz diagnostics.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray

from cabrig_common import names, qos
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import Param, ParamSet, non_negative

HELP = """rig_monitor: print a run's progress (sim time reached) from the plant's /diagnostics.

usage: python -m cabrig_study.monitor [--ros-args -p duration:=S -p plant:=plant_node]
  duration  s of sim time the run lasts (shown as the target; 0 = unknown)
  plant     node name of the plant (default plant_node)"""


class Monitor(CabrigNode):
    def __init__(self):
        super().__init__("rig_monitor")
        self.p = ParamSet(self, [
            Param("duration", 0.0, "s of sim time of the run", non_negative, read_only=True),
            Param("plant", "plant_node", "node name of the plant", read_only=True),
        ]).values
        self._t0 = time.monotonic()
        self.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.EVENTS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name != self.p["plant"]:
                continue
            v = {kv.key: kv.value for kv in status.values}
            if "sim_time_s" not in v:
                continue
            rate = f" ({v['x_real_time']}x real time)" if "x_real_time" in v else ""
            target = f" / {self.p['duration']:g}" if self.p["duration"] else ""
            print(f"rig.sh: t = {float(v['sim_time_s']):.2f}{target} s sim{rate}, "
                  f"{time.monotonic() - self._t0:.0f} s wall", flush=True)


main = main_for(Monitor, HELP)

if __name__ == "__main__":
    main()
