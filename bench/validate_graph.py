"""Node-graph validation of presets on held-out seeds, with the realistic sensors.

Every (preset, road, seed) runs through scripts/rig.sh in lockstep, one graph at a time, the
plant with cab_plant.truck.REALISTIC_SENSORS (a --params-file: sensor_noise, latency, the noise
seed = the road seed; with --tuned DIR also that cabrig_tune study's chosen gains for its
preset's controller node); its bag is evaluated by comfort_eval (av from the bag's B-pillar IMU,
noisy as the graph publishes it). The same case runs in the offline twin
(cabrig_study.engine: the graph's cores in one process; record for record the graph's), cached
in the tuning's runs.jsonl (cabrig_tune's validation runs are these cases when the durations
agree).
The beyond study (cabrig_study --beyond) gives the same cases with the comfort from the exact
B-pillar acceleration. Δav is paired by seed against passive, each engine against its own
passive runs. Resumable: finished runs are kept in OUT/validate.jsonl.

    ROS_DOMAIN_ID=173 flock -n /tmp/cabrig_ros_domain_173.lock \\
        python bench/validate_graph.py --tuned tuning/semi --tuned tuning/active \\
        --roads less badly --seeds 1-8 --duration 5 --out bags/validate

On a shared machine give the graphs a ROS domain no other graph uses (two graphs in one domain
see each other's /clock): ROS_DOMAIN_ID, held by the tests' lock file convention as above.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from cab_plant.truck import REALISTIC_SENSORS
from cabrig_study.grid import case_of
from cabrig_study.presetfile import preset_params
from cabrig_study.runstore import RunStore, run_all
from cabrig_study.tune_space import seed_spec
from comfort_eval.evaluate import evaluate_bag
from comfort_eval.stats import paired_change, pm

REPO = Path(__file__).resolve().parents[1]
KINDS = ("graph", "engine")


def tuned(dirs) -> tuple[dict, dict]:
    """{preset: chosen gains} and {preset: run store} of cabrig_tune study directories."""
    gains, stores = {}, {}
    for d in dirs:
        doc = json.loads((Path(d) / "tune_report.json").read_text())
        preset = doc["settings"]["preset"]
        gains[preset], stores[preset] = doc["chosen"]["gains"], RunStore(Path(d) / "runs.jsonl")
    return gains, stores


def one(preset: str, gains: dict, road: str, seed: int, duration: float, out: Path,
        store: RunStore) -> dict:
    """The two runs of one case: graph (bag) and engine."""
    params = out / f"{preset}_s{seed}.yaml"
    params.write_text(yaml.safe_dump({"plant_node": {"ros__parameters": {
        **REALISTIC_SENSORS, "seed": seed}}, **(preset_params(preset, gains) if gains else {})},
        sort_keys=False))
    bag = out / f"{road}__{preset}__s{seed}"
    p = subprocess.run([str(REPO / "scripts" / "rig.sh"), "--scenario", road, "--controller",
                        preset, "--seed", str(seed), "--duration", f"{duration:g}",
                        "--params-file", str(params), "--bag", str(bag), "--quiet"],
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"rig.sh failed for {bag.name}: {p.stderr[-2000:]}")
    graph = evaluate_bag(bag)
    case = case_of(road, seed, None, duration, preset, gains, None, REALISTIC_SENSORS)
    engine = run_all([case], store, workers=1, progress=False)[0]
    return {"preset": preset, "road": road, "seed": seed,
            **{k: {"av": r["av"], "f_max": r["damper"]["max_force_n"],
                   "stop_max": r["end_stops"]["max_force_n"]}
               for k, r in (("graph", graph), ("engine", engine))}}


def table(runs: dict, presets, roads, seeds) -> str:
    lines = ["| preset | road | n | Δav graph [%] | Δav engine [%] | max abs(av graph - av engine) "
             "[m/s²] |", "|---|---|---|---|---|---|"]
    for preset in presets:
        if preset == "passive":
            continue
        for road in roads:
            cells = []
            for kind in KINDS:
                d = paired_change([runs[preset, road, s][kind]["av"] for s in seeds],
                                  [runs["passive", road, s][kind]["av"] for s in seeds])
                half = None if d.low is None else (d.high - d.low) / 2
                cells.append(pm(d.mean, half, "+.1f"))
            diff = max(abs(runs[p, road, s]["graph"]["av"] - runs[p, road, s]["engine"]["av"])
                       for p in (preset, "passive") for s in seeds)
            lines.append(f"| {preset} | {road} | {len(seeds)} | {' | '.join(cells)} | "
                         f"{diff:.1e} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tuned", action="append", default=[], metavar="DIR",
                   help="a cabrig_tune directory: its preset with the chosen gains (repeatable)")
    p.add_argument("--store", type=Path, metavar="FILE", help="the engine runs' cache of the "
                   "presets without --tuned (default: the first --tuned directory's runs.jsonl, "
                   "else OUT/engine_runs.jsonl)")
    p.add_argument("--presets", nargs="+", default=["passive"],
                   help="presets with their own gains (default passive, the baseline)")
    p.add_argument("--roads", nargs="+", default=["less", "badly"])
    p.add_argument("--seeds", type=seed_spec, default=(1, 2, 3, 4, 5, 6, 7, 8))
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--out", type=Path, default=Path("bags/validate"))
    a = p.parse_args(argv)
    if "passive" not in a.presets:
        p.error("--presets needs passive (the baseline)")
    seeds = tuple(range(1, a.seeds + 1)) if isinstance(a.seeds, int) else a.seeds
    a.out.mkdir(parents=True, exist_ok=True)
    gains, stores = tuned(a.tuned)
    default = (RunStore(a.store) if a.store else next(iter(stores.values()), None)
               or RunStore(a.out / "engine_runs.jsonl"))
    presets = [*a.presets, *gains]
    store = a.out / "validate.jsonl"
    runs = {}
    if store.exists():
        for line in store.read_text().splitlines():
            r = json.loads(line)
            if r.get("duration") == a.duration:
                runs[r["preset"], r["road"], r["seed"]] = r
    for preset in presets:
        for road in a.roads:
            for seed in seeds:
                if (preset, road, seed) in runs:
                    continue
                r = {**one(preset, gains.get(preset, {}), road, seed, a.duration, a.out,
                           stores.get(preset, default)), "duration": a.duration}
                runs[preset, road, seed] = r
                with store.open("a") as f:
                    f.write(json.dumps(r) + "\n")
                g, e = r["graph"]["av"], r["engine"]["av"]
                print(f"{road} {preset} s{seed}: av graph {g:.6f}, engine {e:.6f} m/s^2",
                      flush=True)
    text = table(runs, presets, a.roads, seeds)
    worst = max(abs(r["graph"]["av"] - r["engine"]["av"]) for r in runs.values())
    force = max(abs(r["graph"]["f_max"] - r["engine"]["f_max"]) for r in runs.values())
    text += (f"\nlargest abs(av graph - av engine) over all runs: {worst:.2e} m/s^2; of the peak "
             f"damper force: {force:.2e} N\n")
    (a.out / "validate.md").write_text(text)
    print(text)
    return 0 if np.isfinite(worst) else 1


if __name__ == "__main__":
    sys.exit(main())
