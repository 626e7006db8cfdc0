"""The sweep's results table: one row per run and one per grid point, as CSV and JSON.

Per point: av's mean and 95 % Student-t interval over the seeds, the change of av against passive
on the same road, speed and seed (mean of the per-seed changes with its paired t-interval,
comfort_eval.stats.paired_change) and the peaks over the point's runs: damper/actuator force,
end-stop force and stroke (max_stroke_m, None where the engine gives none).
"""

import csv
import json
from pathlib import Path

from comfort_eval.stats import mean_ci, paired_change

from .runstore import metric

# column -> dotted evaluator metric
METRICS = {
    "av": "av",
    "aw_x": "aw.x",
    "aw_y": "aw.y",
    "aw_z": "aw.z",
    "damper_max_force_n": "damper.max_force_n",
    "end_stop_max_force_n": "end_stops.max_force_n",
    "max_stroke_m": "end_stops.max_stroke_m",
}
PEAKS = ("damper_max_force_n", "end_stop_max_force_n", "max_stroke_m")


def run_rows(grid, results: dict) -> list[dict]:
    """One row per run; `results[point]` = (runs, passive runs), both in seed order."""
    rows = []
    for point, (runs, base) in results.items():
        for seed, run, b in zip(grid.seeds, runs, base, strict=True):
            row = {**point.as_dict(), "seed": seed}
            row.update({col: metric(run, m) for col, m in METRICS.items()})
            row["passive_av"] = b["av"]
            row["delta_av_pct"] = 100.0 * (run["av"] / b["av"] - 1.0)
            rows.append(row)
    return rows


def _peak(values):
    vals = [v for v in values if v is not None]
    return max(vals) if vals else None


def point_rows(grid, results: dict) -> list[dict]:
    """One row per grid point: means with 95 % intervals over the seeds and the peaks."""
    rows = []
    for point, (runs, base) in results.items():
        av = mean_ci([r["av"] for r in runs], what="av")
        d = paired_change([r["av"] for r in runs], [b["av"] for b in base])
        row = {**point.as_dict(), "n": av.n,
               "av_mean": av.mean, "av_low": av.low, "av_high": av.high,
               "passive_av_mean": mean_ci([b["av"] for b in base]).mean,
               "delta_av_pct_mean": d.mean, "delta_av_pct_low": d.low,
               "delta_av_pct_high": d.high}
        for col in PEAKS:
            row[f"{col}_peak"] = _peak(metric(r, METRICS[col]) for r in runs)
        rows.append(row)
    return rows


def write(out: Path, grid, results: dict) -> dict:
    """results.csv (per point), runs.csv (per run) and results.json (both) in `out`."""
    points, runs = point_rows(grid, results), run_rows(grid, results)
    for name, rows in (("results.csv", points), ("runs.csv", runs)):
        with (out / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    doc = {"grid": {"presets": grid.presets, "gains": grid.gains, "roads": grid.roads,
                    "seeds": grid.seeds, "speeds": grid.speeds,
                    "hardware": ["/".join(h) if h else None for h in grid.hardware],
                    "duration": grid.duration},
           "points": points, "runs": runs}
    (out / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    return doc
