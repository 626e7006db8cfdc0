"""The thesis's findings, each checked against a study's measured numbers.

Every check reads the evaluated results (comfort_eval run records with the study's fields) and
returns a `Finding`: reproduced / not reproduced / inconclusive / not checked (the study lacks
the runs), with the numbers it decided on and the criterion it used. Nothing is decided without
numbers. Tolerances are stated in each criterion: the thesis's truck (Adams/Car, FTire, flexible
frame and cab) is not this rig's model, so the check is of the trend.

The comfort findings (random roads, several seeds) are decided on 95 % confidence intervals
(`comfort_eval.stats`), never on one realisation: each part of a criterion is met when the
whole interval satisfies it, failed when the whole interval violates it, and undecided when the
interval straddles the limit or there is none (n = 1 seed). A finding is reproduced when every
part is met, not reproduced when any part fails, inconclusive otherwise. A change of av is the
mean of the per-seed paired changes against passive; a comparison of two presets on one road is
the paired per-seed difference of their changes; a comparison across roads (independent
realisations) is Welch's interval. The best preset of a kind is picked by its mean change. The
handling and long-dip findings run on deterministic scenarios (one run per preset: the seed does
not change the input) and compare the values directly.
"""

from dataclasses import dataclass, field

import numpy as np

from cab_controller.geometry import CabGeometry
from cab_controller.presets import get_preset
from cabrig_common.vehicle import load_vehicle
from comfort_eval.stats import Interval, combine, decide, paired_difference, welch_difference

from .plan import BENCHMARK, LANE_CHANGES, LONG_DIP, ROADS, is_active
from .results import Case, cases

REPRODUCED, NOT_REPRODUCED, NOT_CHECKED = "reproduced", "not reproduced", "not checked"
INCONCLUSIVE = "inconclusive"
ACTIVE_BAND = (15.0, 40.0)  # % av reduction: the thesis's 20-35 % with 5 points either side
MODAL_TOL = 3.0  # points modal may trail individual and count "as good" (thesis: -18 vs -21)
LQR_TOL = 5.0  # percentage points between LQR and active individual skyhook
UNDECIDED = ("A 95 % interval straddles the criterion (or a case has one seed: no interval), "
             "so the seeds run do not decide it; more seeds (--seeds) narrow the intervals.")


@dataclass
class Finding:
    key: str
    cases: str  # thesis cases/tables it concerns
    claim: str  # the thesis's statement
    criterion: str  # how this study decides it
    status: str
    evidence: list[str] = field(default_factory=list)  # the numbers it decided on
    why: str = ""  # explanation of the outcome


def _kind(preset: str) -> str:
    """individual / modal / lqr / passive."""
    fam = get_preset(preset).family
    return {"skyhook": "individual", "modal_skyhook": "modal"}.get(fam, fam)


def _comfort(results, road) -> dict[str, Case]:
    """{preset: Case} of the comfort runs on `road` (over its seeds)."""
    return {p: c for (s, p), c in cases(results).items() if s == road}


def _best(changes: dict, pred) -> Case | None:
    """The case of lowest mean change among the presets `pred` accepts."""
    cand = [c for p, c in changes.items() if p != BENCHMARK and pred(p)]
    return min(cand, key=lambda c: c.change.mean) if cand else None


def _diff(a: Case, b: Case) -> Interval:
    """a's change of av minus b's, paired by seed (the same road realisations)."""
    common = [s for s in a.records if s in b.records]
    if not common:
        raise ValueError(f"{a.scenario}: {a.preset} and {b.preset} share no seed")
    ca, cb = a.changes(), b.changes()
    return paired_difference([ca[s] for s in common], [cb[s] for s in common],
                             what=f"{a.scenario}: {a.preset} - {b.preset}")


def _across_roads(a: Case, b: Case) -> Interval:
    """a's change minus b's on different roads (independent realisations): Welch."""
    return welch_difference(list(a.changes().values()), list(b.changes().values()),
                            what=f"{a.preset} {a.scenario} - {b.preset} {b.scenario}")


