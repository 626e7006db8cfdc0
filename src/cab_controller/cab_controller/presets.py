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
    # the laws beyond the thesis (cab_controller.beyond, docs/controllers.md)
    "lqg": {
        "q_acc": GainSpec("weight on the corner accelerations per (1 m/s^2)^2, dimensionless"),
        "q_vel": GainSpec("weight on the corner absolute velocities per (0.1 m/s)^2"),
        "q_stroke": GainSpec("weight on the corner strokes per (40 mm)^2"),
        "r_force": GainSpec("weight on the corner forces per (1 kN)^2", True),
        "chassis_hz": GainSpec("corner of the chassis-velocity shaping filter (Gauss-Markov), Hz",
                               True, 50.0),
        "w_cab": GainSpec("Kalman process noise on the cab's modal accelerations, m/s^2/sqrt(Hz)",
                          True),
        "w_chassis": GainSpec("Kalman process noise driving the chassis velocity, "
                              "m/s^2/sqrt(Hz)", True),
        "sigma_stroke": GainSpec("Kalman: height-sensor (stroke) noise sigma, m", True, 1.0),
        "sigma_vel": GainSpec("Kalman: velocity noise sigma, m/s", True, 10.0),
        "latency_steps": GainSpec("sensor delay the estimate is predicted over, 2.5 ms steps "
                                  "(integer)", False, 40.0),
        "f_limit": GainSpec("active: corner force limit of the command, N", True),
        "f_fric": GainSpec("seal-friction compensation: the friction force expected, N"),
        "v_fric": GainSpec("seal-friction compensation: its tanh velocity, m/s", True, 1.0),
    },
    "sh_add": {
        "alpha": GainSpec("SH-ADD crossover frequency alpha, rad/s (Savaresi & Spelta 2007)", True),
        "acc_hz": GainSpec("corner of the filtered differentiator for the cab acceleration, Hz",
                           True, 200.0),
    },
    "hybrid": {
        "c_sky": GainSpec("skyhook damping of the hybrid, N s/m"),
        "c_gnd": GainSpec("groundhook damping of the hybrid, N s/m"),
        "mix": GainSpec("share of the skyhook part, 0..1 (Goncalves & Ahmadian 2003)", False, 1.0),
    },
})
FAMILIES = tuple(GAINS)
# The layers a law can be wrapped in (cab_controller.layers, .adaptive), their gains.
LAYER_GAINS: Mapping[str, Mapping[str, GainSpec]] = MappingProxyType({
    "stroke": {
        "s_on": GainSpec("stroke layer: |stroke| where the blend to firm damping starts, m",
                         True, 1.0),
        "s_full": GainSpec("stroke layer: |stroke| of the full blend (> s_on), m", True, 1.0),
        "c_firm": GainSpec("stroke layer: the firm damping blended in, N s/m"),
        "k_barrier": GainSpec("stroke layer: potential-barrier stiffness k (F = k (|s| - s_on)^2 "
                              "toward centre), N/m^2; active hardware only"),
    },
    "roll": {
        "roll_c": GainSpec("roll layer: roll skyhook damping of the moment added, N m s/rad"),
        "roll_on": GainSpec("roll layer: low-passed |roll rate| where the moment starts, rad/s",
                            False, 10.0),
        "roll_band": GainSpec("roll layer: |roll rate| above roll_on of the full moment, rad/s",
                              True, 10.0),
        "roll_hz": GainSpec("roll layer: corner of the roll-rate low-pass of the trigger, Hz",
                            True, 50.0),
    },
    "valve_lag": {
        "tau_valve": GainSpec("valve-lag compensation: the valve time constant modelled, s",
                              True, 1.0),
    },
    "adaptive": {
        "rho_lo": GainSpec("adaptive: chassis velocity r.m.s. of the smooth-road gains, m/s",
                           True, 10.0),
        "rho_hi": GainSpec("adaptive: r.m.s. of the rough-road gains (> rho_lo), m/s", True, 10.0),
        "rho_tau": GainSpec("adaptive: averaging time of the roughness estimate, s", True, 600.0),
    },
})


@dataclass(frozen=True)
class Preset:
    name: str
    family: str  # one of FAMILIES
    semi_active: bool
    gains: Mapping[str, float] = field(default_factory=dict)  # SI units, names as in GAINS
    source: str = ""  # where in the thesis it comes from
    # layers around the law, innermost first (LAYER_GAINS keys); their gains are in `gains`
    # too, and an adaptive layer's rough-road gains of the law as `rough_<name>`
    layers: tuple[str, ...] = ()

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
    p += _beyond()
    return {x.name: x for x in p}


# defaults of the LQG family: the realistic sensors (docs/cab_plant.md#sensors)
LQG_DEFAULTS = {"q_acc": 1.0, "q_vel": 1.0, "q_stroke": 1.0, "r_force": 1.0, "chassis_hz": 2.0,
                "w_cab": 1.0, "w_chassis": 3.0, "sigma_stroke": 7e-4, "sigma_vel": 5e-3,
                "latency_steps": 2.0, "f_limit": 3900.0, "f_fric": 0.0, "v_fric": 0.01}
STROKE_DEFAULTS = {"s_on": 0.025, "s_full": 0.038, "c_firm": 12000.0, "k_barrier": 0.0}


def _beyond() -> list[Preset]:
    """The laws beyond the thesis (docs/controllers.md) and the tuned presets (TUNED)."""
    from .tuned import TUNED

    return [
        Preset("lqg_active", "lqg", False, LQG_DEFAULTS,
               "LQG on the cab-and-chassis model, Kalman filter on the realistic sensors"),
        Preset("lqg_semi", "lqg", True, LQG_DEFAULTS,
               "clipped-optimal semi-active LQG (valve range, passivity)"),
        Preset("sh_add_semi", "sh_add", True, {"alpha": 2 * 3.14159 * 1.5, "acc_hz": 20.0},
               "SH-ADD, mixed skyhook / acceleration-driven damper (Savaresi & Spelta 2007)"),
        Preset("hybrid_semi", "hybrid", True, {"c_sky": 5000.0, "c_gnd": 2000.0, "mix": 0.8},
               "hybrid skyhook-groundhook (Goncalves & Ahmadian 2003)"),
        Preset("skyhook_active_c20_stroke", "skyhook", False,
               {"c_sky": 20e3, **STROKE_DEFAULTS, "k_barrier": 2e6},
               "Table 4.1 subcase 2 with the stroke layer", ("stroke",)),
        *(Preset(name, family, semi, {**(LQG_DEFAULTS if family == "lqg" else {}), **gains},
                 source, layers)
          for name, (family, semi, gains, source, layers) in TUNED.items()),
    ]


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
