"""PNG plots of an evaluated run (matplotlib, Agg backend), no rclpy.

Per bag `<name>`: `<name>_spectra.png` (PSD of the raw and weighted B-pillar accelerations per
axis, Welch, 8 s segments), `<name>_time.png` (weighted accelerations and their 1 s running
r.m.s., controller switches marked), `<name>_handling.png` (cab roll global/relative, cab pitch,
steering, as thesis Figures 5.1-5.2; when the bag has the cab IMU) and `<name>_end_stops.png`
(end-stop forces and strokes per corner, as Figures 5.16-5.17; when a stop was touched).
Across bags with a baseline: `change.png`, the change of av in percent (thesis Figure 6.1).
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import welch  # noqa: E402

from cabrig_common import names as N  # noqa: E402

from .evaluate import RunData, weighted_signals  # noqa: E402
from .iso2631 import AXIS_WEIGHTING  # noqa: E402
from .metrics import AXES  # noqa: E402

_DEG = 180.0 / np.pi


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mark_switches(ax, run: RunData):
    for t, name in run.switches[1:]:
        ax.axvline(t, color="k", lw=0.8, ls="--")
        ax.annotate(name, (t, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                    rotation=90, va="top", ha="right")


def spectra(run: RunData, w: dict, path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    acc = run.imu.cols["acc"]
    nper = int(min(len(run.imu.t), 8 * run.fs))
    for i, (ax, a) in enumerate(zip(axes, AXES, strict=True)):
        f, p_raw = welch(acc[:, i] - acc[:, i].mean(), run.fs, nperseg=nper)
        _, p_w = welch(w[a], run.fs, nperseg=nper)
        ax.loglog(f[1:], p_raw[1:], lw=0.8, color="0.6", label="unweighted")
        ax.loglog(f[1:], p_w[1:], lw=1.0, label=f"W{AXIS_WEIGHTING[a]} weighted")
        ax.set_ylabel(f"PSD {a} [(m/s2)2/Hz]")
        ax.set_xlim(0.3, run.fs / 2)
        top = max(p_raw[1:].max(), p_w[1:].max(), 1e-30)
        ax.set_ylim(top * 1e-8, top * 3)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"{Path(run.bag).name}: {run.imu_topic} acceleration spectra")
    axes[-1].set_xlabel("frequency [Hz]")
    return _save(fig, path)


def time_traces(run: RunData, w: dict, running: dict, path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    t = run.imu.t - run.imu.t[0]
    for ax, a in zip(axes, AXES, strict=True):
        ax.plot(t, w[a], lw=0.5, label=f"a_w{a}")
        ax.plot(t, running[a], lw=1.2, label="1 s running r.m.s.")
        ax.set_ylabel(f"{a} [m/s2]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        _mark_switches(ax, run)
    axes[0].set_title(f"{Path(run.bag).name}: weighted accelerations at {run.imu_topic}")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def handling(run: RunData, path: Path) -> Path | None:
    cab = run.series.get(N.IMU_CAB_COG)
    if cab is None or cab.t.size < 2:
        return None
    chassis = run.series.get(N.IMU_CHASSIS_COG)
    steering = run.series.get(N.STEERING)
    roll, pitch = cab.cols["roll"], cab.cols["pitch"]
    t0 = run.imu.t[0]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(cab.t - t0, roll * _DEG, label="cab roll (global)")
    if chassis is not None and chassis.t.size > 1:
        c_roll = chassis.cols["roll"]
        axes[0].plot(cab.t - t0, (roll - np.interp(cab.t, chassis.t, c_roll)) * _DEG,
                     label="cab roll (relative chassis)")
    axes[0].set_ylabel("roll [deg]")
    axes[1].plot(cab.t - t0, pitch * _DEG, label="cab pitch")
    axes[1].set_ylabel("pitch [deg]")
    if steering is not None and steering.t.size:
        axes[2].plot(steering.t - t0, steering.cols["position"][:, 0] * _DEG,
                     label="steering wheel")
    axes[2].set_ylabel("steering [deg]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        _mark_switches(ax, run)
    axes[0].set_title(f"{Path(run.bag).name}: handling")
    return _save(fig, path)


def end_stops(run: RunData, path: Path) -> Path | None:
    stops = run.series.get(N.END_STOPS)
    if stops is None or stops.t.size == 0 or not np.any(stops.cols["effort"] != 0):
        return None
    applied = run.series.get(N.DAMPER_APPLIED)
    t0 = run.imu.t[0]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, c in enumerate(N.CORNERS):
        axes[0].plot(stops.t - t0, stops.cols["effort"][:, i] * 1e-3, label=c)
        if applied is not None and applied.t.size:
            axes[1].plot(applied.t - t0, applied.cols["position"][:, i] * 1e3, label=c)
    axes[0].set_ylabel("end-stop force [kN]")
    axes[1].set_ylabel("stroke [mm]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncol=4)
    axes[0].set_title(f"{Path(run.bag).name}: bump (+) / rebound (-) stops")
    return _save(fig, path)


def run_plots(run: RunData, record: dict, out_dir: Path) -> list:
    """Every plot of one run into `out_dir`; returns the paths written."""
    w, running = weighted_signals(run)
    stem = Path(run.bag).name
    paths = [spectra(run, w, out_dir / f"{stem}_spectra.png"),
             time_traces(run, w, running, out_dir / f"{stem}_time.png"),
             handling(run, out_dir / f"{stem}_handling.png"),
             end_stops(run, out_dir / f"{stem}_end_stops.png")]
    return [p for p in paths if p is not None]


def _change_bars(labels, values, path: Path, title: str, errors=None) -> Path:
    values = [v if v is not None else 0.0 for v in values]
    fig, ax = plt.subplots(figsize=(max(5, 0.9 * len(values) + 2), 4))
    bars = ax.bar(range(len(values)), values, yerr=errors, capsize=4 if errors else 0,
                  color=["tab:green" if v < 0 else "tab:red" for v in values])
    if errors:  # beside the error bar, which runs through the bar's middle
        for b, v in zip(bars, values, strict=True):
            ax.annotate(f"{v:+.1f}", (b.get_x() + 0.75 * b.get_width(), v / 2), fontsize=8,
                        ha="center", va="center")
    else:
        ax.bar_label(bars, fmt="%+.1f", fontsize=8)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(range(len(values)), labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("change of comfort value av [%]")
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, path)


def change_chart(runs: list, path: Path) -> Path:
    """Bar chart of change_pct of av per run (thesis Figure 6.1)."""
    return _change_bars([r["controller"] or Path(r["bag"]).name for r in runs],
                        [r["change_pct"] for r in runs], path,
                        "comfort value against the baseline")


def group_change_chart(groups: list, path: Path) -> Path:
    """Mean change of av per group with its 95 % interval as error bar (none when n = 1)."""
    gs = [g for g in groups if g["change_pct"] is not None]
    return _change_bars([f"{g['name']} (n={g['n']})" for g in gs],
                        [g["change_pct"]["mean"] for g in gs], path,
                        "comfort value against the baseline: mean, 95 % CI",
                        [g["change_pct"]["half_width"] or 0.0 for g in gs])
