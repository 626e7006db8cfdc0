"""The study beyond the thesis (`./run.sh --beyond`, docs/study.md#beyond-the-thesis).

For the semi-active and the active systems, three rows: the thesis's law on the thesis's ideal
hardware with exact sensors, the same law on the realistic hardware (`semi_active`, `active`)
with the realistic sensors (cab_plant.truck.REALISTIC_SENSORS), and the tuned preset
(`tuned_semi`, `tuned_active`) on the realistic hardware and sensors; passive on the passive
hardware is the baseline of every row. The random roads run on seeds the tuning never saw
(cabrig_tune trained on 101-104, docs/controllers.md#tuning): passive and the tuned rows on
--seeds, the thesis's law's rows on the first --thesis-seeds of them; the long dip and the 1 s
lane change (flat roads) once.
Offline (cabrig_study.offline.run_case), on `--jobs` processes. Writes beyond.md (every number
as the mean over the seeds with its 95 % Student-t interval, Δav paired by seed, and the
issue's targets met or missed), beyond.json, the Pareto plot of comfort against peak force
and the long dip's end-stop traces.
"""

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from cab_plant.truck import REALISTIC_SENSORS
from comfort_eval.stats import mean_ci, pm
from road_rig.scenarios import build

from .launch.options import default_configuration
from .offline import at_least_one, run_case

ROADS = ("less", "badly")
# (system, row label, preset, hardware, realistic sensors)
ROWS = (
    ("semi", "thesis law, ideal hardware", "skyhook_semi_c5", "semi_active_ideal", False),
    ("semi", "thesis law, realistic hardware", "skyhook_semi_c5", "semi_active", True),
    ("semi", "tuned law, realistic hardware", "tuned_semi", "semi_active", True),
    ("active", "thesis law, ideal hardware", "skyhook_active_c20", "active_ideal", False),
    ("active", "thesis law, realistic hardware", "skyhook_active_c20", "active", True),
    ("active", "tuned law, realistic hardware", "tuned_active", "active", True),
)
PASSIVE = ("passive", "passive", "passive", "passive", False)
# the targets: dav [%] on less, badly; peak actuator force [N] (active)
TARGETS = {"semi": {"less": -25.0, "badly": -15.0, "f_max": None},
           "active": {"less": -40.0, "badly": -35.0, "f_max": 3900.0}}
FLAT = ("long_dip", "lane_change_1s")


def _job(args) -> tuple:
    key, scenario, seed, preset, hardware, realistic, duration = args
    sc = build(scenario, seed=seed)
    r = run_case(preset, sc, hardware, duration or sc.default_duration,
                 configuration=default_configuration(scenario),
                 sensors=REALISTIC_SENSORS if realistic else None, noise_seed=seed)
    out = {"av": r.av, "f_max": r.max_force_n, "stop_max": r.max_stop_force_n,
           "stop_s": r.stop_contact_s, "roll_max": r.max_roll_rad}
    if scenario == "long_dip":
        out["stop_trace"] = r.stop_trace.tolist()
    return key, out


def row_seeds(label: str, seeds, thesis_seeds: int) -> list[int]:
    """The seeds a row runs on: the thesis's law's rows on the first thesis_seeds only."""
    return seeds[:thesis_seeds] if label.startswith("thesis") else seeds


def jobs(seeds, duration: float, thesis_seeds: int, rows=ROWS) -> list[tuple]:
    out = []
    for row in (PASSIVE, *rows):
        _, label, preset, hw, real = row
        for road in ROADS:
            out += [((row[0], label, road, s), road, s, preset, hw, real, duration)
                    for s in row_seeds(label, seeds, thesis_seeds)]
        out += [((row[0], label, sc, seeds[0]), sc, seeds[0], preset, hw, real, None)
                for sc in FLAT]
    return out


def summarise(runs: dict, seeds, thesis_seeds: int, rows=ROWS) -> dict:
    """Per row and road: av, dav (paired by seed), F_max, end stops, roll; intervals."""
    out = {}
    all_seeds = seeds
    for system, label, *_ in rows:
        row = {}
        seeds = row_seeds(label, all_seeds, thesis_seeds)
        for road in ROADS:
            base = [runs["passive", "passive", road, s]["av"] for s in seeds]
            mine = [runs[system, label, road, s] for s in seeds]
            dav = [100 * (m["av"] / b - 1) for m, b in zip(mine, base, strict=True)]
            row[road] = {"dav": mean_ci(dav, what="dav"), "av": mean_ci([m["av"] for m in mine]),
                         "f_max": mean_ci([m["f_max"] for m in mine]),
                         "f_max_all": max(m["f_max"] for m in mine),
                         "stop_max": max(m["stop_max"] for m in mine), "n": len(seeds)}
        for sc in FLAT:
            b, m = runs["passive", "passive", sc, seeds[0]], runs[system, label, sc, seeds[0]]
            row[sc] = {"dav": 100 * (m["av"] / b["av"] - 1), "stop_max": m["stop_max"],
                       "stop_max_passive": b["stop_max"], "roll_max": m["roll_max"],
                       "roll_max_passive": b["roll_max"], "f_max": m["f_max"]}
        out[system, label] = row
    return out


def _iv(i) -> str:
    h = None if i.low is None else (i.high - i.low) / 2
    return pm(i.mean, h, "+.1f")


