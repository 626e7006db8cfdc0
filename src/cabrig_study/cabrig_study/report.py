"""The study report: tables next to the thesis's numbers, the checked findings, plots.

Writes into `<study>/report/`: `report.md` (markdown), `results.json` (every evaluated run, the
comfort table with its statistics over the seeds, every finding), `comfort_change.png` (the
Figure 6.1 comparison, with 95 % error bars) and `max_force.png`.
"""

import json
import math
from pathlib import Path

from comfort_eval.stats import CONFIDENCE, pm

from .findings import check_all
from .plan import BENCHMARK, LANE_CHANGES, LONG_DIP, ROADS
from .results import cases, max_force_kn
from .thesis import THESIS

COMFORT_HEADER = ("| road | preset | hardware | n | av [m/s²] | Δav sim [%] | Δav thesis [%] "
                  "| F_max sim [kN] | F_max thesis [kN] | thesis tables |")
STATS_NOTE = (f"Each case ran on n road seeds; a value is the mean over the seeds ± the half-width "
              f"of its {CONFIDENCE * 100:g} % Student-t confidence interval (no ± when n = 1: no "
              "interval). Δav is the mean of the per-seed changes against the passive run of the "
              "same road and seed, with the t-interval of those paired changes "
              "(comfort_eval.stats); F_max the mean of the per-seed maxima.")


def _num(v, fmt):
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _pm(iv, fmt):
    """'0.1484 ± 0.0031', '0.1484' (n = 1), 'n/a' (no value)."""
    return "n/a" if iv is None else pm(iv.mean, iv.half_width, fmt)


def _ci(iv):
    return None if iv is None or iv.low is None else [iv.low, iv.high]


def comfort_rows(results) -> list[dict]:
    """The comfort table: one row per (road, preset) on the less / badly maintained road, the
    statistics over its seeds (`av`, `change_pct`, `max_force_kn` are the means)."""
    rows = []
    by_case = cases(results)
    for road in ROADS:
        for c in (c for (s, _), c in by_case.items() if s == road):
            t = THESIS.get(c.preset)
            rows.append({
                "road": road, "preset": c.preset, "hardware": c.hardware,
                "n": c.av.n, "seeds": c.seeds,
                "av": c.av.mean, "av_ci": _ci(c.av),
                "change_pct": c.change.mean, "change_ci": _ci(c.change),
                "change_method": c.change.method,
                "thesis_change_pct": t.change_pct[road] if t else (0.0 if c.preset ==
                                                                   BENCHMARK else None),
                "max_force_kn": None if c.max_force_kn is None else c.max_force_kn.mean,
                "max_force_ci": _ci(c.max_force_kn),
                "thesis_max_force_kn": t.max_force_kn[road] if t else None,
                "tables": f"{t.comfort_table}, {t.force_table}" if t else "benchmark (ch. 3)",
                "_case": c,
            })
    return rows


def comfort_table(rows) -> str:
    lines = [COMFORT_HEADER, "|" + "---|" * 10]
    for r in rows:
        c = r["_case"]
        lines.append(
            f"| {r['road']} | {r['preset']} | {r['hardware']} | {r['n']} | {_pm(c.av, '.4f')} "
            f"| {_pm(c.change, '+.1f')} | {_num(r['thesis_change_pct'], '+.1f')} "
            f"| {_pm(c.max_force_kn, '.2f')} | {_num(r['thesis_max_force_kn'], '.2f')} "
            f"| {r['tables']} |")
    return "\n".join(lines)


def _yerr(rows, key):
    """Error-bar half-lengths (0 where there is no interval) of a row key's interval."""
    return [0.0 if r is None or r[key] is None else (r[key][1] - r[key][0]) / 2 for r in rows]


