"""The named road-rig scenarios and `build`, the one entry point other packages use.

    from road_rig.scenarios import SCENARIOS, build
    sc = build("less", seed=0, speed=None, **overrides)
    z, zdot = sc.posts(t)    # t (n,) s -> (n, 4) m and m/s, order fl, fr, rl, rr
    steer = sc.steering(t)   # (n,) steering-wheel angle, rad, + left

`SCENARIOS[name]` is a `ScenarioSpec` (description, default speed and duration, and the
`options` it accepts, each with default, unit and check). An unknown name, an unknown option or
an invalid value raises ValueError listing what is valid. The same seed gives the same profile.
Wheelbase and track width default to the vehicle description (`cabrig_common.vehicle`):
wheelbase = chassis.a + chassis.b, track width = axle_front.track (the front wheel paths; the
rear wheels run on the same two tracks).
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cabrig_common.names import DT_NS

from . import coherence, iso8608, obstacles
from .manoeuvres import single_lane_change
from .sweep import PATTERNS, SineSweep
from .tracks import FourPost, RoadTracks, envelope

KMH = 1.0 / 3.6
SAMPLE_BLOCK = 400  # lockstep steps whose road samples are computed at once (1 s)
GRID_DX = 0.02  # m, spacing of the track grid (Nyquist 25 cycles/m, far above the ISO band)
ROAD_MAPPING = {"less": "A", "badly": "C"}
"""The ISO 8608 class each of the thesis's less and badly maintained roads lies in."""
ROAD_LEVEL = {"less": 3.19e-5, "badly": 1.49e-4}
"""m^3, Gd(n0) of the thesis's roads, fitted to its active skyhook forces (docs/road_rig.md)."""
RANDOM_ROADS = {**{f"iso_{c}": c for c in iso8608.CLASSES}, **ROAD_MAPPING}
OBSTACLE_BASES = ("flat", *RANDOM_ROADS)


# ---- options -------------------------------------------------------------------------------
def _finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def positive(v):
    return None if _finite(v) and v > 0 else f"must be a finite number > 0, got {v!r}"


def non_negative(v):
    return None if _finite(v) and v >= 0 else f"must be a finite number >= 0, got {v!r}"


def finite(v):
    return None if _finite(v) else f"must be a finite number, got {v!r}"


def road_level(v):
    """Gd(n0): 0 (the class default) or a level up to 1 m^3 (class H's limit is 0.13 m^3)."""
    return None if _finite(v) and 0 <= v <= 1.0 else (
        f"must be 0 (default) or a Gd(n0) in (0, 1] m^3, got {v!r}")


def one_of(*choices):
    def check(v):
        return None if v in choices else f"unknown value {v!r}; valid: {', '.join(choices)}"

    return check


@dataclass(frozen=True)
class Option:
    """One scenario option: its default (None = from the vehicle description), unit, check."""

    name: str
    default: object
    description: str
    check: Callable[[object], str | None]


COMMON = (
    Option("road_length", 1000.0, "m, length of the periodic road (the thesis's virtual roads "
           "are 1000 m); a longer run repeats it", positive),
    Option("wheelbase", None, "m, front to rear axle (default: vehicle chassis.a + chassis.b)",
           positive),
    Option("track_width", None, "m, distance of the left and right tracks "
           "(default: vehicle axle_front.track)", positive),
    Option("envelope_length", 0.0, "m, tyre enveloping: moving average of the tracks over this "
           "length (0 = off)", non_negative),
)
RANDOM = (
    Option("gd0", 0.0, "m^3, displacement PSD Gd(n0) at n0 = 0.1 cycles/m; 0 = the class's "
           "geometric mean (for less/badly: the calibrated level, ROAD_LEVEL)", road_level),
    Option("coherence", "isotropic", "left/right coherency model: "
           + ", ".join(coherence.MODELS), one_of(*coherence.MODELS)),
    Option("n_min", iso8608.N_MIN, "cycles/m, lower edge of the synthesised band", positive),
    Option("n_max", iso8608.N_MAX, "cycles/m, upper edge of the synthesised band", positive),
)


