"""cabrig_tune: gain optimisation of a controller preset with Optuna, three objectives minimised
over the training seeds (mean av or mean Δav against passive, peak end-stop force, peak actuator
force), under constraints, the validation seeds held out and reported for the Pareto set.

    cabrig_tune --preset skyhook_semi_c5 --gain c_sky=500:30000:log --road less badly \\
        --train-seeds 4 --val-seeds 4 --trials 30 --out tuning/semi
    cabrig_tune --preset tuned_active --gain q_acc=0.3:30:log ... --sensors realistic \\
        --train-seeds 101-104 --val-seeds 1-8 --objective dav \\
        --constraint long_dip:av,end_stop --constraint lane_change_1s@4:roll --out tuning/active

Constraints (Optuna's Trial.set_constraint; a trial is feasible when all are <= 0): the peak
actuator force at most --force-limit, the peak end-stop force at most passive's on the same
training runs, and each --constraint case's metrics no higher than passive's on that case.

The study lives in --storage (default: DIR/optuna.db, SQLite): the same command again resumes
it. Several workers share one study when they are given the same --storage and --study-name:
an RDB URL (postgresql://user:pw@host/db) or a journal file (journal:PATH, e.g. on a shared
file system); --trials is per worker, --total-trials stops every worker once the study has that
many complete trials. Unless --no-report, each worker then evaluates the Pareto set (its trials
within the choice's limits, all with --validate-all) on the validation seeds and writes
DIR/tune_report.json, DIR/tune_pareto.png and the chosen trade-off as DIR/<preset>_tuned.yaml
(a parameters file the controller node loads; see presetfile).
Choice: the lowest first objective (training) among the feasible Pareto trials.
Exit status: 0 done, 1 no trial meets the choice's limits, 2 invalid options or storage (nothing
ran), 130 interrupted (finished trials are in the storage).
"""

import argparse
import os
import socket
import sys
from pathlib import Path

import optuna
from optuna.study import MaxTrialsCallback
from optuna.trial import TrialState

from cab_controller.laws import make_law
from cab_plant.truck import REALISTIC_SENSORS
from cabrig_common.vehicle import load_vehicle
from comfort_eval.stats import paired_change

from .grid import GridError, case_of, parse_hardware
from .offline import at_least_one
from .runstore import RunStore, metric, run_all
from .tune_report import report
from .tune_space import (
    StorageError,
    check_space,
    default_storage,
    open_storage,
    parse_constraint,
    seed_spec,
    seeds_of,
)

OBJECTIVES = ("av", "end_stops.max_force_n", "damper.max_force_n")  # mean, peak, peak
SENSORS = {"exact": None, "realistic": REALISTIC_SENSORS}  # plant_node sensor_noise, latency


