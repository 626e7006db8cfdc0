"""Validates the options of scripts/rig.sh before anything starts; prints them as shell code.

`python -m cabrig_study.rigargs --scenario S --controller NAME ... --bag DIR` checks every
option against the real packages (controller presets of cab_controller, scenarios of road_rig)
and prints `NAME=value` lines (shell-quoted) for rig.sh to `eval`. On a bad option it prints
`rig.sh: error: ...` and exits 2, so rig.sh stops before it starts a node.
"""

import argparse
import math
import shlex
import sys
from pathlib import Path

from cab_controller.presets import PRESETS

HARDWARE = ("active", "semi_active", "active_ideal", "semi_active_ideal", "passive",
            "passive_linear")
CONFIGURATIONS = ("rig", "driving")   # cab_plant.params.CONFIGURATIONS (no cab_plant import here)


class RigArgError(ValueError):
    """An option of rig.sh is invalid."""


def parse_switch(text: str) -> tuple[float, str]:
    """`T:NAME` -> (T in s of sim time, NAME); RigArgError on anything else."""
    t, sep, name = text.partition(":")
    try:
        time_s = float(t)
    except ValueError:
        time_s = math.nan
    if not sep or not name or not math.isfinite(time_s) or time_s < 0:
        raise RigArgError(f"--switch {text!r}: expected T:NAME with T >= 0 in s, e.g. 5.0:lqr_q10")
    return time_s, name


def default_hardware(controllers) -> str:
    """The most capable hardware any of the controllers needs: active if any is an active
    preset, else the realistic semi_active valve if any is semi-active, else passive."""
    presets = [PRESETS[c] for c in controllers]
    if any(p.family != "passive" and not p.semi_active for p in presets):
        return "active"
    return "semi_active" if any(p.semi_active for p in presets) else "passive"


def _positive(value, what):
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or v <= 0:
        raise RigArgError(f"{what} must be a positive number, got {value!r}")
    return v


def check(a: argparse.Namespace, scenarios) -> dict:
    """The validated settings of one run; RigArgError naming every problem at once."""
    problems = []

    def guard(fn, *args):
        try:
            return fn(*args)
        except RigArgError as exc:
            problems.append(str(exc))
            return None

    if not a.scenario:
        problems.append("--scenario is required")
    elif a.scenario not in scenarios:
        problems.append(f"unknown scenario {a.scenario!r}; valid: {', '.join(scenarios)}")
    controllers = a.controller or []
    if not controllers:
        problems.append("at least one --controller NAME is required")
    for c in controllers:
        if c not in PRESETS:
            problems.append(f"unknown controller preset {c!r}; valid: {', '.join(PRESETS)}")
    if len(set(controllers)) != len(controllers):
        problems.append("each --controller may be given once")
    select = a.select or (controllers[0] if controllers else None)
    if a.select and a.select not in controllers:
        problems.append(f"--select {a.select!r} is not one of the --controller options")
    if a.fallback and a.fallback not in controllers:
        problems.append(f"--fallback {a.fallback!r} is not one of the --controller options")
    fallback = a.fallback or ("passive" if "passive" in controllers else select)
    switches = [s for s in (guard(parse_switch, x) for x in a.switch or []) if s]
    for t, name in switches:
        if name not in controllers:
            problems.append(f"--switch {t:g}:{name}: {name!r} is not a --controller")
    duration = guard(_positive, a.duration, "--duration") if a.duration is not None else None
    if duration is None and a.duration is None and a.scenario in scenarios:
        duration = scenarios[a.scenario]
    for t, _ in switches:
        if duration is not None and t >= duration:
            problems.append(f"--switch at {t:g} s is not before the end ({duration:g} s)")
    speed = guard(_positive, a.speed, "--speed") if a.speed is not None else None
    if a.seed is not None and (not a.seed.isdigit()):
        problems.append(f"--seed must be a non-negative integer, got {a.seed!r}")
    hw = {}
    for side in ("front", "rear"):
        h = getattr(a, f"hardware_{side}") or a.hardware
        if h is not None and h not in HARDWARE:
            problems.append(f"unknown hardware {h!r}; valid: {', '.join(HARDWARE)}")
        hw[side] = h
    if a.configuration is not None and a.configuration not in CONFIGURATIONS:
        problems.append(f"unknown vehicle configuration {a.configuration!r}; valid: "
                        + ", ".join(CONFIGURATIONS))
    if a.params_file and not Path(a.params_file).is_file():
        problems.append(f"--params-file {a.params_file!r} does not exist")
    if not a.bag:
        problems.append("--bag DIR is required")
    elif Path(a.bag).exists():
        problems.append(f"bag directory {a.bag!r} already exists (choose a new one)")
    elif not Path(a.bag).resolve().parent.is_dir():
        problems.append(f"the parent directory of --bag {a.bag!r} does not exist")
    if problems:
        raise RigArgError("\n".join(problems))
    auto_hw = default_hardware(controllers)
    return {
        "SCENARIO": a.scenario,
        "CONTROLLERS": controllers,
        "SELECT": select,
        "FALLBACK": fallback,
        "SCHEDULE": [f"{t:g}:{n}" for t, n in sorted(switches)],
        "DURATION": f"{duration:g}",
        "SEED": a.seed or "",
        "SPEED": f"{speed:g}" if speed is not None else "",
        "HW_FRONT": hw["front"] or auto_hw,
        "HW_REAR": hw["rear"] or auto_hw,
        "CONFIGURATION": a.configuration or default_configuration(a.scenario),
        "BAG": str(Path(a.bag).resolve()),
        "PARAMS_FILE": str(Path(a.params_file).resolve()) if a.params_file else "",
        "EXECUTABLES": [f"{PRESETS[c].family}_controller" for c in controllers],
    }


def shell(settings: dict) -> str:
    """Settings as bash assignments (lists as arrays)."""
    lines = []
    for k, v in settings.items():
        if isinstance(v, list):
            lines.append(f"{k}=({' '.join(shlex.quote(x) for x in v)})")
        else:
            lines.append(f"{k}={shlex.quote(str(v))}")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rig.sh", add_help=False, allow_abbrev=False)
    for opt in ("--scenario", "--select", "--fallback", "--duration", "--seed", "--speed",
                "--hardware", "--hardware-front", "--hardware-rear", "--bag", "--params-file",
                "--configuration"):
        p.add_argument(opt)
    p.add_argument("--controller", action="append")
    p.add_argument("--switch", action="append")
    return p


def scenario_durations() -> dict:
    """Scenario name -> its default duration (s of sim time), from road_rig."""
    from road_rig.scenarios import SCENARIOS

    return {name: s.default_duration for name, s in SCENARIOS.items()}


def default_configuration(scenario: str) -> str:
    """The vehicle configuration a scenario runs on: `driving` for the lane changes (the
    semitrailer's share rolling with the tractor), `rig` (four-post rig, fifth-wheel ballast)
    for every other scenario."""
    from road_rig.scenarios import SCENARIOS

    return "driving" if SCENARIOS[scenario].kind == "lane_change" else "rig"


def main(argv=None) -> int:
    try:
        args, unknown = parser().parse_known_args(argv)
        if unknown:
            raise RigArgError(f"unknown option(s): {' '.join(unknown)} (see rig.sh --help)")
        print(shell(check(args, scenario_durations())))
    except RigArgError as exc:
        for line in str(exc).splitlines():
            print(f"rig.sh: error: {line}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
