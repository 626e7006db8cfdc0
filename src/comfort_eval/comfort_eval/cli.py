"""`comfort_eval`: evaluate rig bags (ISO 2631-1 comfort, dampers, end stops, handling), repair.

    comfort_eval report BAG... [--baseline BAG] [--json] [--plots DIR] [--imu-topic TOPIC]
    comfort_eval report --group NAME=GLOB [--group ...] [--baseline-group NAME] [--json]
    comfort_eval repair BAG

Exit status: 0 done, 1 a bag could not be evaluated or repaired (the message names the bag and
the problem), 2 usage error.
"""

import argparse
import sys
import time

from .bag import BagError, repair
from .evaluate import EvalError
from .groups import parse_group
from .report import build_report, format_table, to_json
from .stats import StatsError

REPORT_HELP = """\
Evaluate each BAG (a rosbag2 directory with metadata.yaml and the .mcap): ISO 2631-1:1997
weighted r.m.s. aw per axis at the B-pillar (x, y: Wd; z: Wk), the total value av (k = 1, 1, 1),
the Annex C comfort reaction, VDV, MTVV (1 s), crest factor, the floor's lateral aw, damper
forces and energy, end-stop forces, contact time and stroke, handling (cab roll/pitch, lateral
accelerations, steering-to-roll delay), and all of it per controller segment when the bag
records switches on /cab/controller/active. A metric whose topic is missing is null.

Several bags per case (one per road seed): --group NAME=GLOB (repeatable; quote the glob; a
comma list of globs is one group) evaluates every matching bag directory and gives the group's
av and change of av as mean ± the half-width of the 95 %% Student-t interval over its bags (n = 1:
no interval). The change is against --baseline-group NAME, paired by seed when the bag names
state their seeds (`..._s3`, `..._seed3`, as cabrig_study names them; the mean of the per-seed
changes), else unpaired (Welch, against the baseline group's mean av; the reason is printed),
or against the one --baseline BAG. --json adds "groups": [...] to the report and lists every
group bag in "runs" with its "group" and "seed".
"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="comfort_eval",
        description="Evaluate cabrig bags: ISO 2631-1 ride comfort, dampers, end stops, "
        "handling; repair bags whose recorder died.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="{report,repair}")
    r = sub.add_parser("report", help="evaluate bags", description=REPORT_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("bags", nargs="*", metavar="BAG", help="bag directories to evaluate")
    r.add_argument("--baseline", metavar="BAG",
                   help="reference bag: change_pct = change of av against its av, in %%")
    r.add_argument("--group", action="append", default=[], metavar="NAME=GLOB",
                   help="a case of several bags (e.g. one per seed): NAME='bags/s/less__lqr*'")
    r.add_argument("--baseline-group", metavar="NAME",
                   help="the group every group's change of av is measured against")
    r.add_argument("--json", action="store_true",
                   help="print the JSON report (design 'Evaluator JSON') instead of the table")
    r.add_argument("--plots", metavar="DIR",
                   help="write PNG plots (spectra, time traces, handling, end stops, change)")
    r.add_argument("--imu-topic", default=None, metavar="TOPIC",
                   help="IMU of the comfort evaluation (default /cab/imu/b_pillar)")
    r.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.report_parser = r  # for usage errors of `report`
    rp = sub.add_parser("repair", help="rebuild a bag whose recorder was killed",
                        description="Keep every intact chunk of the bag's MCAP, rewrite its "
                        "summary and metadata.yaml, report what was recovered and lost.")
    rp.add_argument("bag", metavar="BAG", help="bag directory")
    return p


class _Progress:
    """Progress lines on stderr for bags that take longer than a second to read."""

    def __init__(self):
        self.started = {}
        self.shown = set()

    def __call__(self, bag, fraction, sim_s):
        start = self.started.setdefault(bag, time.monotonic())
        if time.monotonic() - start < 1.0 and bag not in self.shown:
            return
        self.shown.add(bag)
        print(f"{bag}: {fraction * 100:5.1f}% read ({sim_s:.0f} s of recording)",
              file=sys.stderr, flush=True)


def _groups(parser, args) -> list:
    """The --group arguments parsed and expanded; usage errors exit 2."""
    try:
        groups = [parse_group(g) for g in args.group]
    except ValueError as exc:
        parser.error(str(exc))
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        parser.error(f"--group names must be unique, got {', '.join(names)}")
    if not args.bags and not groups:
        parser.error("report needs a BAG or a --group")
    if args.baseline_group is not None:
        if args.baseline_group not in names:
            parser.error(f"--baseline-group {args.baseline_group!r} is not a --group "
                         f"({', '.join(names) or 'none given'})")
        if args.baseline is not None:
            parser.error("--baseline and --baseline-group exclude each other")
    return groups


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "repair":
            print(repair(args.bag))
            return 0
        groups = _groups(parser.report_parser, args)
        report = build_report(args.bags, args.baseline, args.plots, args.imu_topic,
                              None if args.quiet else _Progress(), groups, args.baseline_group)
    except (EvalError, BagError, StatsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(to_json(report) if args.json else format_table(report))
    if args.plots:
        print(f"plots written to {args.plots}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