def parser() -> argparse.ArgumentParser:
    doc = __doc__.split("\n\n")
    p = argparse.ArgumentParser(prog="cabrig_tune", description=doc[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="\n\n".join(doc[1:]))
    p.add_argument("--preset", required=True, help="preset whose gains are tuned")
    p.add_argument("--gain", action="append", metavar="NAME=LO:HI[:log]", required=True,
                   help="gain range, SI units (repeatable)")
    p.add_argument("--road", nargs="+", default=["less", "badly"], metavar="S",
                   help="scenarios (default: less badly)")
    p.add_argument("--train-seeds", type=seed_spec, default=4, metavar="N|A-B|A,B",
                   help="training seeds: 1..N or the list (default 4)")
    p.add_argument("--val-seeds", type=seed_spec, default=4, metavar="M|A-B|A,B",
                   help="validation seeds, held out: the M after the training's last, or the "
                   "list (default 4)")
    p.add_argument("--sensors", choices=tuple(SENSORS), default="exact",
                   help="what the controller sees: exact (default) or realistic (noise and "
                   "latency of cab_plant.truck.REALISTIC_SENSORS, seeded with the road seed)")
    p.add_argument("--objective", choices=("av", "dav"), default="av",
                   help="first objective: mean av (default) or mean Δav against passive, %%")
    p.add_argument("--constraint", action="append", metavar="SCENARIO[@S]:METRIC[,METRIC]",
                   help="a case run once per trial whose metrics (av, end_stop, roll) must not "
                   "exceed passive's (repeatable)")
    p.add_argument("--enqueue-preset", action="store_true",
                   help="a new study's first trial: the preset's own gains (clipped to the "
                   "ranges)")
    p.add_argument("--speed", type=float, metavar="V", help="m/s (default: the scenario's)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S",
                   help="simulated s per run (default 20)")
    p.add_argument("--hardware", metavar="H", help="H or FRONT/REAR (default: rig.sh's)")
    p.add_argument("--trials", type=int, default=30, metavar="N", help="trials of this worker "
                   "(default 30; 0: only the report)")
    p.add_argument("--total-trials", type=at_least_one, metavar="T",
                   help="stop once the study has T complete trials (all workers together)")
    p.add_argument("--out", required=True, metavar="DIR", help="study directory")
    p.add_argument("--storage", metavar="URL", help="Optuna storage (default: sqlite:///DIR/"
                   "optuna.db); an RDB URL, journal:PATH or PATH.log")
    p.add_argument("--study-name", metavar="NAME", help="default: tune_<preset>")
    p.add_argument("--sampler", choices=("tpe", "nsga2"), default="tpe",
                   help="multi-objective TPE (default) or NSGA-II")
    p.add_argument("--sampler-seed", type=int, metavar="N", help="sampler seed (reproducible "
                   "single-worker runs; leave unset for several workers)")
    p.add_argument("--force-limit", type=float, metavar="N", help="peak actuator force the "
                   "choice allows, N (default: vehicle hardware.active.f_max)")
    p.add_argument("--workers", type=at_least_one, metavar="N", help="processes per trial")
    p.add_argument("--no-report", action="store_true", help="no validation report")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--validate-all", action="store_true", help="validate every Pareto "
                       "trial (default: the feasible ones, the candidates)")
    which.add_argument("--validate-chosen", action="store_true",
                       help="validate the chosen trial only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


class Tuning:
    """The study's fixed settings and the trial objective."""

    def __init__(self, args, space):
        self.args, self.space = args, space
        self.preset = args.preset
        self.hardware = parse_hardware(args.hardware)
        self.train, self.val = seeds_of(args.train_seeds, args.val_seeds)
        self.sensors = SENSORS[args.sensors]
        self.constraints = tuple(parse_constraint(t) for t in args.constraint or ())
        self.store = RunStore(Path(args.out) / "runs.jsonl")
        self.force_limit = (args.force_limit if args.force_limit is not None
                            else float(load_vehicle()["hardware.active.f_max"]))

    @property
    def settings(self) -> dict:
        """What every worker of one study must share (kept in the study's user attributes)."""
        a = self.args
        return {"preset": self.preset, "gains": [r.as_dict() for r in self.space],
                "roads": list(a.road), "train_seeds": list(self.train), "speed": a.speed,
                "duration": a.duration, "hardware": list(self.hardware or ()),
                "sensors": a.sensors, "objective": a.objective,
                "constraints": [c.as_dict() for c in self.constraints],
                "force_limit_n": self.force_limit}

    def cases(self, preset: str, gains: dict, seeds) -> list:
        a = self.args
        return [case_of(r, s, a.speed, a.duration, preset, gains, self.hardware, self.sensors)
                for r in a.road for s in seeds]

    def constraint_runs(self, preset: str, gains: dict, progress: bool = False) -> list[dict]:
        """The constraint cases' runs: each scenario at its own speed (and duration unless
        given), the first training seed."""
        cases = [case_of(c.scenario, self.train[0], None, c.duration, preset, gains,
                         self.hardware, self.sensors) for c in self.constraints]
        return run_all(cases, self.store, self.args.workers, f"{preset} constraints",
                       progress) if cases else []

    def runs(self, preset: str, gains: dict, seeds, progress: bool = False) -> list[dict]:
        return run_all(self.cases(preset, gains, seeds), self.store, self.args.workers,
                       f"{preset} {gains}", progress)

    def __call__(self, trial) -> tuple[float, float, float]:
        gains = {r.name: r.suggest(trial) for r in self.space}
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        runs = self.runs(self.preset, gains, self.train)
        base_runs = self.runs("passive", {}, self.train)
        av = [r["av"] for r in runs]
        dav = paired_change(av, [r["av"] for r in base_runs]).mean
        trial.set_user_attr("av_mean", sum(av) / len(av))
        trial.set_user_attr("delta_av_pct", dav)
        mine, theirs = self.constraint_runs(self.preset, gains), self.constraint_runs("passive", {})
        stop = max(metric(r, OBJECTIVES[1]) for r in runs)
        force = max(metric(r, OBJECTIVES[2]) for r in runs + mine)
        passive_stop = max(metric(r, OBJECTIVES[1]) for r in base_runs)
        named = {"actuator_peak": (force - self.force_limit) / self.force_limit,
                 "end_stop_peak": (stop - passive_stop) / max(passive_stop, 1.0)}
        cases = {}
        for c, r, b in zip(self.constraints, mine, theirs, strict=True):
            cases[c.scenario] = dict(zip(c.metrics, c.values(r, b), strict=True))
            named.update({f"{c.scenario}.{m}": v for m, v in cases[c.scenario].items()})
        for key, v in named.items():
            trial.set_constraint(key, v)  # the samplers' and best_trials' feasibility
        trial.set_user_attr("constraints", list(named.values()))
        trial.set_user_attr("constraint_cases", cases)
        first = trial.user_attrs["av_mean"] if self.args.objective == "av" else dav
        return first, stop, force


def enqueue_preset(study, tuning: Tuning) -> None:
    """The preset's own gains (clipped to the ranges) as the first trial of a new study."""
    if study.trials:
        return
    own = make_law(tuning.preset).gains
    study.enqueue_trial({r.name: min(max(own[r.name], r.lo), r.hi) for r in tuning.space})


def open_study(tuning: Tuning, storage_text: str, name: str):
    storage = open_storage(storage_text)
    seed = tuning.args.sampler_seed
    sampler = (optuna.samplers.NSGAIISampler(seed=seed) if tuning.args.sampler == "nsga2" else
               optuna.samplers.TPESampler(seed=seed, n_startup_trials=10))
    try:
        study = optuna.create_study(storage=storage, study_name=name, sampler=sampler,
                                    directions=["minimize"] * 3, load_if_exists=True)
    except Exception as exc:  # noqa: BLE001 - the storage's own error: cannot use it
        raise StorageError(f"cannot open study {name!r} in {storage_text!r}: {exc}") from exc
    given = study.user_attrs.get("settings")
    if given is None:
        study.set_user_attr("settings", tuning.settings)
        first = "av_mean" if tuning.args.objective == "av" else "delta_av_pct_mean"
        study.set_metric_names([first, "end_stop_peak_n", "actuator_peak_n"])
    elif given != tuning.settings:
        diff = ", ".join(k for k in given if given[k] != tuning.settings.get(k))
        raise GridError(f"study {name!r} was made with other settings ({diff}): {given}; "
                        "give the same options or another --study-name")
    return study


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    out = Path(args.out)
    try:
        if args.trials < 0:
            raise GridError(f"--trials must be >= 0, got {args.trials}")
        space = check_space(args.preset, args.gain)
        tuning = Tuning(args, space)
        for preset, gains in ((args.preset, {r.name: r.lo for r in space}), ("passive", {})):
            tuning.cases(preset, gains, tuning.train + tuning.val)  # the engine's own checks
            for c in tuning.constraints:
                case_of(c.scenario, 0, None, c.duration, preset, gains, tuning.hardware)
        out.mkdir(parents=True, exist_ok=True)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = open_study(tuning, args.storage or default_storage(out),
                           args.study_name or f"tune_{args.preset}")
        if args.enqueue_preset:
            enqueue_preset(study, tuning)
    except (GridError, StorageError, ValueError, OSError) as exc:
        for line in str(exc).splitlines():
            print(f"cabrig_tune: error: {line}", file=sys.stderr)
        return 2
    callbacks = ([MaxTrialsCallback(args.total_trials, states=(TrialState.COMPLETE,))]
                 if args.total_trials else [])
    try:
        if args.trials:
            study.optimize(tuning, n_trials=args.trials, callbacks=callbacks, catch=(ValueError,),
                           show_progress_bar=not args.no_progress)
        if args.no_report:
            return 0
        which = "all" if args.validate_all else "chosen" if args.validate_chosen else "candidates"
        return report(study, tuning, out, not args.no_progress, which)
    except KeyboardInterrupt:
        done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
        print(f"cabrig_tune: interrupted; the study keeps its {done} complete trials: the same "
              "command resumes it", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
