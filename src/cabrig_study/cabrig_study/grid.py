"""The sweep's grid: presets x gain values x roads x speeds x hardware, each point on every seed,
and the passive runs of the same road, speed and seeds it is compared with.

Values come from command-line options and/or a YAML file with the same keys (the command line
wins): `presets`, `gains` ({name: values}), `roads`, `seeds` (a count from `first_seed`, or a
list), `first_seed`, `speeds` (m/s), `hardware`, `duration` (s). Gain values are written
`LO:HI:N` (N linearly spaced), `LO:HI:N:log` (geometrically spaced), `A,B,C` or one number.
Everything is checked before a run starts (`GridError` lists every problem): presets, each gain
against every preset's law (name and range, `cab_controller.laws`), roads, speeds, hardware.
"""

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np
import yaml

from cab_controller.laws import make_law
from cab_controller.presets import PRESETS

from .engine import Case
from .launch.options import HARDWARE, default_hardware

KEYS = ("presets", "gains", "roads", "seeds", "first_seed", "speeds", "hardware", "duration")
BASELINE = "passive"


class GridError(ValueError):
    """A sweep or tuning specification that cannot run (the message lists every problem)."""


def parse_values(text: str) -> tuple[float, ...]:
    """`LO:HI:N[:log]`, `A,B,C` or `X` -> the values; ValueError on anything else."""
    text = str(text).strip()
    try:
        if ":" in text:
            parts = text.split(":")
            log = len(parts) == 4 and parts[3] == "log"
            if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
                raise ValueError
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)) or (log and lo <= 0):
                raise ValueError
            vals = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
            return tuple(float(v) for v in vals)
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"gain values {text!r}: expected LO:HI:N, LO:HI:N:log (LO > 0), "
                         "A,B,C or a number") from None


def parse_assignment(text: str) -> tuple[str, str]:
    """`NAME=VALUES` -> (NAME, VALUES)."""
    name, sep, values = str(text).partition("=")
    if not sep or not name.strip() or not values.strip():
        raise ValueError(f"gain {text!r}: expected NAME=VALUES, e.g. c_sky=1000:20000:8")
    return name.strip(), values.strip()


def parse_hardware(text: str | None) -> tuple[str, str] | None:
    """`H` or `FRONT/REAR` -> (front, rear); None stays None (rig.sh's default: realistic
    active or semi_active for the preset, passive for passive)."""
    if text is None:
        return None
    parts = str(text).split("/")
    if len(parts) == 1:
        parts = parts * 2
    bad = [p for p in parts if p not in HARDWARE]
    if len(parts) != 2 or bad:
        raise ValueError(f"hardware {text!r}: expected H or FRONT/REAR with H one of "
                         + ", ".join(HARDWARE))
    return parts[0], parts[1]


def check_gains(preset: str, gains, vehicle: dict | None = None) -> list[str]:
    """Why the (name, value) pairs `gains` cannot be given to `preset`'s law, one by one
    (cab_controller.laws' validators); empty when they can."""
    try:
        law = make_law(preset, vehicle)
    except ValueError as exc:
        return [str(exc)]
    return [f"{preset}: {e}" for n, v in gains if (e := law.check_gain(n, v))]


def case_of(road: str, seed: int, speed, duration: float | None, preset: str, gains: dict,
            hardware, sensors: dict | None = None) -> Case:
    """The engine case of one run (hardware None: rig.sh's default for the preset; duration
    None: the scenario's); sensors: plant_node's sensor_noise / sensor_latency_steps (default
    exact), their noise seeded with the road's seed."""
    return Case(scenario=road, preset=preset, seed=seed, speed=speed, duration=duration,
                gains=dict(gains), hardware=hardware, **(sensors or {}),
                noise_seed=seed if sensors else 0)


@dataclass(frozen=True)
class Point:
    """One grid point; its runs are one per seed."""

    preset: str
    gains: tuple  # ((name, value), ...) in the grid's gain order
    road: str
    speed: float | None
    hardware: tuple | None  # (front, rear), None: rig.sh's default for the preset

    def as_dict(self) -> dict:
        hw = self.hardware or (default_hardware([self.preset]),) * 2
        return {"preset": self.preset, **dict(self.gains), "road": self.road,
                "speed": self.speed, "hardware": "/".join(dict.fromkeys(hw))}


