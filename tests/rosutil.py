"""A test-side ROS node in the test process: publish, collect, spin in the background."""

import threading

from cabrig_common.background import BackgroundNode


class TestNode(BackgroundNode):
    """A node with its own context, spun in a background thread; `close()` ends it."""

    def __init__(self, name: str = "cabrig_test"):
        self._lock = threading.Lock()
        self.received: dict[str, list] = {}
        super().__init__(name)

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