def _handling_table(results) -> str:
    rows = [r for r in results if r["scenario"] in LANE_CHANGES]
    if not rows:
        return ""
    lines = ["| lane change | preset | peak cab roll [mrad] | roll delay [s] "
             "| peak roll rel. chassis [mrad] | peak cab pitch [mrad] |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        h = r.get("handling") or {}
        lines.append(f"| {r['scenario']} | {r['preset']} | {_mrad(h.get('cab_roll_max_rad'))} | "
                     f"{_num(h.get('roll_delay_s'), '.3f')} | "
                     f"{_mrad(h.get('cab_roll_relative_max_rad'))} | "
                     f"{_mrad(h.get('cab_pitch_max_rad'))} |")
    return "\n".join(lines)


def _long_dip_table(results) -> str:
    rows = [r for r in results if r["scenario"] == LONG_DIP]
    if not rows:
        return ""
    lines = ["| preset | end-stop peak [kN] | contact time [s] | max stroke [mm] "
             "| F_max damper [kN] |", "|---|---|---|---|---|"]
    for r in rows:
        e = r.get("end_stops") or {}
        lines.append(f"| {r['preset']} | {_num(_kn(e.get('max_force_n')), '.2f')} | "
                     f"{_num(e.get('contact_time_s'), '.3f')} | "
                     f"{_num(_mm(e.get('max_stroke_m')), '.1f')} | "
                     f"{_num(max_force_kn(r), '.2f')} |")
    return "\n".join(lines)


def _mrad(v):
    return _num(None if v is None else abs(v) * 1e3, ".2f")


def _kn(v):
    return None if v is None else v / 1e3


def _mm(v):
    return None if v is None else v * 1e3


def plot_comfort(rows, path: Path) -> None:
    """Grouped bars: Δav of every controller, simulation next to thesis, per road (Fig. 6.1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    presets = list(dict.fromkeys(r["preset"] for r in rows if r["preset"] != BENCHMARK))
    fig, axes = plt.subplots(1, len(ROADS), figsize=(5 + 0.9 * len(presets), 4.2), sharey=True,
                             squeeze=False)
    for ax, road in zip(axes[0], ROADS, strict=True):
        by = {r["preset"]: r for r in rows if r["road"] == road}
        xs = range(len(presets))
        sim = [by[p]["change_pct"] if p in by else math.nan for p in presets]
        th = [by[p]["thesis_change_pct"] if p in by and by[p]["thesis_change_pct"] is not None
              else math.nan for p in presets]
        ax.bar([x - 0.2 for x in xs], sim, 0.4,
               label=f"cabrig (mean, {CONFIDENCE * 100:g} % CI)", color="#1f77b4",
               yerr=_yerr([by.get(p) for p in presets], "change_ci"), capsize=3,
               error_kw={"lw": 1})
        ax.bar([x + 0.2 for x in xs], th, 0.4, label="thesis (Tables 5.1-5.9)", color="#bbbbbb")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(list(xs))
        ax.set_xticklabels(presets, rotation=35, ha="right", fontsize=8)
        ax.set_title(f"{road} maintained road")
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("change of av against passive [%]")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=2, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_force(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for road, marker in zip(ROADS, ("o", "s"), strict=True):
        pts = [r for r in rows if r["road"] == road and r["thesis_max_force_kn"] is not None
               and r["max_force_kn"] is not None]
        if pts:
            ax.errorbar([r["thesis_max_force_kn"] for r in pts], [r["max_force_kn"] for r in pts],
                        yerr=_yerr(pts, "max_force_ci"), fmt=marker, capsize=3,
                        label=f"{road} road")
    lim = max([1.0] + [max(r["max_force_kn"] or 0, r["thesis_max_force_kn"] or 0) for r in rows])
    ax.plot([0, lim], [0, lim], "k--", lw=0.8, label="equal")
    ax.set_xlabel("max damper force, thesis [kN]")
    ax.set_ylabel(f"max damper force, cabrig [kN] (mean, {CONFIDENCE * 100:g} % CI)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(results: list[dict], study_dir: Path, title: str, notes: list[str]):
    """Write report.md, results.json and the plots; returns (report.md path, comfort rows,
    findings)."""
    out = study_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    rows = comfort_rows(results)
    findings = check_all(results)
    md = [f"# {title}", "", *notes, ""]
    if rows:
        plot_comfort(rows, out / "comfort_change.png")
        plot_force(rows, out / "max_force.png")
        md += ["## Comfort: change of av against passive, and the max damper force", "",
               "av: ISO 2631-1 combined weighted r.m.s. at the driver's B-pillar (k = 1, 1, 1); "
               "Δav against the passive run on the same road and seed; F_max: the largest "
               "|force| of any of the four cab actuators. Thesis columns: Ekberg & Hansson "
               "(2015), tables as listed (one realisation each).", "", STATS_NOTE, "",
               comfort_table(rows), "",
               "![change of av](comfort_change.png)", "", "![max force](max_force.png)", ""]
    for head, table in (("Handling: lane changes", _handling_table(results)),
                        ("Case 6: the long dip", _long_dip_table(results))):
        if table:
            md += [f"## {head}", "", "A deterministic scenario (the seed does not change it): "
                   "one run per preset, on the study's first seed.", "", table, ""]
    md += ["## The thesis's findings, checked", ""]
    for f in findings:
        md += [f"### {f.cases}: **{f.status}**", "", f"*Thesis:* {f.claim}", "",
               f"*Criterion:* {f.criterion}.", "", *[f"- {e}" for e in f.evidence], ""]
        if f.why:
            md += [f"*Why:* {f.why}", ""]
    path = out / "report.md"
    path.write_text("\n".join(md))
    (out / "results.json").write_text(json.dumps(
        {"title": title, "confidence": CONFIDENCE, "statistics": STATS_NOTE, "runs": results,
         "comfort_table": [{k: v for k, v in r.items() if k != "_case"} for r in rows],
         "findings": [f.__dict__ for f in findings]}, indent=1, default=_json_default))
    return path, rows, findings


def _json_default(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    return str(v)