def _iv(iv: Interval, unit: str = " %") -> str:
    return iv.text("+.1f", unit)


def _fmt(case: Case) -> str:
    return f"{case.preset} {_iv(case.change)}"


def _mark(decision) -> str:
    return {True: "met", False: "failed", None: "undecided"}[decision]


def _status(decision) -> str:
    return {True: REPRODUCED, False: NOT_REPRODUCED, None: INCONCLUSIVE}[decision]


def road_context(results, road) -> str:
    """What limits the controllers on a road, from the numbers: end-stop contact and actuator
    saturation (F_max of runs on the force-limited `active` hardware against the vehicle's
    hardware.active.f_max; the ideal actuators have no limit), worst over the seeds."""
    recs: dict[str, list] = {}
    for r in results:
        if r["scenario"] == road:
            recs.setdefault(r["preset"], []).append(r)
    if BENCHMARK not in recs:
        return ""
    contact = {p: max((r.get("end_stops") or {}).get("contact_time_s") or 0.0 for r in rs)
               for p, rs in recs.items()}
    active = [p for p in recs if p != BENCHMARK and is_active(p)]
    parts = []
    if any(contact.values()):
        worst = max(active, key=contact.get) if active else None
        parts.append(f"on the {road} road the cab is on its end stops for up to "
                     f"{contact[BENCHMARK]:.2f} s with passive"
                     + (f" and up to {contact[worst]:.2f} s with active control ({worst})"
                        if worst else ""))
    limit = load_vehicle().get("hardware.active.f_max")
    saturated = [p for p in active if limit and any(
        r.get("hardware") == "active"
        and ((r.get("damper") or {}).get("max_force_n") or 0.0) >= 0.99 * limit for r in recs[p])]
    if saturated:
        parts.append(f"the actuators saturate at their {limit / 1e3:.1f} kN limit "
                     f"({', '.join(saturated)})")
    return ("Measured: " + "; ".join(parts) + ".") if parts else ""


def active_gain(results) -> Finding:
    f = Finding("active_gain", "Cases 1, 3, 5 (Tables 5.1, 5.5, 5.9; Figure 6.1)",
                "Active control (individual skyhook, modal skyhook, LQR) improves comfort by "
                "20-35 % on both roads.",
                f"the 95 % interval of the change of av of the best preset of every active "
                f"control system lies within -{ACTIVE_BAND[1]:g} to -{ACTIVE_BAND[0]:g} % "
                "against passive on both roads",
                NOT_CHECKED)
    decisions, means = [], []
    for road in ROADS:
        changes = _comfort(results, road)
        for kind in ("individual", "modal", "lqr"):
            best = _best(changes, lambda p, k=kind: is_active(p) and _kind(p) == k)
            if best:
                d = decide(best.change, -ACTIVE_BAND[1], -ACTIVE_BAND[0])
                decisions.append(d)
                means.append(-best.change.mean)
                f.evidence.append(f"{road}: {_fmt(best)}: {_mark(d)}")
    if decisions:
        verdict = combine(decisions)
        f.status = _status(verdict)
        if verdict:
            f.why = ("Ideal force actuators that add damping against the cab's absolute velocity "
                     "cut the cab's heave/pitch/roll resonance (1-2 Hz, where Wk and Wd weigh "
                     "most) without the high-frequency transmission of a stiffer passive damper.")
        elif verdict is None:
            f.why = UNDECIDED
        elif max(means) > ACTIVE_BAND[1]:
            f.why = ("Larger gains than the thesis where the band is exceeded. In this rig's "
                     "truck the vertical actuators reach most of the B-pillar's vibration; what "
                     "they cannot reach (the frame's pitch driving the cab fore-aft through the "
                     "front bushings, the frame's bending and torsion, the lateral links) caps "
                     "the gain near 55 % on the less maintained road, and the gain saturates "
                     "with c_sky as in the thesis. The thesis's Adams truck (flexible cab "
                     "structure, more bushings) let more vibration past the actuators, which "
                     "capped its gains near 30 %; docs/study.md shows how the pitch centre and "
                     "the bushing stiffness move this number.")
        else:
            f.why = ("Smaller gains than the thesis (or a loss): skyhook keeps the cab still in "
                     "space, so the suspension stroke grows with the road's amplitude; where the "
                     "stroke runs out the end stops take over and their impacts dominate the "
                     "weighted acceleration, and a force-limited actuator cannot hold the cab. "
                     "The thesis's truck did not reach these limits on its badly maintained road."
                     )
        f.why = " ".join(x for x in [f.why, *(road_context(results, r) for r in ROADS)] if x)
    return f


