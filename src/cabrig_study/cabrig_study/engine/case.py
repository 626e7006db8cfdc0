"""One closed-loop run of the offline twin, as scripts/rig.sh would start it, checked at once.

A `Case` names what `rig.sh` and the nodes' parameters name: the road (scenario, seed, speed,
scenario options), the duration, the controllers behind the mux (`preset` active from the
start, `controllers` in hot standby, `switches` = rig.sh's `--switch T:NAME`, `fallback`), the
gains of the preset (its node's ROS parameters), the damper hardware front/rear, vehicle
overrides (dotted vehicle.yaml keys, as a --params-file gives them), the vehicle configuration
and the plant's sensor noise, latency and noise seed. Defaults are rig.sh's. Every problem is a
ValueError on construction, before anything runs.
"""

import math
from dataclasses import dataclass, field
from functools import cache

from cab_controller.laws import make_law
from cab_controller.presets import PRESETS
from cab_plant.hardware import KINDS
from cab_plant.params import CONFIGURATIONS
from cabrig_common.vehicle import load_vehicle
from road_rig.scenarios import SCENARIOS, build

from ..rigargs import default_configuration, default_hardware

PLANT_SPEED = 70 / 3.6  # m/s, plant_node's default speed (rig.sh passes --speed to it alone)
MAX_DURATION_S = 3600.0
CROSSFADE_S = 0.05  # damper_mux's crossfade_time default
_packaged_vehicle = cache(load_vehicle)  # the YAML parsed once per process (~0.3 s)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Case:
    scenario: str
    preset: str = "passive"
    seed: int = 0
    speed: float | None = None       # m/s; None: the scenario's (road) and plant_node's default
    duration: float | None = None    # s; None: the scenario's default
    gains: dict = field(default_factory=dict)        # overrides of the preset's gains (SI)
    hardware: tuple | str | None = None               # (front, rear), one kind, or rig.sh's
    vehicle: dict = field(default_factory=dict)      # dotted vehicle.yaml keys -> values
    configuration: str | None = None                  # rig / driving; None: rig.sh's
    controllers: tuple = ()          # the mux's candidates besides preset (hot standby)
    switches: tuple = ()             # ((t_s, name), ...), rig.sh --switch
    fallback: str | None = None      # None: passive if a candidate, else preset (rig.sh's)
    road: dict = field(default_factory=dict)         # scenario options (road_rig_node -p)
    sensor_noise: float = 0.0        # m/s^2, plant_node sensor_noise
    sensor_latency_steps: int = 0    # plant_node sensor_latency_steps
    noise_seed: int = 0              # plant_node seed
    crossfade_time: float = CROSSFADE_S  # s, damper_mux crossfade_time
    name: str = ""                   # run name (bag directory); default scenario__preset__sSEED

    def __post_init__(self):
        problems = []
        if self.scenario not in SCENARIOS:
            problems.append(f"unknown scenario {self.scenario!r}; valid: {', '.join(SCENARIOS)}")
        names = self.candidates
        for n in names:
            if n not in PRESETS:
                problems.append(f"unknown controller preset {n!r}; valid: {', '.join(PRESETS)}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            problems.append(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.speed is not None and not (_number(self.speed) and 0 < self.speed <= 60.0):
            problems.append(f"speed must be in (0, 60] m/s, got {self.speed!r}")
        dur = self.duration
        if dur is not None and not (_number(dur) and 0 < dur <= MAX_DURATION_S):
            problems.append(f"duration must be in (0, {MAX_DURATION_S:g}] s, got {dur!r}")
        hw = self.hardware
        kinds = (hw, hw) if isinstance(hw, str) or hw is None else tuple(hw)
        if len(kinds) != 2 or any(k is not None and k not in KINDS for k in kinds):
            problems.append(f"hardware {hw!r}: give one kind or (front, rear) of "
                            f"{', '.join(KINDS)}")
        if self.configuration is not None and self.configuration not in CONFIGURATIONS:
            problems.append(f"unknown configuration {self.configuration!r}; valid: "
                            f"{', '.join(CONFIGURATIONS)}")
        if len(set(names)) != len(names):
            problems.append(f"controllers repeat: {names}")
        if self.fallback is not None and self.fallback not in names:
            problems.append(f"fallback {self.fallback!r} is not one of the controllers {names}")
        problems += self._check_switches(names)
        if not (_number(self.sensor_noise) and self.sensor_noise >= 0):
            problems.append(f"sensor_noise must be finite and >= 0, got {self.sensor_noise!r}")
        for what in ("sensor_latency_steps", "noise_seed"):
            v = getattr(self, what)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                problems.append(f"{what} must be an integer >= 0, got {v!r}")
        if not (_number(self.crossfade_time) and 0 <= self.crossfade_time <= 10.0):
            problems.append(f"crossfade_time must be in [0, 10] s, got {self.crossfade_time!r}")
        if not problems:
            problems = self._check_models()
        if problems:
            raise ValueError(f"case {self.label}: " + "; ".join(problems))

    def _check_switches(self, names) -> list[str]:
        out = []
        for sw in self.switches:
            try:
                t, target = sw
            except (TypeError, ValueError):
                out.append(f"switch {sw!r} is not (t_s, name)")
                continue
            if not (_number(t) and 0 <= t < self.duration_s_or_inf):
                out.append(f"switch at {t!r} s is not in [0, duration)")
            if target not in names:
                out.append(f"switch to {target!r}: not one of the controllers {names}")
        times = [sw[0] for sw in self.switches if isinstance(sw, tuple) and len(sw) == 2]
        if times != sorted(times):
            out.append("switch times must not decrease")
        return out

    def _check_models(self) -> list[str]:
        """The vehicle overrides, the scenario options and the gains, by the cores' own
        checks."""
        base = _packaged_vehicle()
        unknown = sorted(set(self.vehicle) - set(base))
        if unknown:
            return [f"unknown vehicle key(s) {', '.join(unknown)} (dotted vehicle.yaml names)"]
        try:
            self.road_scenario(self.vehicle_dict())
            make_law(self.preset, self.vehicle_dict(), **self.gains)
        except ValueError as exc:
            return [str(exc)]
        return []

    # ---- what the run uses (rig.sh's defaults filled in) ------------------------------
    @property
    def label(self) -> str:
        return self.name or f"{self.scenario}__{self.preset}__s{self.seed}"

    @property
    def candidates(self) -> tuple:
        """The mux's controllers: preset first, then the others (rig.sh --controller order)."""
        return (self.preset, *[c for c in self.controllers if c != self.preset])

    @property
    def duration_s_or_inf(self) -> float:
        if self.duration is not None:
            return float(self.duration)
        spec = SCENARIOS.get(self.scenario)
        return spec.default_duration if spec else math.inf

    @property
    def duration_s(self) -> float:
        return float(f"{self.duration_s_or_inf:g}")   # rig.sh passes --duration as %g

    @property
    def steps(self) -> int:
        """The plant's last step: round(duration / DT) (plant_node._steps_for)."""
        from cabrig_common.names import DT
        return round(self.duration_s / DT)

    @property
    def hardware_pair(self) -> tuple[str, str]:
        hw = self.hardware
        auto = default_hardware(self.candidates)
        front, rear = (hw, hw) if isinstance(hw, str) or hw is None else tuple(hw)
        return front or auto, rear or auto

    @property
    def vehicle_configuration(self) -> str:
        return self.configuration or default_configuration(self.scenario)

    @property
    def fallback_name(self) -> str:
        return self.fallback or ("passive" if "passive" in self.candidates else self.preset)

    @property
    def plant_speed(self) -> float:
        return float(f"{self.speed:g}") if self.speed is not None else PLANT_SPEED

    def vehicle_dict(self) -> dict:
        return {**_packaged_vehicle(), **self.vehicle}

    def road_scenario(self, vehicle: dict):
        """The road rig's scenario (road_rig_node: vehicle wheelbase and track width)."""
        speed = float(f"{self.speed:g}") if self.speed is not None else None
        return build(self.scenario, seed=self.seed, speed=speed,
                     wheelbase=float(vehicle["chassis.a"]) + float(vehicle["chassis.b"]),
                     track_width=float(vehicle["axle_front.track"]), **self.road)

    def switch_requests(self) -> list[tuple[str, str]]:
        """controller_select's requests: `NAME@T` with T as rig.sh and the node format it."""
        return [(n, f"{n}@{float(f'{t:g}'):g}") for t, n in sorted(self.switches)]


def check_cases(cases) -> list[Case]:
    """The cases as a list; ValueError for an empty one or an entry that is no Case."""
    cases = list(cases)
    if not cases:
        raise ValueError("no cases to simulate (an empty list)")
    bad = [i for i, c in enumerate(cases) if not isinstance(c, Case)]
    if bad:
        raise ValueError(f"entries {bad[:10]} are not cabrig_study.engine.Case")
    return cases
