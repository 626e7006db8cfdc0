"""A ROS node in a context of its own, spun in a daemon thread.

For processes that watch a graph without being one of its nodes (the launcher's progress
follower, benchmark probes, tests): several can live in one process, each on its own ROS
domain. `close()` shuts the context down and ends the thread.
"""

import threading


class BackgroundNode:
    """`self.node` (an rclpy Node) spinning in a thread; `domain_id` None = ROS_DOMAIN_ID."""

    def __init__(self, name: str, domain_id: int | None = None, **node_kwargs):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from .dds import apply_network_defaults

        apply_network_defaults()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context, **node_kwargs)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=name, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # the context was shut down while spinning
                return

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(2.0)
