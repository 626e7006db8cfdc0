"""The design's controller presets (thesis Tables 4.1-4.5) and the gains each family takes.

`PRESETS[name]` gives the family (which node runs it: passive, skyhook, modal_skyhook, lqr),
whether it is semi-active, its gains in SI units and the thesis table it comes from. The gains of
every family and their limits are in `GAINS`; a preset's gains can be overridden one by one.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from .lqr_design import INTEGRATOR_OMEGA, INTEGRATOR_ZETA

V0 = 0.01  # m/s, no-jerk v0 of every semi-active preset (thesis section 4.2)


@dataclass(frozen=True)
class GainSpec:
    description: str  # what it is, with its unit
    positive: bool = False  # True: must be > 0; False: >= 0
    hi: float = 1e7  # upper limit, the gain's unit (the thesis's largest gains are ~1e5)


GAINS: Mapping[str, Mapping[str, GainSpec]] = MappingProxyType({
    "passive": {},
    "skyhook": {
        "c_sky": GainSpec("skyhook damping coefficient per corner, N s/m (eqs 2.58, 2.76)"),
        "v0": GainSpec("no-jerk velocity of eq 2.80, m/s; 0 = no shaping (semi-active only)"),
    },
    "modal_skyhook": {
        "c_heave": GainSpec("heave skyhook damping, N s/m (eq 2.59)"),
        "c_roll": GainSpec("roll skyhook damping, N m s/rad (eq 2.60)"),
        "c_pitch": GainSpec("pitch skyhook damping, N m s/rad (eq 2.61)"),
        "v0": GainSpec("no-jerk velocity of eq 2.80, m/s; 0 = no shaping (semi-active only)"),
    },
    "lqr": {
        "q_scale": GainSpec("state weight Q = q_scale * Q0 (eq 4.2), dimensionless", True),
        "r_scale": GainSpec("input weight R = r_scale * R0 (eq 4.1), dimensionless", True),
        "integrator_omega": GainSpec("pseudo-integrator corner omega of eq 4.3, rad/s", True),
        "integrator_zeta": GainSpec("pseudo-integrator damping ratio zeta of eq 4.3", True),
    },
})
FAMILIES = tuple(GAINS)


@dataclass(frozen=True)
class Preset:
    name: str
    family: str  # one of FAMILIES
    semi_active: bool
    gains: Mapping[str, float] = field(default_factory=dict)  # SI units, names as in GAINS
    source: str = ""  # where in the thesis it comes from

    def __post_init__(self):
        object.__setattr__(self, "gains", MappingProxyType(dict(self.gains)))


def _build() -> dict[str, Preset]:
    p = [Preset("passive", "passive", False, {},
                "passive benchmark: the plant's passive damper curve (thesis chapter 3)")]
    for i, c in enumerate((10, 20, 50, 100), 1):
        p.append(Preset(f"skyhook_active_c{c}", "skyhook", False, {"c_sky": c * 1e3},
                        f"Table 4.1 subcase {i} (active individual skyhook)"))
    for i, c in enumerate((1, 5, 10, 20), 1):
        p.append(Preset(f"skyhook_semi_c{c}", "skyhook", True, {"c_sky": c * 1e3, "v0": V0},
                        f"Table 4.2 subcase {i} (semi-active individual skyhook, v0 of 4.2)"))
    for mode, table, h, rp in (
        ("active", "4.3", 100, ((50, 50), (100, 50), (50, 100))),
        ("semi", "4.4", 10, ((5, 5), (10, 5), (5, 10))),
    ):
        for i, (r, pt) in enumerate(rp, 1):
            gains = {"c_heave": h * 1e3, "c_roll": r * 1e3, "c_pitch": pt * 1e3}
            if mode == "semi":
                gains["v0"] = V0
            p.append(Preset(f"modal_{mode}_h{h}_r{r}_p{pt}", "modal_skyhook", mode == "semi", gains,
                            f"Table {table} subcase {i} ({mode} modal skyhook)"))
    for i, q in enumerate((1, 10, 20), 1):
        p.append(Preset(f"lqr_q{q}", "lqr", False,
                        {"q_scale": float(q), "r_scale": 1.0, "integrator_omega": INTEGRATOR_OMEGA,
                         "integrator_zeta": INTEGRATOR_ZETA},
                        f"Table 4.5 subcase {i} (active LQR, Q = {q} Q0, R = R0, "
                        "eqs 4.1, 4.2, 4.3)"))
    return {x.name: x for x in p}


PRESETS: Mapping[str, Preset] = MappingProxyType(_build())


def presets_of(family: str) -> tuple[str, ...]:
    """Names of the presets a family's node runs, in table order."""
    return tuple(n for n, p in PRESETS.items() if p.family == family)


def get_preset(name: str, family: str | None = None) -> Preset:
    """The preset `name` (of `family` if given); ValueError listing the valid names otherwise."""
    valid = presets_of(family) if family else tuple(PRESETS)
    if name not in valid:
        what = f"{family} preset" if family else "preset"
        raise ValueError(f"unknown {what} {name!r}; valid: {', '.join(valid)}")
    return PRESETS[name]