def _obstacle(base: str, track: str, start_time: float, length: float, size_name: str,
              size: float, size_text: str, envelope_length: float = 0.0):
    return (
        Option("base", base, "road under the obstacle: " + ", ".join(OBSTACLE_BASES),
               one_of(*OBSTACLE_BASES)),
        Option("track", track, "track(s) with the obstacle: both, left, right",
               one_of("both", "left", "right")),
        Option("start_time", start_time, "s, when the front wheels reach the obstacle",
               non_negative),
        Option("length", length, "m, obstacle length along the road", positive),
        Option(size_name, size, size_text, positive),
        *(o if o.name != "envelope_length" else Option(o.name, envelope_length, o.description,
                                                       o.check) for o in COMMON),
        *RANDOM,
    )


@dataclass(frozen=True)
class ScenarioSpec:
    """A named scenario: what it is, its default speed (m/s) and duration (s), its options."""

    name: str
    kind: str  # random, obstacle, lane_change, sweep
    description: str
    default_speed: float
    default_duration: float
    options: tuple[Option, ...]
    fixed: dict = field(default_factory=dict)

    def option(self, name: str) -> Option:
        return {o.name: o for o in self.options}[name]


def _specs() -> dict[str, ScenarioSpec]:
    specs = {}
    for name, cls in RANDOM_ROADS.items():
        text = (f"ISO 8608 class {cls} random road" if name.startswith("iso_") else
                f"the thesis's {name} maintained road (ISO 8608 class {cls})")
        specs[name] = ScenarioSpec(name, "random", text, 70 * KMH, 20.0, COMMON + RANDOM,
                                   {"road_class": cls})
    specs["long_dip"] = ScenarioSpec(
        "long_dip", "obstacle", "long cosine dip on both tracks (thesis section 3.4)",
        40 * KMH, 5.0, _obstacle("flat", "both", 1.0, 15.0, "depth", 0.10, "m, dip depth"),
        {"shape": "long_dip"})
    specs["bump"] = ScenarioSpec(
        "bump", "obstacle", "round-top speed hump (TRL 3.7 m, 75 mm) on both tracks",
        30 * KMH, 5.0, _obstacle("flat", "both", 1.0, 3.7, "height", 0.075, "m, hump height"),
        {"shape": "bump"})
    specs["pothole"] = ScenarioSpec(
        "pothole", "obstacle", "cosine pothole (50 mm, 0.6 m) on the left track, tyre-enveloped",
        70 * KMH, 5.0,
        _obstacle("flat", "left", 1.0, 0.6, "depth", 0.05, "m, pothole depth", 0.25),
        {"shape": "pothole"})
    for cycle in (1, 3):
        name = f"lane_change_{cycle}s"
        specs[name] = ScenarioSpec(
            name, "lane_change", f"single lane change, {cycle} s steering cycle, smooth road "
            "(thesis section 3.3)", 70 * KMH, 10.0,
            COMMON + (
                Option("amplitude", math.radians(30.0), "rad, steering-wheel amplitude", finite),
                Option("cycle", float(cycle), "s, steering cycle time", positive),
                Option("t_start", 1.0, "s, start of the steering input", non_negative),
            ))
    specs["sweep"] = ScenarioSpec(
        "sweep", "sweep", "exponential constant-velocity sine sweep on the posts", 70 * KMH,
        31.0, COMMON + (
            Option("pattern", "heave", "post pattern: " + ", ".join(PATTERNS),
                   one_of(*PATTERNS)),
            Option("f_start", 0.5, "Hz, start frequency", positive),
            Option("f_end", 25.0, "Hz, end frequency", positive),
            Option("sweep_time", 30.0, "s, sweep duration (the run is 1 s longer)", positive),
            Option("sweep_velocity", 0.05, "m/s, post velocity amplitude", positive),
            Option("taper", 1.0, "s, cosine fade-in and fade-out", non_negative),
        ))
    return specs


