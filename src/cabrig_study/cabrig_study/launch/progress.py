"""A run's progress from the plant's 1 Hz /diagnostics (sim time reached, x real time).

`Progress(domain_id)` is a ROS participant of its own (an rclpy context on the run's domain, so
one process can follow several runs) spinning in a daemon thread; it only takes /diagnostics,
so it never slows the lockstep chain down.
"""

import threading

PLANT = "plant_node"


class Progress:
    """The newest sim_time_s / x_real_time the plant reported on `domain_id`."""

    def __init__(self, domain_id: int, plant: str = PLANT):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from cabrig_common import names, qos
        from cabrig_common.dds import apply_network_defaults

        self.sim_t = 0.0
        self.x_real_time: str | None = None
        self._plant = plant
        apply_network_defaults()
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=domain_id)
        self._node = rclpy.create_node("rig_progress", context=self._context,
                                       enable_rosout=False, start_parameter_services=False)
        self._node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag,
                                       qos.EVENTS)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.2)
            except Exception:  # the context was shut down while spinning
                return

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name != self._plant:
                continue
            v = {kv.key: kv.value for kv in status.values}
            if "sim_time_s" in v:
                self.sim_t = float(v["sim_time_s"])
                self.x_real_time = v.get("x_real_time")

    def close(self) -> None:
        self._context.try_shutdown()
        self._thread.join(2.0)
        self._executor.shutdown()
        self._node.destroy_node()
