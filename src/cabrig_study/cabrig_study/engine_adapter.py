"""Temporary stand-in for cabrig_study.engine (Case, simulate) on top of offline.run_case, until
the engine lands; same signatures, fewer metrics (no stroke)."""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

from cab_controller.laws import make_law
from road_rig.scenarios import build

from .offline import run_case
from .plan import hardware as study_hardware


@dataclass(frozen=True)
class Case:
    scenario: str
    seed: int = 0
    speed: float | None = None
    duration: float = 20.0
    preset: str = "passive"
    gains: dict = field(default_factory=dict)
    hardware: str | None = None

    def __post_init__(self):
        build(self.scenario, seed=self.seed, speed=self.speed)
        make_law(self.preset, None, **self.gains)


def _one(case: Case) -> dict:
    sc = build(case.scenario, seed=case.seed, speed=case.speed)
    r = run_case(case.preset, sc, case.hardware or study_hardware(case.preset), case.duration,
                 gains=case.gains)
    return {"av": r.av, "aw": r.aw, "controller": case.preset,
            "damper": {"max_force_n": r.max_force_n},
            "end_stops": {"max_force_n": r.max_stop_force_n, "contact_time_s": r.stop_contact_s,
                          "max_stroke_m": None}}


def simulate(cases, *, workers=None, progress=True, bag_dir=None) -> list[dict]:
    cases = list(cases)
    if workers == 1 or len(cases) == 1:
        return [_one(c) for c in cases]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_one, cases))