SCENARIOS: dict[str, ScenarioSpec] = _specs()


# ---- built scenarios -----------------------------------------------------------------------
class Scenario:
    """A built scenario: deterministic post and steering signals as functions of time."""

    def __init__(self, spec: ScenarioSpec, seed: int, speed: float, options: dict):
        self.spec = spec
        self.name = spec.name
        self.seed = seed
        self.speed = speed  # m/s
        self.options = options
        self.default_duration = spec.default_duration  # s
        if spec.kind == "sweep":
            self.default_duration = options["sweep_time"] + 1.0
        self.road_class = None  # ISO class of the random road, if any
        self.tracks = self._tracks()
        self._sweep = None
        if spec.kind == "sweep":
            o = options
            self._sweep = SineSweep(o["pattern"], o["f_start"], o["f_end"], o["sweep_time"],
                                    o["sweep_velocity"], o["taper"])
        self._drive = FourPost(self.tracks, speed, options["wheelbase"]) if self.tracks else None

    def _random_tracks(self, road: str, rng: np.random.Generator):
        o = self.options
        cls = RANDOM_ROADS.get(road, road)
        self.road_class = cls
        width = o["track_width"]
        model = coherence.MODELS[o["coherence"]]
        gd0 = o.get("gd0") or ROAD_LEVEL.get(road) or iso8608.CLASSES[cls]
        self.gd0 = gd0  # m^3, the level synthesised
        return iso8608.synthesize_tracks(gd0, o["road_length"], GRID_DX, rng,
                                         lambda n: model(n, width), o["n_min"], o["n_max"])

    def _tracks(self) -> RoadTracks | None:
        o, kind = self.options, self.spec.kind
        if kind in ("sweep", "lane_change"):
            return None
        rng = np.random.default_rng(self.seed)
        base = self.spec.name if kind == "random" else o["base"]
        if base == "flat":
            n_pts = int(round(o["road_length"] / GRID_DX / 2.0)) * 2
            z_left, z_right = np.zeros(n_pts), np.zeros(n_pts)
        else:
            z_left, z_right = self._random_tracks(base, rng)
        dx = o["road_length"] / z_left.size
        if kind == "obstacle":
            x = np.arange(z_left.size) * dx
            shape = obstacles.SHAPES[self.spec.fixed["shape"]]
            size = o["height"] if "height" in o else o["depth"]
            bump = shape(x, self.speed * o["start_time"], o["length"], size)
            if o["track"] in ("both", "left"):
                z_left = z_left + bump
            if o["track"] in ("both", "right"):
                z_right = z_right + bump
        if o["envelope_length"] > 0:
            z_left = envelope(z_left, dx, o["envelope_length"])
            z_right = envelope(z_right, dx, o["envelope_length"])
        return RoadTracks(z_left, z_right, dx)

    @staticmethod
    def _times(t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError("t must be a 1-D array of finite times (s)")
        return t

    def posts(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Post heights (n, 4) m and velocities (n, 4) m/s at times t (n,) s; fl, fr, rl, rr.

        Velocities are the analytic time derivatives of the heights (spline derivative times
        the speed for roads, the closed-form derivative for the sweep)."""
        t = self._times(t)
        if self._drive is not None:
            return self._drive.posts(t)
        if self._sweep is not None:
            return self._sweep.posts(t)
        return np.zeros((t.size, 4)), np.zeros((t.size, 4))

    def steering(self, t) -> np.ndarray:
        """Steering-wheel angle (n,) rad at times t (n,) s, + steers left."""
        t = self._times(t)
        if self.spec.kind != "lane_change":
            return np.zeros(t.size)
        o = self.options
        return single_lane_change(t, o["amplitude"], o["cycle"], o["t_start"])

    def block(self, start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The lockstep samples of steps start ... start + SAMPLE_BLOCK - 1 (t = k DT_NS ns):
        posts z, zdot (SAMPLE_BLOCK, 4) and steering (SAMPLE_BLOCK,). The road rig computes
        its samples a block at a time from steps that are multiples of SAMPLE_BLOCK; the
        offline twin uses the same blocks, so both get the same numbers to the last bit."""
        if start % SAMPLE_BLOCK:
            raise ValueError(f"block start {start} is not a multiple of {SAMPLE_BLOCK}")
        t = np.arange(start, start + SAMPLE_BLOCK) * (DT_NS * 1e-9)
        z, zdot = self.posts(t)
        return z, zdot, self.steering(t)

    def axle_positions(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Road distance (m) of the front and rear axle at t (s) (x = speed t, rear x - L)."""
        t = self._times(t)
        return self.speed * t, self.speed * t - self.options["wheelbase"]

    def summary(self) -> str:
        opts = ", ".join(f"{k}={v}" for k, v in self.options.items())
        return f"{self.name} (seed {self.seed}, {self.speed:.3f} m/s): {opts}"


def _vehicle_defaults() -> dict:
    from cabrig_common.vehicle import load_vehicle

    v = load_vehicle()
    return {"wheelbase": float(v["chassis.a"]) + float(v["chassis.b"]),
            "track_width": float(v["axle_front.track"])}


def _check_consistency(spec: ScenarioSpec, speed: float, o: dict) -> list[str]:
    problems = []
    if o["road_length"] < 2 * o["wheelbase"] + 10.0:
        problems.append(f"road_length: must be >= 2 wheelbase + 10 m, got {o['road_length']}")
    if "n_min" in o and not o["n_min"] < o["n_max"]:
        problems.append(f"n_min ({o['n_min']}) must be below n_max ({o['n_max']})")
    if "n_min" in o and o["n_min"] < 1.0 / o["road_length"]:
        problems.append(f"n_min: must be >= 1 / road_length = {1.0 / o['road_length']:.4g} "
                        f"cycles/m, got {o['n_min']}")
    if spec.kind == "obstacle":
        x0 = speed * o["start_time"]
        if x0 + o["length"] > o["road_length"] - o["wheelbase"]:
            problems.append(f"the obstacle (at {x0:.1f} m, {o['length']} m long) must end before "
                            f"road_length - wheelbase = {o['road_length'] - o['wheelbase']:.1f} m")
    if spec.kind == "sweep" and not o["f_start"] < o["f_end"]:
        problems.append(f"f_start ({o['f_start']}) must be below f_end ({o['f_end']})")
    return problems


def build(name: str, seed: int = 0, speed: float | None = None, **overrides) -> Scenario:
    """Build scenario `name` with `seed` (int >= 0) at `speed` m/s (None = its default).

    `overrides` set the scenario's options (see `SCENARIOS[name].options`). Raises ValueError
    listing what is valid on an unknown name, option or an invalid value."""
    spec = SCENARIOS.get(name)
    if spec is None:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS)}")
    problems = []
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        problems.append(f"seed: must be an integer >= 0, got {seed!r}")
    if speed is None:
        speed = spec.default_speed
    elif positive(speed) or speed > 60.0:
        problems.append(f"speed: must be a finite number in (0, 60] m/s, got {speed!r}")
    valid = {o.name: o for o in spec.options}
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        problems.append(f"unknown option(s) {', '.join(unknown)} for {name}; valid: "
                        + ", ".join(valid))
    options = {}
    vehicle = None
    for opt in spec.options:
        value = overrides.get(opt.name, opt.default)
        if value is None:
            vehicle = vehicle or _vehicle_defaults()
            value = vehicle[opt.name]
        if isinstance(opt.default, float) and isinstance(value, (int, np.integer)) \
                and not isinstance(value, bool):
            value = float(value)
        err = opt.check(value)
        if err:
            problems.append(f"{opt.name}: {err}")
        options[opt.name] = value
    if not problems:
        problems = _check_consistency(spec, float(speed), options)
    if problems:
        raise ValueError(f"scenario {name}: " + "; ".join(problems))
    return Scenario(spec, int(seed), float(speed), options)