def targets(summary: dict) -> list[tuple[str, str, str, bool]]:
    """(target, measured, verdict text, met) of the issue's targets for the tuned rows."""
    out = []
    for system, t in TARGETS.items():
        row = summary[system, "tuned law, realistic hardware"]
        for road in ROADS:
            i = row[road]["dav"]
            met = i.mean <= t[road]
            out.append((f"tuned_{system}: dav on {road} <= {t[road]:+.0f} %", _iv(i) + " %",
                        "met" if met else f"missed by {i.mean - t[road]:.1f} points", met))
        if t["f_max"]:
            f = max(row[r]["f_max_all"] for r in ROADS)
            f = max(f, row["long_dip"]["f_max"])
            out.append((f"tuned_{system}: peak actuator force <= {t['f_max']:.0f} N",
                        f"{f:.0f} N", "met" if f <= t["f_max"] else "missed", f <= t["f_max"]))
        d = row["long_dip"]
        met = d["stop_max"] <= d["stop_max_passive"] and d["dav"] < 0
        out.append((f"tuned_{system}: long dip end-stop peak <= passive, av improved",
                    f"{d['stop_max']:.0f} N (passive {d['stop_max_passive']:.0f} N), "
                    f"dav {d['dav']:+.1f} %", "met" if met else "missed", met))
        lc = row["lane_change_1s"]
        met = lc["roll_max"] <= lc["roll_max_passive"]
        out.append((f"tuned_{system}: 1 s lane change peak roll <= passive",
                    f"{np.degrees(lc['roll_max']):.2f} deg (passive "
                    f"{np.degrees(lc['roll_max_passive']):.2f} deg)",
                    "met" if met else "missed", met))
    return out


def report(summary: dict, seeds, duration: float) -> str:
    lines = [f"Offline, held-out seeds {', '.join(map(str, seeds))} (n per row in the table), "
             f"{duration:g} s per random road; mean ± 95 % t-interval half-width; dav paired by "
             "seed against passive; F_max the mean over the seeds of each run's largest corner "
             "force.", "",
             "| system | row | n | dav less [%] | dav badly [%] | F_max less [N] | F_max badly [N] "
             "| long dip: dav [%], stop peak [N] | lane change 1 s: peak roll [deg] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (system, label), row in summary.items():
        d, lc = row["long_dip"], row["lane_change_1s"]
        lines.append(
            f"| {system} | {label} | {row['less']['n']} | {_iv(row['less']['dav'])} | "
            f"{_iv(row['badly']['dav'])} | {_pmf(row['less']['f_max'])} | "
            f"{_pmf(row['badly']['f_max'])} | "
            f"{d['dav']:+.1f}, {d['stop_max']:.0f} (passive {d['stop_max_passive']:.0f}) | "
            f"{np.degrees(lc['roll_max']):.2f} "
            f"(passive {np.degrees(lc['roll_max_passive']):.2f}) |")
    lines += ["", "| target | measured | verdict |", "|---|---|---|"]
    lines += [f"| {t} | {m} | {v} |" for t, m, v, _ in targets(summary)]
    return "\n".join(lines) + "\n"


def _hw(i):
    return None if i.low is None else (i.high - i.low) / 2


def _pmf(i) -> str:
    return pm(i.mean, _hw(i), ".0f")


def pareto_plot(summary: dict, out: Path) -> None:
    """Comfort (dav) against peak force per row: colour the row, marker the road."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for n, ((system, label), row) in enumerate(summary.items()):
        for road, marker in (("less", "o"), ("badly", "s")):
            f, d = row[road]["f_max"], row[road]["dav"]
            ax.errorbar(f.mean, d.mean, yerr=_hw(d) or 0, xerr=_hw(f) or 0, fmt=marker,
                        color=f"C{n}", label=f"{system}: {label}, {road}", capsize=3)
    ax.set_xlabel("peak corner force F_max [N]")
    ax.set_ylabel("dav against passive [%]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "beyond_pareto.png", dpi=120)


def long_dip_plot(summary: dict, runs: dict, seeds, out: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for key in [("passive", "passive")] + list(summary):
        tr = np.asarray(runs[(*key, "long_dip", seeds[0])]["stop_trace"])
        ax.plot(np.arange(tr.size) * 0.0025, tr / 1e3, label=" ".join(key))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("largest end-stop force [kN]")
    ax.legend(fontsize=6)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "beyond_long_dip.png", dpi=120)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="cabrig_study --beyond", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=at_least_one, default=8, help="held-out seeds 1..N")
    p.add_argument("--duration", type=float, default=10.0, help="s per random-road run")
    p.add_argument("--thesis-seeds", type=at_least_one, default=4,
                   help="seeds of the thesis's law's rows (the first N of --seeds)")
    p.add_argument("--jobs", type=at_least_one, default=2)
    p.add_argument("--tuned-only", action="store_true",
                   help="only the tuned rows (and passive): after a retuning")
    p.add_argument("--out", default="bags/beyond/report")
    a = p.parse_args(argv)
    seeds = list(range(1, a.seeds + 1))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = tuple(r for r in ROWS if r[1].startswith("tuned")) if a.tuned_only else ROWS
    todo = jobs(seeds, a.duration, a.thesis_seeds, rows)
    runs = {}
    with ProcessPoolExecutor(a.jobs) as pool:
        for i, (key, res) in enumerate(pool.map(_job, todo), 1):
            runs[key] = res
            print(f"beyond: {i}/{len(todo)} {key}: av {res['av']:.4f}", flush=True)
    summary = summarise(runs, seeds, a.thesis_seeds, rows)
    text = report(summary, seeds, a.duration)
    (out / "beyond.md").write_text(text)
    (out / "beyond.json").write_text(json.dumps(
        {" | ".join(map(str, k)): {n: v for n, v in r.items() if n != "stop_trace"}
         for k, r in runs.items()}, indent=1))
    pareto_plot(summary, out)
    long_dip_plot(summary, runs, seeds, out)
    print(text)
    return 0
