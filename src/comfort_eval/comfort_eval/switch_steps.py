"""The step a controller switch took effect, from the commands a bag records (no rclpy).

/cab/controller/active (std_msgs/String) has no stamp: the recorder logs it at its receive
clock, which under load can lag the plant by up to its lead (40 steps). The mux switches on a
step boundary and from that step on /cab/damper/command no longer equals the outgoing
controller's command (the cross-fade's first step already moves towards the new one). So the
switch is placed on the first step, near the logged time, at which the damper command leaves the
outgoing controller's after having followed it: a time every recording of the run agrees on.
"""

import numpy as np

from cabrig_common import names as N

SNAP_S = 0.25  # s searched on either side of the logged time (the recorder's lead is 0.1 s)


def command_topics(topics) -> list[str]:
    """The damper command and the controllers' command topics among `topics`."""
    return [t for t in topics if t == N.DAMPER_COMMAND
            or (t.startswith("/cab/controllers/") and t.endswith("/command"))]


def snap(switches: list, series: dict) -> list:
    """[(t_s, name)] with each switch after the first moved to its step (see above); a switch
    whose commands are not in `series` (topic -> Series with an `effort` column) or that the
    commands do not show keeps its logged time."""
    damper = series.get(N.DAMPER_COMMAND)
    if damper is None or len(switches) < 2:
        return switches
    out = [switches[0]]
    for (t, name), (_, prev) in zip(switches[1:], switches, strict=False):
        old = series.get(N.controller_command_topic(prev))
        out.append((t if old is None else _first_departure(damper, old, t), name))
    return out


def _first_departure(damper, old, t: float) -> float:
    i0, i1 = np.searchsorted(damper.t, [t - SNAP_S, t + SNAP_S + 1e-9])
    dt, d = damper.t[i0:i1], damper.cols["effort"][i0:i1]
    if old.t.size == 0 or dt.size == 0:
        return t
    j = np.minimum(np.searchsorted(old.t, dt), old.t.size - 1)
    same = (old.t[j] == dt) & np.all(d == old.cols["effort"][j], axis=1)
    following = np.flatnonzero(same)
    if following.size == 0:
        return t
    left = np.flatnonzero(~same[following[0]:])
    return t if left.size == 0 else float(dt[following[0] + left[0]])
