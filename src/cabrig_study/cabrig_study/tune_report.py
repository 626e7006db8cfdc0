"""The tuning's result: the Pareto set on the held-out validation seeds, the chosen trade-off as a
preset parameters file, a report (JSON, markdown table on stdout) and a plot.

Validated: the feasible Pareto trials (the candidates; all of them with --validate-all, the
chosen one alone with --validate-chosen). The choice (documented in docs/tuning.md): among the
Pareto-optimal trials (three objectives on the training seeds), the feasible ones (every
constraint <= 0: peak actuator force at most the force limit, peak end-stop force at most
passive's on the same training runs, the constraint cases' metrics at most passive's); of
these the one with the lowest first objective (mean av or mean Δav). It is chosen on the
training seeds only; the validation numbers report it.
"""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from optuna.trial import TrialState  # noqa: E402

from comfort_eval.stats import mean_ci, paired_change  # noqa: E402

from .presetfile import write_preset_file  # noqa: E402
from .runstore import metric  # noqa: E402


def _peak(runs, name: str) -> float:
    return max(metric(r, name) for r in runs)


def _validation(val: list, passive_val: list) -> dict:
    av = mean_ci([r["av"] for r in val], what="validation av")
    d = paired_change([r["av"] for r in val], [r["av"] for r in passive_val])
    return {"av": av.as_dict(), "delta_av_pct": d.as_dict(),
            "end_stop_peak_n": _peak(val, "end_stops.max_force_n"),
            "actuator_peak_n": _peak(val, "damper.max_force_n")}


def _row(trial, feasible: bool, validation: dict | None) -> dict:
    a = trial.user_attrs
    return {"trial": trial.number, "gains": dict(trial.params), "feasible": feasible,
            "train": {"objective": trial.values[0], "av_mean": a.get("av_mean", trial.values[0]),
                      "end_stop_peak_n": trial.values[1], "actuator_peak_n": trial.values[2],
                      "delta_av_pct": a.get("delta_av_pct"),
                      "constraint_cases": a.get("constraint_cases")},
            "validation": validation}


def feasible(trial, limits: tuple) -> bool:
    """Every constraint of the trial <= 0 (a trial of a study without them: within the force
    limit and passive's end-stop peak)."""
    c = trial.user_attrs.get("constraints")
    if c is not None:
        return all(v <= 0 for v in c)
    return trial.values[2] <= limits[0] and trial.values[1] <= limits[1]