def semi_smaller(results) -> Finding:
    f = Finding("semi_smaller", "Cases 2, 4 (Tables 5.3, 5.7; Section 6.1)",
                "Semi-active gains are smaller than active ones, and smaller on the badly "
                "maintained road (about 10 %) than on the less maintained one (about 20 %).",
                "for each semi-active control system the interval of its best change of av on "
                "badly minus that on less lies above 0 (Welch: different roads), and on each "
                "road the interval of its change minus the best active change lies above 0 "
                "(paired by seed)",
                NOT_CHECKED)
    decisions = []
    best_active = {road: _best(_comfort(results, road), is_active) for road in ROADS}
    for kind in ("individual", "modal"):
        best = {road: _best(_comfort(results, road),
                            lambda p, k=kind: not is_active(p) and _kind(p) == k)
                for road in ROADS}
        if not all(best.values()):
            continue
        d = _across_roads(best["badly"], best["less"])
        decisions.append(decide(d, low=0.0))
        f.evidence.append(f"semi-active {kind}: less {_fmt(best['less'])}, badly "
                          f"{_fmt(best['badly'])}; badly - less {_iv(d, ' points')}: "
                          f"{_mark(decisions[-1])}")
        for road in ROADS:
            if best_active[road]:
                d = _diff(best[road], best_active[road])
                decisions.append(decide(d, low=0.0))
                f.evidence.append(f"{road}: semi-active {kind} - best active "
                                  f"{_iv(d, ' points')}: {_mark(decisions[-1])}")
    f.evidence += [f"best active on {road}: {_fmt(b)}" for road, b in best_active.items() if b]
    if decisions:
        verdict = combine(decisions)
        f.status = _status(verdict)
        f.why = ("A semi-active damper can only dissipate: whenever the skyhook force would have "
                 "to push (cab velocity and relative velocity of opposite sign) it goes to its "
                 "low state. On the rougher road the chassis moves more, the relative velocity "
                 "changes sign more often, the damper spends more time switching (no-jerk ramps) "
                 "and the high state transmits more chassis motion, so less of the active gain "
                 "remains." if verdict else UNDECIDED if verdict is None else
                 "Not as in the thesis: see which part fails in the numbers. This rig's "
                 "semi-active presets run on the thesis's ideal semi-active damper (F = the "
                 "command when it dissipates, else 0, no force limit), which in a nearly linear "
                 "plant loses about the same share of the active gain on any road; what made the "
                 "thesis's gain shrink on the rough road (its damper model, no-jerk shaping at "
                 "larger velocities, a flexible cab) is not in this model. Where a semi-active law "
                 "is "
                 "far below active control on both roads, its gains are too small for this cab "
                 "(see the modal gains below). "
                 + " ".join(road_context(results, r) for r in ROADS))
    return f


