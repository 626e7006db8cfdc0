"""Plots of a sweep (PNG, matplotlib Agg): the change of av against passive over a gain with its
95 % band per road, and the Pareto fronts of comfort against the peaks (actuator force, end-stop
force, stroke)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# (point column, axis label) of the fronts' x axes
PEAK_AXES = (("damper_max_force_n_peak", "peak actuator / damper force [N]"),
             ("end_stop_max_force_n_peak", "peak end-stop force [N]"),
             ("max_stroke_m_peak", "max stroke [m]"))


def pareto_front(xs, ys) -> list[int]:
    """Indices of the non-dominated points (both minimised), ordered by x."""
    order = sorted(range(len(xs)), key=lambda i: (xs[i], ys[i]))
    front, best = [], float("inf")
    for i in order:
        if ys[i] < best:
            front.append(i)
            best = ys[i]
    return front


def front_axes(ax, groups: dict, xlabel: str, ylabel: str) -> None:
    """Scatter each group's points and draw its Pareto front, its points annotated; groups:
    label -> [(x, y, annotation)]."""
    for label, pts in groups.items():
        pts = [p for p in pts if p[0] is not None and p[1] is not None]
        if not pts:
            continue
        xs, ys, notes = zip(*pts, strict=True)
        dots = ax.scatter(xs, ys, s=14, alpha=0.5)
        f = pareto_front(xs, ys)
        ax.plot([xs[i] for i in f], [ys[i] for i in f], drawstyle="steps-post", marker="o",
                ms=5, color=dots.get_facecolor()[0], alpha=1.0, label=f"{label} (front: {len(f)})")
        for i in f:
            ax.annotate(notes[i], (xs[i], ys[i]), fontsize=6, xytext=(3, 3),
                        textcoords="offset points")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _context(row: dict, gain: str, others: tuple) -> str:
    keys = [k for k in others if k != gain]
    return ", ".join(f"{row[k]:g}" if isinstance(row[k], float) else str(row[k]) for k in keys)


def delta_av_plots(out: Path, grid, points: list[dict]) -> list[Path]:
    """One PNG per preset and swept gain (more than one value): Δav [%] over the gain, a line
    with its 95 % band per road (and per value of the other varying dimensions)."""
    varying = [k for k, n in (("road", len(grid.roads)), ("speed", len(grid.speeds)),
                              ("hardware", len(grid.hardware))) if n > 1 or k == "road"]
    written = []
    for preset in grid.presets:
        for gain, values in grid.gains.items():
            if len(values) < 2:
                continue
            others = tuple(varying) + tuple(g for g in grid.gains if len(grid.gains[g]) > 1)
            lines: dict[str, list] = {}
            for row in points:
                if row["preset"] == preset:
                    lines.setdefault(_context(row, gain, others), []).append(row)
            fig, ax = plt.subplots(figsize=(6.4, 4.2))
            for label, rows in lines.items():
                rows.sort(key=lambda r: r[gain])
                x = [r[gain] for r in rows]
                ax.plot(x, [r["delta_av_pct_mean"] for r in rows], marker="o", ms=3, label=label)
                if all(r["delta_av_pct_low"] is not None for r in rows):
                    ax.fill_between(x, [r["delta_av_pct_low"] for r in rows],
                                    [r["delta_av_pct_high"] for r in rows], alpha=0.2)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_xlabel(gain)
            ax.set_ylabel("Δav against passive [%] (mean, 95 % CI)")
            ax.set_title(f"{preset}: {len(grid.seeds)} seeds, {grid.duration:g} s", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, title=" / ".join(k for k in others if k != gain),
                      title_fontsize=7)
            fig.tight_layout()
            path = out / f"delta_av_{preset}_{gain}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def pareto_plot(out: Path, grid, points: list[dict]) -> Path:
    """pareto.png: mean av against each peak, the points and the front of each road (its points
    labelled with their preset's gains)."""
    fig, axes = plt.subplots(1, len(PEAK_AXES), figsize=(13, 4.0))
    for ax, (col, label) in zip(axes, PEAK_AXES, strict=True):
        groups: dict[str, list] = {}
        for row in points:
            note = " ".join(f"{g}={row[g]:.6g}" for g in grid.gains)
            if len(grid.presets) > 1:
                note = f"{row['preset']} {note}"
            groups.setdefault(row["road"], []).append((row[col], row["av_mean"], note))
        front_axes(ax, groups, label, "mean av [m/s²]")
        if not any(row[col] is not None for row in points):
            ax.set_title("not given by the engine", fontsize=8)
    fig.tight_layout()
    path = out / "pareto.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
