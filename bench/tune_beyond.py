"""Tuning of the tuned_semi / tuned_active presets (cab_controller.tuned) with Optuna (TPE).

The law: the LQG of cab_controller.lqg with the stroke layer (and, semi-active, the valve-lag
compensation), on the realistic hardware (`semi_active` / `active`) and sensors
(cab_plant.truck.REALISTIC_SENSORS). Objective, to minimise, on the training seeds only:

    J = mean over roads (less, badly) and seeds of dav [%]  (against passive, same road, seed)
        + dav on long_dip if > 0  + (stop peak on long_dip - passive's) / 100 N if > 0
        + [active] (F_max - 3.8 kN) / 50 N if > 0     (each penalty term in points of J)

Runs offline (cabrig_study.offline.run_case: comfort from the exact B-pillar acceleration, the
law on the noisy, delayed sensors). The held-out validation is bench/validate_beyond.py.
With --grid --road less|badly it searches q_acc x q_vel (GRID) on one road: less tunes the
smooth-road set of the adaptive layer, badly its rough-road set (rough_q_acc, rough_q_vel).
Usage: python bench/tune_beyond.py semi|active [--trials N] [--seeds 101,102] [--duration S]
       [--grid --road less|badly] [--out FILE]
(the shipped presets: --grid on each road, 10 s runs, seed 101, on the shared, overloaded 2-core
machine; the TPE objective below was run for a few trials only)
"""

import argparse
import json

import numpy as np
import optuna

from cab_controller.tuned import TUNED
from cab_plant.truck import REALISTIC_SENSORS
from cabrig_study.offline import at_least_one, run_case
from road_rig.scenarios import build

HARDWARE = {"semi": "semi_active", "active": "active"}
ROADS = ("less", "badly")
F_LIMIT = 3800.0  # N, the tuning's margin below the 3.9 kN target
# the first trials after the preset's own (the rest TPE's)
START = ({"q_acc": 5.0}, {"q_vel": 5.0}, {"q_acc": 10.0, "q_vel": 0.3, "q_stroke": 3.0})
GRID = {"q_acc": [0.5, 1.0, 2.0, 5.0], "q_vel": [0.3, 1.0, 3.0]}
DIP_S = 5.0  # s, the long dip's default duration (road_rig)


def space(trial, kind: str) -> dict:
    """The tuned gains (the Kalman filter keeps its defaults: the sensors' sigmas)."""
    g = {"q_acc": trial.suggest_float("q_acc", 0.3, 30, log=True),
         "q_vel": trial.suggest_float("q_vel", 0.03, 30, log=True),
         "q_stroke": trial.suggest_float("q_stroke", 0.03, 30, log=True),
         "s_on": trial.suggest_float("s_on", 0.018, 0.032),
         "c_firm": trial.suggest_float("c_firm", 3000, 12000)}
    g["s_full"] = g["s_on"] + 0.012
    if kind == "active":
        g["k_barrier"] = trial.suggest_float("k_barrier", 1e5, 1e7, log=True)
    return g


def evaluate(kind: str, gains: dict, seeds, duration: float, base: dict, roads=ROADS) -> dict:
    preset, hw = f"tuned_{kind}", HARDWARE[kind]
    out = {"dav": [], "f_max": 0.0}
    for road in roads:
        for seed in seeds:
            r = run_case(preset, build(road, seed=seed), hw, duration, gains=gains,
                         sensors=REALISTIC_SENSORS, noise_seed=seed)
            out["dav"].append(100 * (r.av / base[road, seed].av - 1))
            out["f_max"] = max(out["f_max"], r.max_force_n)
    if "long_dip" not in base:
        return out
    dip = run_case(preset, build("long_dip"), hw, DIP_S, gains=gains, sensors=REALISTIC_SENSORS)
    out["dip_dav"] = 100 * (dip.av / base["long_dip"].av - 1)
    out["dip_stop"] = dip.max_stop_force_n
    out["dip_stop_passive"] = base["long_dip"].max_stop_force_n
    out["f_max"] = max(out["f_max"], dip.max_force_n)
    return out


def objective_value(kind: str, m: dict) -> float:
    j = sum(m["dav"]) / len(m["dav"])
    if "dip_dav" in m:
        j += max(m["dip_dav"], 0.0) + max(m["dip_stop"] - m["dip_stop_passive"], 0.0) / 100.0
    if kind == "active":
        j += max(m["f_max"] - F_LIMIT, 0.0) / 50.0
    return j


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("kind", choices=tuple(HARDWARE))
    p.add_argument("--trials", type=at_least_one, default=40)
    p.add_argument("--seeds", default="101,102", help="training road seeds")
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--out", default=None, help="JSON file for the best gains and metrics")
    p.add_argument("--road", choices=ROADS, default=None,
                   help="one road alone (no long dip): the adaptive layer's set for it")
    p.add_argument("--grid", action="store_true",
                   help="the grid GRID of q_acc x q_vel (the rest the preset's) instead of TPE")
    a = p.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    roads = (a.road,) if a.road else ROADS
    base = {(road, s): run_case("passive", build(road, seed=s), "passive", a.duration)
            for road in roads for s in seeds}
    if not a.road:
        base["long_dip"] = run_case("passive", build("long_dip"), "passive", DIP_S)
    fixed = TUNED[f"tuned_{a.kind}"][2]

    # the rough road tunes the adaptive layer's rough-road set (rough_*), the rest the smooth one
    prefix = "rough_" if a.road == "badly" else ""

    def gains(trial) -> dict:
        if a.grid:
            return {prefix + k: trial.suggest_float(k, min(v), max(v)) for k, v in GRID.items()}
        return space(trial, a.kind)

    def objective(trial):
        m = evaluate(a.kind, gains(trial), seeds, a.duration, base, roads)
        trial.set_user_attr("metrics", m)
        return objective_value(a.kind, m)

    if a.grid:
        study = optuna.create_study(sampler=optuna.samplers.GridSampler(GRID, seed=1))
        a.trials = min(a.trials, int(np.prod([len(v) for v in GRID.values()])))
    else:
        study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=1,
                                                                       n_startup_trials=6))
        # the current preset as the first trial, then START
        first = {k: fixed[k] for k in ("q_acc", "q_vel", "q_stroke", "s_on", "c_firm")
                 + (("k_barrier",) if a.kind == "active" else ())}
        for extra in ({}, *START):
            study.enqueue_trial({**first, **extra})
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study.optimize(objective, n_trials=a.trials,
                   callbacks=[lambda s, t: print(f"trial {t.number}: J {t.value:+.2f} "
                                                 f"{t.user_attrs['metrics']} {t.params}",
                                                 flush=True)])
    best = study.best_trial
    result = {"kind": a.kind, "seeds": seeds, "J": best.value, "params": best.params,
              "gains": gains(optuna.trial.FixedTrial(best.params)),
              "metrics": best.user_attrs["metrics"]}
    print(json.dumps(result, indent=1))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
