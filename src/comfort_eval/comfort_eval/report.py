"""The `comfort_eval report` job: evaluate bags (against a baseline), JSON, a readable table.

`build_report(bags, baseline=None, plots_dir=None, progress=None)` evaluates the baseline first
(its av is the reference of every `change_pct`), then each bag, one at a time (a bag's arrays
are dropped before the next is read), writes the PNG plots when asked and returns
{"baseline": {"bag", "av"} | None, "runs": [record, ...]}.

With `groups` (`groups.Group`s, several bags per case: `--group NAME=GLOB`) and optionally
`baseline_group` (the name of one of them) every group bag is evaluated too (its record in
`runs` gets `group` and `seed`), the baseline group first, and the report gets
`"groups": [groups.summary(...), ...]`: av and change of av as mean with the 95 % interval.
"""

import json
import math
from pathlib import Path

from . import groups as G
from .evaluate import change_pct, evaluate_run, load_run
from .stats import pm


def build_report(bags, baseline=None, plots_dir=None, imu_topic=None, progress=None,
                 groups=(), baseline_group=None) -> dict:
    kwargs = {"imu_topic": imu_topic} if imu_topic else {}
    base = None
    if baseline is not None:
        run = load_run(Path(baseline), progress=_labelled(progress, baseline), **kwargs)
        base = {"bag": run.bag, "av": evaluate_run(run)["av"]}
        del run

    def evaluate(bag, baseline_av):
        run = load_run(Path(bag), progress=_labelled(progress, bag), **kwargs)
        record = evaluate_run(run, baseline_av)
        if plots_dir is not None:
            from . import plots  # matplotlib only when plotting

            plots.run_plots(run, record, Path(plots_dir))
        return record

    runs = [evaluate(bag, base["av"] if base else None) for bag in bags]
    if plots_dir is not None and base is not None and runs:
        from . import plots

        plots.change_chart(runs, Path(plots_dir) / "change.png")
    report = {"baseline": base, "runs": runs}
    if not groups:
        return report
    bgroup = next((g for g in groups if g.name == baseline_group), None)
    if bgroup is not None:  # first: its av (per seed) is every other group's reference
        bgroup.records = [evaluate(b, None) for b in bgroup.bags]
        for r, ref in zip(bgroup.records, G.baseline_avs(bgroup, bgroup, None), strict=True):
            r["change_pct"] = change_pct(r["av"], ref)
    for g in groups:
        if g is not bgroup:
            refs = G.baseline_avs(g, bgroup, base["av"] if base else None)
            g.records = [evaluate(b, ref) for b, ref in zip(g.bags, refs, strict=True)]
        for r, seed in zip(g.records, g.seeds, strict=True):
            r.update(group=g.name, seed=seed)
        runs += g.records
    report["groups"] = [G.summary(g, bgroup, base) for g in groups]
    if plots_dir is not None and (bgroup or base):
        from . import plots

        plots.group_change_chart(report["groups"], Path(plots_dir) / "groups_change.png")
    return report


def _labelled(progress, bag):
    if progress is None:
        return None
    return lambda fraction, sim_s: progress(str(bag), fraction, sim_s)


