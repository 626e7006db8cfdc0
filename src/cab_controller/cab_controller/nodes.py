"""The controller nodes: passive_controller, skyhook_controller, modal_skyhook_controller,
lqr_controller (the thesis's laws) and lqg_controller, sh_add_controller, hybrid_controller (the
laws beyond it, cab_controller.beyond). Thin adapters around `laws`: one command per
suspension state, no wall clock. A law that uses the strokes (the height sensors) gets them as
the state's upper minus lower positions.

The preset is chosen at start (`-p preset:=NAME`, a preset of the node's family) and names the
node unless `-r __node:=...` is given, so `skyhook_controller --ros-args -p
preset:=skyhook_active_c20` publishes on /cab/controllers/skyhook_active_c20/command. Every gain
of the family is a ROS parameter (default from the preset), validated at start and live.
"""

import sys

from sensor_msgs.msg import JointState

from cabrig_common import names, qos
from cabrig_common.diagnostics import OK, WARN, Diagnostics
from cabrig_common.node_runner import CabrigNode, run
from cabrig_common.params import ConfigError, Param, ParamSet, in_range, one_of
from cabrig_common.vehicle import declare_vehicle

from .answer import StateAnswerer, Unanswered
from .laws import make_law
from .presets import GAINS, LAYER_GAINS, PRESETS, presets_of

DEFAULT_PRESET = {
    "passive": "passive",
    "skyhook": "skyhook_active_c20",
    "modal_skyhook": "modal_active_h100_r50_p50",
    "lqr": "lqr_q1",
    "lqg": "lqg_active",
    "sh_add": "sh_add_semi",
    "hybrid": "hybrid_semi",
}
EXECUTABLE = {
    "passive": "passive_controller",
    "skyhook": "skyhook_controller",
    "modal_skyhook": "modal_skyhook_controller",
    "lqr": "lqr_controller",
    "lqg": "lqg_controller",
    "sh_add": "sh_add_controller",
    "hybrid": "hybrid_controller",
}


def ros_args(argv) -> list[tuple[str, str]]:
    """(flag, value) pairs of argv's `--ros-args` sections (`-p`, `-r` and their long forms)."""
    pairs, inside, i = [], False, 0
    while i < len(argv):
        a = argv[i]
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a in ("-p", "--param", "-r", "--remap") and i + 1 < len(argv):
            pairs.append(("-p" if a in ("-p", "--param") else "-r", argv[i + 1]))
            i += 1
        i += 1
    return pairs


def preset_and_rename(argv) -> tuple[str | None, bool]:
    """The `preset:=` value given on the command line (last wins) and whether the node is
    renamed (`__node:=`)."""
    preset, renamed = None, False
    for flag, value in ros_args(argv):
        key, _, val = value.partition(":=")
        if flag == "-p" and key == "preset":
            preset = val
        elif flag == "-r" and key.split(":")[-1] in ("__node", "__name"):
            renamed = True
    return preset, renamed


