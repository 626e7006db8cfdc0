"""A test-side ROS node in the test process: publish, collect, spin in the background."""

import threading

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


class TestNode:
    """A node with its own context, spun in a background thread; `close()` ends it."""

    def __init__(self, name: str = "cabrig_test"):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self.received: dict[str, list] = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down while spinning
                break

    def collect(self, msg_type, topic: str, qos, raw: bool = False):
        """Subscribe and keep every message of `topic` in `received[topic]`."""
        self.received[topic] = []

        def cb(msg):
            with self._lock:
                self.received[topic].append(msg)

        return self.node.create_subscription(msg_type, topic, cb, qos, raw=raw)

    def messages(self, topic: str) -> list:
        with self._lock:
            return list(self.received.get(topic, []))

    def clear(self, topic: str) -> None:
        """Forget what `topic` has delivered so far."""
        with self._lock:
            self.received[topic] = []

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self._thread.join(2.0)
