"""What a study runs: the runs of the default study and of the thesis's full matrix.

A run is one pass of the node graph (scripts/rig.sh): one scenario, one controller preset on the
hardware its family needs, one seed. A random road (`less`, `badly`) runs every controller on
each of the study's seeds (default 4), so each controller run meets exactly the road of the
passive run of the same seed; a deterministic scenario (lane changes, the long dip on a flat
road: the seed changes nothing) runs on the first seed only.
"""

from dataclasses import dataclass

from cab_controller.presets import get_preset
from road_rig.scenarios import SCENARIOS

from .thesis import BEST_OF_FAMILY, HANDLING_PRESETS, LONG_DIP_PRESETS, THESIS

BENCHMARK = "passive"
ROADS = ("less", "badly")
LANE_CHANGES = ("lane_change_1s", "lane_change_3s")
LONG_DIP = "long_dip"
# Thesis defaults (Chapter 3): comfort 20 s, lane changes 10 s, long dip 5 s (simulated seconds).
DEFAULT_DURATION_S = {**dict.fromkeys(ROADS, 20.0), **dict.fromkeys(LANE_CHANGES, 10.0),
                      LONG_DIP: 5.0}
DEFAULT_SEEDS = 4  # seeds per random road by default


def is_random(scenario: str) -> bool:
    """Does the seed change the scenario (a random road, or an obstacle on a random road)?"""
    spec = SCENARIOS[scenario]
    if spec.kind == "random":
        return True
    return spec.kind == "obstacle" and spec.option("base").default != "flat"


def seed_list(first: int = 1, count: int = DEFAULT_SEEDS) -> tuple[int, ...]:
    """`count` consecutive seeds from `first`."""
    if count < 1:
        raise ValueError(f"--seeds must be >= 1, got {count}")
    if first < 0:
        raise ValueError(f"seeds must be >= 0, got {first}")
    return tuple(range(first, first + count))


DEFAULT_SEED_LIST = seed_list()  # 1, 2, 3, 4


def family(preset: str) -> str:
    """Controller family of a preset (its node is `<family>_controller`); ValueError if unknown."""
    return get_preset(preset).family


def hardware(preset: str) -> str:
    """Damper hardware of a preset in the study: the thesis's ideal ones (Section 6.1),
    active_ideal (force = command) for active presets, semi_active_ideal ("the damping force ...
    is set to zero when the system is in low state") for semi-active ones, passive (the damper
    curve) for the benchmark. rig.sh's defaults are the realistic `active` and `semi_active`."""
    p = get_preset(preset)
    if p.family == "passive":
        return "passive"
    return "semi_active_ideal" if p.semi_active else "active_ideal"


def is_active(preset: str) -> bool:
    return hardware(preset) == "active_ideal"


@dataclass(frozen=True)
class Run:
    """One run of the node graph; `name` is also its bag directory inside the study."""

    scenario: str
    controller: str
    duration_s: float
    seed: int
    hardware: str

    @property
    def name(self) -> str:
        return f"{self.scenario}__{self.controller}__s{self.seed}"


def _runs(scenarios, presets, seeds, duration_s):
    seeds = tuple(seeds)
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {list(seeds)}")
    return [
        Run(s, p, duration_s if duration_s is not None else DEFAULT_DURATION_S[s], seed,
            hardware(p))
        for s in scenarios
        for seed in (seeds if is_random(s) else seeds[:1])
        for p in (BENCHMARK, *presets)
    ]


def default_study(seeds=DEFAULT_SEED_LIST, duration_s: float | None = None, roads=ROADS,
                  presets=None) -> list[Run]:
    """Both roads on every seed, the passive benchmark and the best preset of each thesis
    control system."""
    presets = tuple(BEST_OF_FAMILY.values()) if presets is None else tuple(presets)
    return _runs(roads, [p for p in presets if p != BENCHMARK], seeds, duration_s)


def full_study(seeds=DEFAULT_SEED_LIST, duration_s: float | None = None) -> list[Run]:
    """The thesis's matrix: Cases 1-5 (every subcase of Tables 4.1-4.5) on both roads and every
    seed, the handling subcases on the 1 s and 3 s lane changes and Case 6 (Table 4.6) on the
    long dip (deterministic: the first seed). `duration_s` (if given) shortens every run."""
    return [
        *_runs(ROADS, list(THESIS), seeds, duration_s),
        *_runs(LANE_CHANGES, HANDLING_PRESETS, seeds, duration_s),
        *_runs((LONG_DIP,), LONG_DIP_PRESETS, seeds, duration_s),
    ]