class ControllerNode(CabrigNode):
    """Answers each /cab/suspension/state with the law's forces, stamped like the state."""

    def __init__(self, family: str, argv, hosted: str | None = None):
        """`hosted`: the preset of a controller hosted in another node's process (damper_mux
        `hosted`): named after it, it does not subscribe to the state; its host calls
        `answer` with each state it receives."""
        given = hosted or preset_and_rename(argv)[0]
        preset = given or DEFAULT_PRESET[family]
        valid = presets_of(family)
        if preset not in valid:
            raise ConfigError(f"unknown {EXECUTABLE[family]} preset {preset!r}; "
                              f"valid: {', '.join(valid)}")
        super().__init__(preset)
        if hosted and self.get_name() != hosted:
            raise ConfigError(f"hosted controller {hosted} renamed to {self.get_name()!r} (a "
                              "__node remap of the host process): host it under its own name")
        self.diag = Diagnostics(self)
        vehicle = declare_vehicle(self, ("cab.", "passive_damper.", "hardware."))
        try:
            self.law = make_law(preset, vehicle)
        except ValueError as exc:
            raise ConfigError(f"preset {preset}: {exc}") from exc
        gain_names = self.law.gain_names
        plist = [Param("preset", preset, "controller preset (thesis Tables 4.1-4.5), read-only",
                       one_of(valid), read_only=True),
                 Param("stamp_window", 0.1, "s, a state stamped further ahead of this node's "
                       "clock (sim time with use_sim_time), or behind it in sim time (1 s in "
                       "real time, once the stream runs on this clock), is not answered",
                       in_range(1e-3, 10.0))]
        specs = self.law.gain_specs
        plist += [Param(n, float(self.law.gains[n]), specs[n].description,
                        lambda v, n=n: self.law.check_gain(n, v)) for n in gain_names]
        self.params = ParamSet(self, plist, self._on_gains)
        if self.params.values["preset"] != preset:
            raise ConfigError(f"preset {self.params.values['preset']!r} comes from a parameters "
                              f"file; give it on the command line, -p preset:=NAME (it names the "
                              f"node and sets the gains' defaults)")
        self.preset = preset
        self._apply({n: self.params.values[n] for n in gain_names})
        self.diag.set("preset", preset)
        self.diag.status(OK, f"running {preset}")
        self._last_reason = None  # the last problem reported (each new kind is reported once)
        self._degraded = False  # the last state was rejected: status WARN until one is answered
        sim = bool(self.get_parameter("use_sim_time").value)
        self.answerer = StateAnswerer(self.law, self.params.values["stamp_window"], sim)
        topic = names.controller_command_topic(self.get_name())
        self.pub = self.create_publisher(JointState, topic, qos.STREAM)
        if not hosted:  # raw: decoded by the answerer as a hosted controller's states are
            self.create_subscription(JointState, names.STATE, self._on_state, qos.STREAM,
                                     raw=True)
        where = " (hosted)" if hosted else ""
        self.get_logger().info(f"{preset} ({PRESETS[preset].source}){where} -> {topic}; "
                               f"gains {self.law.gains}")

    def _apply(self, gains: dict) -> None:
        self.law.set_gains(**gains)
        for name, value in self.law.gains.items():
            self.diag.set(name, value)

    def _on_gains(self, changes: dict) -> None:
        if "stamp_window" in changes:
            self.answerer.gate.window_s = changes.pop("stamp_window")
        if not changes:
            return
        self._apply(changes)
        self.get_logger().info(f"gains now {self.law.gains}")

    def _reject(self, key: str, reason: str, kind: str | None = None) -> None:
        self.diag.count(key)
        self._degraded = True
        kind = kind or reason
        if kind != self._last_reason:  # report each new kind of problem at once, count all
            self._last_reason = kind
            self.diag.problem(WARN, reason, last_rejected=reason)
        else:
            self.diag.status(WARN, reason)

    def _on_state(self, raw: bytes) -> None:
        a = self.answer(raw, self.get_clock().now().nanoseconds)
        if a is not None:
            self.pub.publish(a.data)

    def answer(self, raw: bytes, now_ns: int):
        """The `answer.Answer` to the state in the CDR bytes `raw` (judged at `now_ns`, the
        clock of the node that received it), to publish on `self.pub`; None when the state is
        not answered (counted, reported)."""
        try:
            a = self.answerer.answer(raw, now_ns)
        except Unanswered as exc:
            if exc.kind:
                self.diag.count(f"{exc.key}.{exc.kind}")
            self._reject(exc.key, str(exc), exc.kind)
            return None
        if a.new_run:
            self.diag.count("resets")
        self.diag.count("commands")
        if self._degraded:
            self._degraded = False
            self.diag.status(OK, f"running {self.preset}")
        return a


def _help(family: str) -> str:
    gains = "\n".join(f"  {n}: {s.description}" for n, s in GAINS[family].items()) or "  (none)"
    layered = {layer for n in presets_of(family) for layer in PRESETS[n].layers}
    if layered:
        gains += "\n  and the gains of the layers of its presets (adaptive: rough_<gain> too):\n"
        gains += "\n".join(f"  {n}: {s.description}" for layer in sorted(layered)
                           for n, s in LAYER_GAINS[layer].items())
    return f"""
{EXECUTABLE[family]}: {family} cab suspension controller (cabrig).

Subscribes {names.STATE} (JointState, velocities of fl..rr upper/lower, m/s; the laws beyond
the thesis also the positions, m: stroke = upper - lower) and answers each
state with one command on /cab/controllers/<node name>/command (JointState fl fr rl rr, effort N,
+ pushes the cab up) stamped like the state. Invalid states are not answered (counted on
/diagnostics). Runs alike with use_sim_time (lockstep) and in real time.

usage: {EXECUTABLE[family]} [--help] [--ros-args -p preset:=NAME [-p GAIN:=VALUE ...]
       [--params-file vehicle.yaml] [-r __node:=NAME]]

presets (default {DEFAULT_PRESET[family]}); the node is named after the preset unless
-r __node:= is given:
  {", ".join(presets_of(family))}
gains (ROS parameters, default from the preset, changeable live, validated):
{gains}
vehicle: cab.*, passive_damper.* and hardware.* from the vehicle parameters file (--params-file).
"""


def _main_for(family: str):
    def main(argv=None):
        argv = list(sys.argv if argv is None else argv)
        sys.exit(run(lambda: ControllerNode(family, argv), _help(family), argv))

    return main


passive_main = _main_for("passive")
skyhook_main = _main_for("skyhook")
modal_skyhook_main = _main_for("modal_skyhook")
lqr_main = _main_for("lqr")
lqg_main = _main_for("lqg")
sh_add_main = _main_for("sh_add")
hybrid_main = _main_for("hybrid")
