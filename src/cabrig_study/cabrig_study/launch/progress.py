"""A run's progress from the plant's 1 Hz /diagnostics (sim time reached, x real time).

`Progress(domain_id)` is a ROS participant of its own (cabrig_common.background: a context on
the run's domain, so one process can follow several runs); it only takes /diagnostics, so it
never slows the lockstep chain down.
"""

from cabrig_common.background import BackgroundNode

PLANT = "plant_node"


class Progress(BackgroundNode):
    """The newest sim_time_s / x_real_time the plant reported on `domain_id`."""

    def __init__(self, domain_id: int, plant: str = PLANT):
        from diagnostic_msgs.msg import DiagnosticArray

        from cabrig_common import names, qos

        self.sim_t = 0.0
        self.x_real_time: str | None = None
        self._plant = plant
        super().__init__("rig_progress", domain_id, enable_rosout=False,
                         start_parameter_services=False)
        self.node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag,
                                      qos.EVENTS)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name != self._plant:
                continue
            v = {kv.key: kv.value for kv in status.values}
            if "sim_time_s" in v:
                self.sim_t = float(v["sim_time_s"])
                self.x_real_time = v.get("x_real_time")