def semi_optimum(results) -> Finding:
    f = Finding("semi_optimum", "Case 2 (Table 5.3)",
                "Semi-active individual skyhook has an optimum c_sky (5 kNs/m on both roads): "
                "smaller and larger c_sky give less comfort.",
                "among at least three semi-active individual skyhook c_sky values, on both "
                "roads: the best (by mean) is an inner value and both end values are worse by "
                "a paired interval above 0 (met); or the best is an end value and better than "
                "every inner value by a paired interval below 0 (failed); else undecided",
                NOT_CHECKED)
    decisions = []
    for road in ROADS:
        ch = {p: c for p, c in _comfort(results, road).items()
              if p != BENCHMARK and not is_active(p) and _kind(p) == "individual"}
        if len(ch) < 3:
            continue
        by_c = sorted(ch, key=lambda p: get_preset(p).gains["c_sky"])
        best = min(ch, key=lambda p: ch[p].change.mean)
        ends, inner = (by_c[0], by_c[-1]), by_c[1:-1]
        if best in ends:
            diffs = {p: _diff(ch[best], ch[p]) for p in inner}
            d = combine(decide(iv, high=0.0) for iv in diffs.values())
            d = False if d else None
        else:
            diffs = {p: _diff(ch[p], ch[best]) for p in ends}
            d = True if combine(decide(iv, low=0.0) for iv in diffs.values()) else None
        decisions.append(d)
        f.evidence.append(f"{road}: " + ", ".join(_fmt(ch[p]) for p in by_c)
                          + f" (best {best}; " + ", ".join(
                              f"{a} - {b} {_iv(iv, ' points')}" for (a, b), iv in (
                                  (((best, p) if best in ends else (p, best)), iv)
                                  for p, iv in diffs.items())) + f"): {_mark(d)}")
    if decisions:
        verdict = combine(decisions)
        f.status = _status(verdict)
        f.why = ("Too little c_sky leaves the cab resonance nearly undamped (the low state has "
                 "almost no damping); too much makes the high state a stiff link that passes "
                 "chassis motion into the cab, and the on/off switching adds jerk, so an interior "
                 "optimum exists." if verdict else UNDECIDED if verdict is None else
                 "The optimum moves to the end of the tested range in this model: its cab "
                 "resonance and the damper's low-state damping differ from the thesis's truck, "
                 "which shifts where the trade-off between resonance damping and transmission "
                 "lies.")
    else:
        f.evidence.append("needs three or more skyhook_semi_* presets on a road (./run.sh --full)")
    return f


def equivalent_modal_gains(c_sky: float) -> tuple[float, float, float]:
    """Heave (N s/m), roll and pitch (N m s/rad) damping of equal corner gains c_sky on the
    cab's geometry (the diagonal of c_sky K^T K, K the corner kinematics of eq 2.21)."""
    k = CabGeometry.from_vehicle().kinematics()
    return tuple(float(c_sky * d) for d in np.diag(k.T @ k))


def _modal_gains_text(individual: str, modal: str) -> str:
    h, r, p = equivalent_modal_gains(get_preset(individual).gains["c_sky"])
    g = get_preset(modal).gains
    return (f"{individual} acts as heave {h / 1e3:.0f} kNs/m, roll {r / 1e3:.1f} and pitch "
            f"{p / 1e3:.1f} kNms/rad against {modal}'s {g['c_heave'] / 1e3:.0f}, "
            f"{g['c_roll'] / 1e3:.0f} and {g['c_pitch'] / 1e3:.0f}")


def modal_vs_individual(results) -> Finding:
    f = Finding("modal_vs_individual", "Cases 3, 4 vs 1, 2 (Tables 5.5, 5.7 vs 5.1, 5.3)",
                "Modal skyhook is at least as good as individual skyhook (active and "
                "semi-active).",
                f"the paired interval of the best modal preset's change of av minus the best "
                f"individual preset's (same hardware) lies below +{MODAL_TOL:g} points, on "
                "both roads", NOT_CHECKED)
    decisions, pairs = [], []
    for road in ROADS:
        ch = _comfort(results, road)
        for active in (True, False):
            ind = _best(ch, lambda p, a=active: is_active(p) == a and _kind(p) == "individual")
            mod = _best(ch, lambda p, a=active: is_active(p) == a and _kind(p) == "modal")
            if ind and mod:
                d = _diff(mod, ind)
                decisions.append(decide(d, high=MODAL_TOL))
                text = _modal_gains_text(ind.preset, mod.preset)
                if text not in pairs:
                    pairs.append(text)
                f.evidence.append(f"{road}, {'active' if active else 'semi-active'}: modal "
                                  f"{_fmt(mod)} vs individual {_fmt(ind)}; modal - individual "
                                  f"{_iv(d, ' points')}: {_mark(decisions[-1])}")
    if decisions:
        verdict = combine(decisions)
        f.status = _status(verdict)
        f.why = ((UNDECIDED + " ") if verdict is None else "") + (
                 "Modal skyhook damps heave, roll and pitch separately; the individual law with "
                 "equal corner gains c_sky is one particular modal gain set (heave 4 c_sky, roll "
                 "2 c_sky (w_f^2 + w_r^2), pitch 2 c_sky (l_f^2 + l_r^2) on this cab), so the "
                 "modal law wins where its gains are larger in the modes that dominate av, and "
                 "loses where they are smaller. " + "; ".join(pairs) + ".")
    return f


