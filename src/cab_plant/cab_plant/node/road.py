"""The road samples plant_node has received (lockstep): by step index, posts and steering apart.

The road rig publishes `/road/posts` and `/driver/steering` stamped k * DT_NS, a bounded number
of steps ahead of the plant. A step from t_k to t_k+1 needs both samples at k and k+1.
"""

import numpy as np

from cab_plant.truck import RoadInput
from cabrig_common import plausibility


def road_input(z, zdot, steering: float) -> RoadInput:
    """The model's RoadInput of received values (float sequences; arrays for the model)."""
    return RoadInput(z=np.array(z), zdot=np.array(zdot), steering=steering)


class RoadBuffer:
    """Posts (z, zdot of the four wheels, as received) and steering angle by step index k."""

    def __init__(self):
        self._posts: dict[int, tuple] = {}
        self._steering: dict[int, float] = {}

    @staticmethod
    def step_of(stamp_ns: int) -> int | None:
        """The step index of a stamp, or None when it is not on the k * DT_NS grid (or beyond
        cabrig_common.plausibility's horizon)."""
        try:
            return plausibility.step_of(stamp_ns)
        except plausibility.Implausible:
            return None

    def add_posts(self, k: int, z, zdot) -> None:
        self._posts[k] = (z, zdot)

    def add_steering(self, k: int, angle: float) -> None:
        self._steering[k] = angle

    def has_sample(self, posts: bool, k: int) -> bool:
        """Whether the posts (or the steering) sample of step k has come."""
        return k in (self._posts if posts else self._steering)

    def has(self, k: int) -> bool:
        return k in self._posts and k in self._steering

    def missing(self, k: int) -> list[str]:
        """Which samples of step k have not come (for messages)."""
        return [n for n, d in (("posts", self._posts), ("steering", self._steering)) if k not in d]

    def get(self, k: int) -> RoadInput | None:
        """The road input at step k, or None while a part of it is missing."""
        if not self.has(k):
            return None
        return road_input(*self._posts[k], self._steering[k])

    def discard(self, k: int) -> None:
        """Forget the samples of step k (used; the node refuses samples older than its step)."""
        self._posts.pop(k, None)
        self._steering.pop(k, None)