@dataclass(frozen=True)
class Grid:
    presets: tuple
    gains: dict  # name -> tuple of values
    roads: tuple
    seeds: tuple
    speeds: tuple = (None,)
    hardware: tuple = (None,)
    duration: float = 20.0

    def points(self) -> list[Point]:
        names = tuple(self.gains)
        combos = list(itertools.product(*(self.gains[n] for n in names)))
        return [Point(p, tuple(zip(names, g, strict=True)), r, s, h)
                for p, g, r, s, h in itertools.product(self.presets, combos, self.roads,
                                                       self.speeds, self.hardware)]

    def cases(self, point: Point) -> list:
        return [case_of(point.road, s, point.speed, self.duration, point.preset,
                        dict(point.gains), point.hardware) for s in self.seeds]

    def baseline(self, point: Point) -> list:
        """The passive runs of the point's road, speed and seeds (one Case object per run, shared
        by the points: a case's checks take a while)."""
        return [_passive(point.road, s, point.speed, self.duration) for s in self.seeds]


@functools.cache
def _passive(road: str, seed: int, speed, duration: float) -> Case:
    return case_of(road, seed, speed, duration, BASELINE, {}, None)


def _list(value) -> list:
    if value is None:
        return []
    return list(value) if isinstance(value, (list, tuple)) else [value]


def load_spec(path) -> dict:
    """The YAML file's grid keys; GridError on unknown keys or a file that is not a mapping."""
    try:
        with open(path) as f:
            spec = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise GridError(f"grid file {path}: {exc}") from None
    if not isinstance(spec, dict):
        raise GridError(f"grid file {path}: expected a mapping of {', '.join(KEYS)}")
    unknown = sorted(set(spec) - set(KEYS))
    if unknown:
        raise GridError(f"grid file {path}: unknown key(s) {', '.join(unknown)}; valid: "
                        + ", ".join(KEYS))
    return spec


def _seeds(spec: dict, problems: list) -> tuple:
    seeds, first = spec.get("seeds", 4), spec.get("first_seed", 1)
    if isinstance(seeds, (list, tuple)):
        vals = list(seeds)
    elif isinstance(seeds, int) and not isinstance(seeds, bool) and isinstance(first, int):
        vals = list(range(first, first + seeds))
    else:
        vals = [seeds]
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in vals):
        problems.append(f"seeds must be integers >= 0 (or a count), got {seeds!r}")
        return ()
    if len(set(vals)) != len(vals):
        problems.append(f"seeds repeat: {vals}")
    return tuple(vals)


def make_grid(spec: dict) -> Grid:
    """The validated grid of `spec` (the YAML keys); GridError naming every problem."""
    from road_rig.scenarios import build

    problems = []
    presets = tuple(_list(spec.get("presets")))
    gains = {}
    for name, values in (spec.get("gains") or {}).items():
        try:
            vals = parse_values(values) if isinstance(values, str) else \
                tuple(float(v) for v in _list(values))
        except (TypeError, ValueError) as exc:
            problems.append(f"{name}: {exc}")
            continue
        gains[name] = vals
    for p in presets:
        if p not in PRESETS:
            problems.append(f"unknown preset {p!r}; valid: {', '.join(PRESETS)}")
        else:
            problems += check_gains(p, [(n, v) for n, vals in gains.items() for v in vals])
    roads = tuple(_list(spec.get("roads")))
    seeds = _seeds(spec, problems)
    speeds = tuple(_list(spec.get("speeds"))) or (None,)
    hardware = []
    for h in _list(spec.get("hardware")) or [None]:
        try:
            hardware.append(parse_hardware(h))
        except ValueError as exc:
            problems.append(str(exc))
    duration = spec.get("duration", 20.0)
    if not (isinstance(duration, (int, float)) and 0 < duration <= 3600):
        problems.append(f"duration must be in (0, 3600] s, got {duration!r}")
    for r, s in itertools.product(roads, speeds):
        try:
            build(r, seed=0, speed=s)
        except (TypeError, ValueError) as exc:
            problems.append(str(exc))
    for what, values in (("presets", presets), ("roads", roads), ("seeds", seeds)):
        if not values:
            problems.append(f"no {what}: the grid has no cases")
    if any(not v for v in gains.values()):
        problems.append("a gain has no values: the grid has no cases")
    if problems:
        raise GridError("\n".join(dict.fromkeys(problems)))
    return Grid(presets, gains, roads, seeds, speeds, tuple(hardware), float(duration))
