"""comfort_monitor_node: the running ISO 2631-1 comfort values of the cab, live.

Subscribes the B-pillar IMU (sensor_msgs/Imu linear_acceleration), weights x/y with Wd and z
with Wk causally (`metrics_live.LiveComfort`) and publishes once per `period_s` of IMU time
(the header stamps: 1 Hz in realtime, faster than wall time in a fast lockstep run):

  /cab/comfort/aw         geometry_msgs/Vector3Stamped  weighted r.m.s. x, y, z since start, m/s2
  /cab/comfort/av         std_msgs/Float64              vibration total value since start, m/s2
  /cab/comfort/aw_window  geometry_msgs/Vector3Stamped  the same over the last `window_s`
  /cab/comfort/av_window  std_msgs/Float64

The Vector3Stamped stamp is the IMU time of the newest weighted sample (the newest sample's
stamp minus the filter delay of 160 ms). /diagnostics carries the values, the ISO 2631-1
Annex C comfort reaction of av and the counts of rejected samples (NaN/inf, stamps that do not
increase).
"""

import math

from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from cabrig_common import names, qos
from cabrig_common.diagnostics import OK, WARN, Diagnostics
from cabrig_common.msgs import from_ns, to_ns
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import Param, ParamSet, duration, in_range
from cabrig_common.plausibility import ClockGate, Implausible

from .iso2631 import comfort_label
from .metrics_live import LiveComfort
from .recorder import FUTURE_S

TOPIC_AW = "/cab/comfort/aw"
TOPIC_AV = "/cab/comfort/av"
TOPIC_AW_WINDOW = "/cab/comfort/aw_window"
TOPIC_AV_WINDOW = "/cab/comfort/av_window"
# reliable like qos.STREAM, but 5 s of samples deep: a monitor that falls behind on a loaded
# machine catches up instead of losing samples (a lost sample is counted as a gap)
IMU_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

HELP = """\
comfort_monitor_node: live ISO 2631-1 comfort values (aw x/y/z, av) of the cab.

usage: comfort_monitor_node [--ros-args -p imu_topic:=/cab/imu/b_pillar -p window_s:=10.0 ...]

publishes every period_s of IMU time:
  /cab/comfort/aw, /cab/comfort/aw_window   geometry_msgs/Vector3Stamped (m/s2)
  /cab/comfort/av, /cab/comfort/av_window   std_msgs/Float64 (m/s2)
values since the first sample and over the last window_s; weighting Wd (x, y), Wk (z),
causal (160 ms delay), for IMU samples at sample_rate_hz.

parameters:
  imu_topic       sensor_msgs/Imu to evaluate (default /cab/imu/b_pillar)
  sample_rate_hz  IMU sample rate the weighting is built for (default 400)
  window_s        length of the recent window, s (default 10)
  period_s        publication period in IMU time, s (default 1)
"""


class ComfortMonitorNode(CabrigNode):
    def __init__(self):
        super().__init__("comfort_monitor")
        self.params = ParamSet(self, [
            Param("imu_topic", names.IMU_B_PILLAR, "sensor_msgs/Imu topic to evaluate",
                  read_only=True),
            Param("sample_rate_hz", float(names.RATE_HZ),
                  "IMU sample rate the weighting filters are built for, Hz", in_range(1.0, 1e5),
                  read_only=True),
            Param("window_s", 10.0, "length of the recent window, s", duration(3600.0, 1e-3),
                  read_only=True),
            Param("period_s", 1.0, "publication period in IMU time, s", duration(3600.0, 1e-3)),
        ])
        p = self.params.values
        self.fs = p["sample_rate_hz"]
        self.live = LiveComfort(self.fs, p["window_s"], block=max(1, int(self.fs)))
        self.diag = Diagnostics(self)
        self.pub_aw = self.create_publisher(Vector3Stamped, TOPIC_AW, qos.EVENTS)
        self.pub_av = self.create_publisher(Float64, TOPIC_AV, qos.EVENTS)
        self.pub_aw_win = self.create_publisher(Vector3Stamped, TOPIC_AW_WINDOW, qos.EVENTS)
        self.pub_av_win = self.create_publisher(Float64, TOPIC_AV_WINDOW, qos.EVENTS)
        self.create_subscription(Imu, p["imu_topic"], self._on_imu, IMU_QOS)
        self.last_ns = None
        # issue 14: a stamp far ahead of the node's clock would make every later sample "old"
        self._gate = ClockGate(FUTURE_S, bool(self.get_parameter("use_sim_time").value))
        self.next_pub_ns = None
        self.frame_id = ""
        self.diag.status(OK, f"waiting for {p['imu_topic']}")

    def _on_imu(self, msg: Imu):
        t = to_ns(msg.header.stamp)
        a = msg.linear_acceleration
        acc = (a.x, a.y, a.z)
        if not all(math.isfinite(v) for v in acc):
            self.diag.count("rejected_nan")
            self.diag.problem(WARN, f"NaN/inf acceleration at {t * 1e-9:.4f} s ignored")
            return
        try:
            self._gate.check(t, self.get_clock().now().nanoseconds)
        except Implausible as exc:
            self.diag.count(f"rejected_stamp.{exc.reason}")
            if exc.reason != "duplicate":
                self.diag.problem(WARN, f"implausible IMU stamp ({exc}); sample ignored")
                return
        if self.last_ns is not None and t <= self.last_ns:
            self.diag.count("rejected_stamp")
            self.diag.problem(WARN, f"stamp {t * 1e-9:.4f} s not after {self.last_ns * 1e-9:.4f}"
                              " s; sample ignored")
            return
        if self.last_ns is not None and t - self.last_ns > 1.5e9 / self.fs:
            self.diag.count("gaps")
        self.last_ns = t
        self.frame_id = msg.header.frame_id
        if self.next_pub_ns is None:
            self.next_pub_ns = t + round(self.params.values["period_s"] * 1e9)
        self.live.push(t, acc)
        if t >= self.next_pub_ns:
            self.next_pub_ns += round(self.params.values["period_s"] * 1e9)
            self._publish()

    def _publish(self):
        self.live.flush()
        v = self.live.values()
        if v is None:
            return
        stamp = from_ns(v["stamp_ns"])
        for pub, aw in ((self.pub_aw, v["aw"]), (self.pub_aw_win, v["aw_window"])):
            msg = Vector3Stamped()
            msg.header.stamp = stamp
            msg.header.frame_id = self.frame_id
            msg.vector.x, msg.vector.y, msg.vector.z = aw["x"], aw["y"], aw["z"]
            pub.publish(msg)
        self.pub_av.publish(Float64(data=v["av"]))
        self.pub_av_win.publish(Float64(data=v["av_window"]))
        for key, value in (("aw_x", v["aw"]["x"]), ("aw_y", v["aw"]["y"]), ("aw_z", v["aw"]["z"]),
                           ("av", v["av"]), ("av_window", v["av_window"])):
            self.diag.set(key, f"{value:.4f}")
        self.diag.set("samples", self.live.samples)
        if self.diag.level == OK:
            self.diag.status(OK, f"av {v['av']:.3f} m/s2: {comfort_label(v['av'])}")


main = main_for(ComfortMonitorNode, HELP)