def _table(rows: list, chosen) -> str:
    head = ("| trial | gains | train av [m/s²] | train Δav [%] | train peak force / end stop [N] "
            "| validation Δav [%] (95 % CI) | validation peak force / end stop [N] |\n"
            "|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        t, v = r["train"], r["validation"]
        if v is None:
            ci = peaks = "not run"
        else:
            d = v["delta_av_pct"]
            ci = f"{d['mean']:+.1f} [{d['low']:+.1f}, {d['high']:+.1f}]" \
                if d["low"] is not None else f"{d['mean']:+.1f}"
            peaks = f"{v['actuator_peak_n']:.0f} / {v['end_stop_peak_n']:.0f}"
        mark = " (chosen)" if chosen is r else ("" if r["feasible"] else " (over a limit)")
        gains = ", ".join(f"{k} = {x:.4g}" for k, x in r["gains"].items())
        lines.append(f"| {r['trial']}{mark} | {gains} | {t['av_mean']:.4f} | "
                     f"{t['delta_av_pct']:+.1f} | {t['actuator_peak_n']:.0f} / "
                     f"{t['end_stop_peak_n']:.0f} | {ci} | {peaks} |")
    return head + "\n".join(lines)


def _plot(path: Path, trials: list, rows: list, chosen, limits: tuple, dav: bool) -> None:
    pareto = {r["trial"] for r in rows}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, k, lim, label in ((axes[0], 2, limits[0], "peak actuator force [N]"),
                              (axes[1], 1, limits[1], "peak end-stop force [N]")):
        rest = [t for t in trials if t.number not in pareto]
        ax.scatter([t.values[k] for t in rest], [t.values[0] for t in rest], s=12, c="0.6",
                   label="trials (training)")
        ax.scatter([t.values[k] for t in trials if t.number in pareto],
                   [t.values[0] for t in trials if t.number in pareto], s=22, c="C0",
                   label="Pareto set (training)")
        vk = "actuator_peak_n" if k == 2 else "end_stop_peak_n"
        checked = [r["validation"] for r in rows if r["validation"]]
        ax.scatter([v[vk] for v in checked],
                   [v["delta_av_pct"]["mean"] if dav else v["av"]["mean"] for v in checked], s=22,
                   facecolors="none",
                   edgecolors="C1", label="Pareto set (validation seeds)")
        if chosen is not None:
            ax.scatter([chosen["train"][vk]], [chosen["train"]["objective"]], marker="*", s=160,
                       c="C3", label=f"chosen: trial {chosen['trial']}")
        ax.axvline(lim, color="C3", lw=0.8, ls="--", label="limit of the choice")
        ax.set_xlabel(label)
        ax.set_ylabel("mean Δav against passive [%]" if dav else "mean av [m/s²]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(study, tuning, out: Path, progress: bool = True, which: str = "candidates") -> int:
    """Validate the Pareto set (`which`: the feasible trials, "all", or the "chosen" one),
    choose, write the files; exit status (1: nothing chosen)."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not trials:
        print("cabrig_tune: the study has no complete trial yet")
        return 1
    passive_train = tuning.runs("passive", {}, tuning.train, progress)
    limits = (tuning.force_limit, _peak(passive_train, "end_stops.max_force_n"))
    passive_val = tuning.runs("passive", {}, tuning.val, progress)
    rows, chosen = [], None
    for t in sorted(study.best_trials, key=lambda t: t.values[0]):
        ok = feasible(t, limits)
        first = ok and chosen is None
        val = None
        if which == "all" or (ok and which == "candidates") or first:
            val = _validation(tuning.runs(tuning.preset, dict(t.params), tuning.val, progress),
                              passive_val)
        rows.append(_row(t, ok, val))
        if first:
            chosen = rows[-1]
    doc = {"study": study.study_name, "settings": tuning.settings,
           "validation_seeds": list(tuning.val), "complete_trials": len(trials),
           "rule": f"lowest training {study.metric_names[0] if study.metric_names else 'av'} "
                   "among the feasible Pareto trials: peak actuator force <= force_limit_n, "
                   "peak end-stop force <= passive's (training runs), the constraint cases' "
                   "metrics <= passive's",
           "force_limit_n": limits[0], "passive_end_stop_peak_n": limits[1],
           "passive_train_av_mean": mean_ci([r["av"] for r in passive_train]).mean,
           "chosen": chosen, "pareto": rows}
    (out / "tune_report.json").write_text(json.dumps(doc, indent=1) + "\n")
    _plot(out / "tune_pareto.png", trials, rows, chosen, limits,
          tuning.settings["objective"] == "dav")
    print(f"{study.study_name}: {len(trials)} complete trials, Pareto set of {len(rows)} "
          f"(validation seeds {tuning.val[0]}..{tuning.val[-1]})\n")
    print(_table(rows, chosen))
    if chosen is None:
        print(f"\nno Pareto trial is feasible (peak actuator force <= {limits[0]:g} N, "
              f"end-stop peak <= passive's {limits[1]:g} N, the constraint cases): no preset "
              "file written")
        return 1
    path = out / f"{tuning.preset}_tuned.yaml"
    write_preset_file(path, tuning.preset, chosen["gains"],
                      f"cabrig_tune study {study.study_name}, trial {chosen['trial']}: "
                      f"{doc['rule']}\nrun it: scripts/rig.sh --controller {tuning.preset} "
                      f"--params-file {path.name} ...")
    print(f"\nchosen: trial {chosen['trial']} -> {path}")
    return 0
