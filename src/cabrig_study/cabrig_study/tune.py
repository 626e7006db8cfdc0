"""cabrig_tune: gain optimisation of a controller preset with Optuna, three objectives minimised
over the training seeds (mean av, peak end-stop force, peak actuator force), the validation seeds
held out and reported for the Pareto set.

    cabrig_tune --preset skyhook_semi_c5 --gain c_sky=500:30000:log --road less badly \\
        --train-seeds 4 --val-seeds 4 --trials 30 --out tuning/semi

The study lives in --storage (default: DIR/optuna.db, SQLite): the same command again resumes
it. Several workers share one study when they are given the same --storage and --study-name:
an RDB URL (postgresql://user:pw@host/db) or a journal file (journal:PATH, e.g. on a shared
file system); --trials is per worker, --total-trials stops every worker once the study has that
many complete trials. Unless --no-report, each worker then evaluates the Pareto set (its trials
within the choice's limits, all with --validate-all) on the validation seeds and writes
DIR/tune_report.json, DIR/tune_pareto.png and the chosen trade-off as DIR/<preset>_tuned.yaml
(a parameters file the controller node loads; see presetfile).
Choice: the lowest training mean av among the Pareto trials whose peak actuator force is at
most --force-limit and whose peak end-stop force is at most passive's on the same runs.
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

from cabrig_common.vehicle import load_vehicle
from comfort_eval.stats import paired_change

from .grid import GridError, case_of, parse_hardware
from .offline import at_least_one
from .runstore import RunStore, metric, run_all
from .tune_report import report
from .tune_space import StorageError, check_space, default_storage, open_storage

OBJECTIVES = ("av", "end_stops.max_force_n", "damper.max_force_n")  # mean, peak, peak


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
    p.add_argument("--train-seeds", type=at_least_one, default=4, metavar="N",
                   help="training seeds 1..N (default 4)")
    p.add_argument("--val-seeds", type=at_least_one, default=4, metavar="M",
                   help="validation seeds N+1..N+M, held out (default 4)")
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
    p.add_argument("--validate-all", action="store_true", help="validate every Pareto trial "
                   "(default: those within the choice's limits, the candidates)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


class Tuning:
    """The study's fixed settings and the trial objective."""

    def __init__(self, args, space):
        self.args, self.space = args, space
        self.preset = args.preset
        self.hardware = parse_hardware(args.hardware)
        self.train = tuple(range(1, args.train_seeds + 1))
        self.val = tuple(range(args.train_seeds + 1, args.train_seeds + args.val_seeds + 1))
        self.store = RunStore(Path(args.out) / "runs.jsonl")
        self.force_limit = (args.force_limit if args.force_limit is not None
                            else float(load_vehicle()["hardware.active.f_max"]))

    @property
    def settings(self) -> dict:
        """What every worker of one study must share (kept in the study's user attributes)."""
        a = self.args
        return {"preset": self.preset, "gains": [r.as_dict() for r in self.space],
                "roads": list(a.road), "train_seeds": list(self.train), "speed": a.speed,
                "duration": a.duration, "hardware": list(self.hardware or ())}

    def cases(self, preset: str, gains: dict, seeds) -> list:
        a = self.args
        return [case_of(r, s, a.speed, a.duration, preset, gains, self.hardware)
                for r in a.road for s in seeds]

    def runs(self, preset: str, gains: dict, seeds, progress: bool = False) -> list[dict]:
        return run_all(self.cases(preset, gains, seeds), self.store, self.args.workers,
                       f"{preset} {gains}", progress)

    def __call__(self, trial) -> tuple[float, float, float]:
        gains = {r.name: r.suggest(trial) for r in self.space}
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        runs = self.runs(self.preset, gains, self.train)
        av = [r["av"] for r in runs]
        base = [r["av"] for r in self.runs("passive", {}, self.train)]
        trial.set_user_attr("delta_av_pct", paired_change(av, base).mean)
        return (sum(av) / len(av), *(max(metric(r, m) for r in runs) for m in OBJECTIVES[1:]))


def open_study(tuning: Tuning, storage_text: str, name: str):
    storage = open_storage(storage_text)
    sampler = (optuna.samplers.NSGAIISampler(seed=tuning.args.sampler_seed)
               if tuning.args.sampler == "nsga2" else
               optuna.samplers.TPESampler(seed=tuning.args.sampler_seed, n_startup_trials=10))
    try:
        study = optuna.create_study(storage=storage, study_name=name, sampler=sampler,
                                    directions=["minimize"] * 3, load_if_exists=True)
    except Exception as exc:  # noqa: BLE001 - the storage's own error: cannot use it
        raise StorageError(f"cannot open study {name!r} in {storage_text!r}: {exc}") from exc
    given = study.user_attrs.get("settings")
    if given is None:
        study.set_user_attr("settings", tuning.settings)
        study.set_metric_names(["av_mean", "end_stop_peak_n", "actuator_peak_n"])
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
        out.mkdir(parents=True, exist_ok=True)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = open_study(tuning, args.storage or default_storage(out),
                           args.study_name or f"tune_{args.preset}")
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
        return report(study, tuning, out, not args.no_progress, args.validate_all)
    except KeyboardInterrupt:
        done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
        print(f"cabrig_tune: interrupted; the study keeps its {done} complete trials: the same "
              "command resumes it", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