def lqr_close(results) -> Finding:
    f = Finding("lqr_close", "Case 5 vs Case 1 (Table 5.9 vs 5.1)",
                "LQR gives about the same comfort as active individual skyhook (-27/-32 % both).",
                f"the paired interval of the best LQR preset's change of av minus the best "
                f"active individual skyhook preset's lies within +-{LQR_TOL:g} points, on both "
                "roads", NOT_CHECKED)
    decisions = []
    for road in ROADS:
        ch = _comfort(results, road)
        lqr = _best(ch, lambda p: _kind(p) == "lqr")
        sky = _best(ch, lambda p: is_active(p) and _kind(p) == "individual")
        if lqr and sky:
            d = _diff(lqr, sky)
            decisions.append(decide(d, -LQR_TOL, LQR_TOL))
            f.evidence.append(f"{road}: {_fmt(lqr)} vs {_fmt(sky)}; difference "
                              f"{_iv(d, ' points')}: {_mark(decisions[-1])}")
    if decisions:
        verdict = combine(decisions)
        f.status = _status(verdict)
        f.why = UNDECIDED if verdict is None else (
                 "With Q weighting the cab's absolute velocities (via the pseudo-integrated "
                 "positions) and a cheap R, the LQR gain is dominated by sky-hook-like velocity "
                 "feedback, so it behaves like a well-tuned active skyhook." if verdict else
                 "The LQR design model (cab on a fixed chassis, eqs 2.62, 2.63, 2.64, 2.65, 2.66, "
                 "2.67, 2.68) and the "
                 "pseudo-integrator drift make its gain differ from skyhook on this plant, whose "
                 "chassis moves; Q = n Q0 was tuned by the thesis for its truck, not this one.")
    return f


def _handling(rec):
    h = rec.get("handling") or {}
    return h.get("cab_roll_max_rad"), h.get("roll_delay_s"), h.get("cab_roll_relative_max_rad")