def _clean(value):
    """JSON-safe copy: NaN/inf become null."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_json(report: dict) -> str:
    return json.dumps(_clean(report), indent=2, allow_nan=False)


# -- the table ------------------------------------------------------------------------
def _num(v, fmt="{:.3f}", scale=1.0):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(
        v * scale)


_DEG = 180.0 / math.pi
ROWS = (
    ("controller", lambda r: r["controller"] or "-"),
    ("duration [s]", lambda r: _num(r["duration_s"], "{:.1f}")),
    ("aw x / y / z [m/s2]", lambda r: " / ".join(_num(r["aw"][a]) for a in "xyz")),
    ("av [m/s2]", lambda r: _num(r["av"])),
    ("comfort (ISO 2631-1 C)", lambda r: r["comfort"]),
    ("change of av [%]", lambda r: _num(r["change_pct"], "{:+.1f}")),
    ("VDV x / y / z [m/s1.75]", lambda r: " / ".join(_num(r["vdv"][a]) for a in "xyz")),
    ("MTVV x / y / z [m/s2]", lambda r: " / ".join(_num(r["mtvv"][a]) for a in "xyz")),
    ("crest factor x / y / z", lambda r: " / ".join(_num(r["crest_factor"][a], "{:.2f}")
                                                     for a in "xyz")),
    ("floor aw y [m/s2]", lambda r: _num(r["floor_aw_y"])),
    ("damper max / rms force [N]", lambda r: _num(r["damper"]["max_force_n"], "{:.0f}") + " / "
     + _num(r["damper"]["rms_force_n"], "{:.0f}")),
    ("damper active / dissipated [J]", lambda r: _num(r["damper"]["energy_j"], "{:.1f}") + " / "
     + _num(r["damper"]["dissipated_j"], "{:.1f}")),
    ("end stop max force [N]", lambda r: _num(r["end_stops"]["max_force_n"], "{:.0f}")),
    ("end stop contact [s]", lambda r: _num(r["end_stops"]["contact_time_s"], "{:.3f}")),
    ("max stroke [mm]", lambda r: _num(r["end_stops"]["max_stroke_m"], "{:.1f}", 1e3)),
    ("cab roll global / rel [deg]", lambda r: _num(r["handling"]["cab_roll_max_rad"], "{:.2f}",
                                                   _DEG) + " / "
     + _num(r["handling"]["cab_roll_relative_max_rad"], "{:.2f}", _DEG)),
    ("cab pitch [deg]", lambda r: _num(r["handling"]["cab_pitch_max_rad"], "{:.2f}", _DEG)),
    ("lat. acc cab / axle [m/s2]", lambda r: _num(r["handling"]["cab_lateral_acc_max_mps2"],
                                                  "{:.2f}") + " / "
     + _num(r["handling"]["front_axle_lateral_acc_max_mps2"], "{:.2f}")),
    ("steering-to-roll delay [s]", lambda r: _num(r["handling"]["roll_delay_s"], "{:.3f}")),
)


def _grid(header, rows) -> str:
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(header, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
              for r in rows]
    return "\n".join(lines)


def _pm(iv: dict | None, fmt: str) -> str:
    """'0.123 ± 0.004' from an Interval dict; the value alone, marked, when it has none."""
    if iv is None:
        return "-"
    return pm(iv["mean"], iv["half_width"], fmt) + (" (no CI)" if iv["low"] is None else "")


def format_groups(report: dict) -> str:
    """One row per group (mean ± 95 % half-width over its bags), then its bags."""
    gs = report["groups"]
    rows = [[g["name"], str(g["n"]), ",".join("-" if s is None else str(s) for s in g["seeds"]),
             _pm(g["av"], ".4f"), _pm(g["change_pct"], "+.1f"),
             "-" if g["change_pct"] is None or g["change_pct"]["low"] is None else
             f"[{g['change_pct']['low']:+.1f}, {g['change_pct']['high']:+.1f}]",
             g["pairing"] or "-"] for g in gs]
    out = ["groups: mean ± half-width of the 95 % Student-t interval over the group's bags",
           _grid(["group", "n", "seeds", "av [m/s2]", "change of av [%]", "95 % CI [%]",
                  "change method"], rows), ""]
    bag_rows = [[r["group"], Path(r["bag"]).name, "-" if r["seed"] is None else str(r["seed"]),
                 _num(r["av"], "{:.4f}"), _num(r["change_pct"], "{:+.1f}")]
                for r in report["runs"] if "group" in r]
    out.append(_grid(["group", "bag", "seed", "av [m/s2]", "change of av [%]"], bag_rows))
    return "\n".join(out)


def format_table(report: dict) -> str:
    """Metrics as rows, one column per bag; then each run's segments; then the groups."""
    runs = [r for r in report["runs"] if "group" not in r]
    out = []
    if report.get("baseline"):
        b = report["baseline"]
        out.append(f"baseline: {b['bag']} (av {b['av']:.3f} m/s2)")
    if report.get("groups"):
        out.append(format_groups(report))
    if not runs:
        return "\n".join(out)
    header = ["metric"] + [Path(r["bag"]).name for r in runs]
    out.append(_grid(header, [[name] + [f(r) for r in runs] for name, f in ROWS]))
    for r in runs:
        if len(r["segments"]) > 1:
            seg_rows = [[s["controller"], _num(s["start_s"], "{:.2f}"), _num(s["end_s"], "{:.2f}"),
                         *(_num(s["aw"][a]) for a in "xyz"), _num(s["av"]), s["comfort"],
                         _num(s["change_pct"], "{:+.1f}")] for s in r["segments"]]
            out.append(f"\nsegments of {Path(r['bag']).name}:")
            out.append(_grid(["controller", "from [s]", "to [s]", "aw x", "aw y", "aw z", "av",
                              "comfort", "change [%]"], seg_rows))
    return "\n".join(out)