def handling_roll(results) -> Finding:
    f = Finding("handling_roll", "Cases 1-5, handling (Figures 5.1-5.3, 5.9, 5.15)",
                "In the lane changes active control reduces the cab's global roll angle, but the "
                "roll response lags the steering more as the damping grows (and the roll "
                "relative to the chassis grows).",
                "on each lane change every active preset's peak global cab roll is below "
                "passive's and its roll delay behind the steering (handling.roll_delay_s, "
                "cross-correlation lag) is longer than passive's", NOT_CHECKED)
    reduced = delayed = True
    seen = False
    for scen in LANE_CHANGES:
        runs = {r["preset"]: r for r in results if r["scenario"] == scen}
        if BENCHMARK not in runs:
            continue
        roll0, lag0, rel0 = _handling(runs[BENCHMARK])
        if roll0 is None or lag0 is None:
            continue
        for p, r in runs.items():
            if p == BENCHMARK or not is_active(p):
                continue
            roll, lag, rel = _handling(r)
            if roll is None or lag is None:
                continue
            seen = True
            reduced &= abs(roll) < abs(roll0)
            delayed &= lag > lag0
            f.evidence.append(f"{scen} {p}: peak roll {abs(roll) * 1e3:.2f} mrad (passive "
                              f"{abs(roll0) * 1e3:.2f}), delay {lag:.3f} s (passive {lag0:.3f}), "
                              f"relative roll {_mrad(rel)} mrad (passive {_mrad(rel0)})")
    if not seen:
        f.evidence.append("needs lane_change runs with handling metrics (./run.sh --full)")
        return f
    f.status = REPRODUCED if reduced and delayed else NOT_REPRODUCED
    if reduced and delayed:
        f.why = ("Skyhook-type forces oppose the cab's absolute roll rate: the roll mode is "
                 "damped towards over-damping, so the angle is smaller but builds up and decays "
                 "later than with the passive dampers.")
    elif reduced:
        f.why = ("Half of it: the roll reduction is reproduced, the longer delay is not. A "
                 "likely reason: here the skyhook forces hold the cab's own roll so firmly that "
                 "the small global roll left is mostly the chassis roll passed on through the "
                 "mounts, which follows the steering sooner than the passive cab's own "
                 "under-damped roll mode does; the cross-correlation delay therefore shrinks. "
                 "Here the passive cab's roll mode (0.7 Hz, about its mount plane) lies below "
                 "the 1 s lane change's steering, so the passive cab's roll lags by its own "
                 "resonance; the thesis's cab roll mode is not given.")
    else:
        f.why = ("The roll angle is not reduced for every active preset in this model: see the "
                 "numbers (a gain that is small against the cab's roll inertia, or actuator "
                 "saturation in the manoeuvre).")
    return f


def _mrad(v):
    return "n/a" if v is None else f"{abs(v) * 1e3:.2f}"


def _end_stops(rec):
    e = rec.get("end_stops") or {}
    return e.get("max_force_n"), e.get("max_stroke_m")


def long_dip_end_stops(results) -> Finding:
    f = Finding("long_dip_end_stops", "Case 6 (Table 4.6, Figures 5.16-5.19)",
                "On the long dip active skyhook increases end-stop contact (displacement and "
                "force) against passive, more with larger c_sky; semi-active a little less so.",
                "every active skyhook preset on the long dip has a larger end-stop peak force "
                "(or, without contact, a larger peak stroke) than passive", NOT_CHECKED)
    runs = {r["preset"]: r for r in results if r["scenario"] == LONG_DIP}
    ok, seen = True, False
    if BENCHMARK in runs:
        f0, s0 = _end_stops(runs[BENCHMARK])
        for p, r in runs.items():
            if p == BENCHMARK or _kind(p) != "individual":
                continue
            force, stroke = _end_stops(r)
            if force is None or f0 is None:
                continue
            if is_active(p):
                seen = True
                worse = force > f0 if max(force, f0) > 0 else (stroke or 0) > (s0 or 0)
                ok &= worse
            f.evidence.append(f"{p}: end-stop peak {force / 1e3:.2f} kN, stroke "
                              f"{(stroke or 0) * 1e3:.1f} mm (passive {f0 / 1e3:.2f} kN, "
                              f"{(s0 or 0) * 1e3:.1f} mm)")
    if seen:
        f.status = REPRODUCED if ok else NOT_REPRODUCED
        f.why = ("Skyhook holds the cab at its absolute height while the chassis follows the "
                 "dip: the suspension stroke grows until the rebound/bump stops engage, and the "
                 "actuator then pushes against the stop (large internal forces)." if ok else
                 "This model's free stroke or the actuator limits keep the stroke off the stops "
                 "on the long dip, or its dip (depth, length, speed) excites the cab less.")
    else:
        f.evidence.append("needs long_dip runs (./run.sh --full)")
    return f


CHECKS = (active_gain, semi_smaller, semi_optimum, modal_vs_individual, lqr_close, handling_roll,
          long_dip_end_stops)


def check_all(results) -> list[Finding]:
    return [check(results) for check in CHECKS]
