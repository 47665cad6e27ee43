"""Layout shared by the time-history figures: the zoom window, the panel grid, the driver
inputs marked as dotted lines, y-limits fitted to the window, and the saving of a PNG.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .histories import histories

DEFAULT_ZOOM = (4.0, 5.0)


DPI = 130


COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


# --- layout helpers --------------------------------------------------------------------
def label(scenario, sol) -> str:
    """'D = 2 N m s/rad' (+ ', smoothed' for the smoothed law)."""
    text = f"D = {float(scenario.turbine_drag.drag):g} N m s/rad"
    return text if getattr(sol, "law", "exact") == "exact" else f"{text}, {sol.law}"


def zoom_window(scenario, zoom):
    if zoom is None:
        return None
    t0, t1 = float(scenario.t0), float(scenario.t1)
    lo, hi = max(zoom[0], t0), min(zoom[1], t1)
    if hi - lo <= 0 or (lo <= t0 and hi >= t1):
        return None
    return lo, hi


def figure_grid(nrows: int, window, height: float = 2.3, width: float = 13.0):
    """(fig, axes (nrows, ncols)): whole run | zoom, each column sharing its time axis."""
    ncols = 1 if window is None else 2
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(width if ncols == 2 else 0.6 * width, 0.9 + height * nrows),
        sharex="col",
        squeeze=False,
        constrained_layout=True,
    )
    return fig, axes


def driver_times(scenario) -> list[tuple[float, str]]:
    """Times of the driver inputs (tip-out, brake tap, release, re-apply) when the
    profiles are the parametrised ones; [] for general piecewise-linear inputs."""
    out: dict[float, list[str]] = {}
    thr, brk = scenario.throttle, scenario.brake
    if hasattr(thr, "tip_out_time"):
        out.setdefault(float(thr.tip_out_time), []).append("tip-out")
    if hasattr(brk, "release_time"):
        rel = float(brk.release_time)
        out.setdefault(float(brk.tap_time), []).append("brake tap")
        out.setdefault(rel, []).append("brake release")
        out.setdefault(rel + float(brk.release_duration) + float(brk.reapply_delay), []).append("re-apply")
    return [(t, " + ".join(names)) for t, names in sorted(out.items())]


def mark_driver(axes, scenario, window):
    """Dotted vertical lines at the driver inputs; labelled in the zoom column's top."""
    times = driver_times(scenario)
    for row in range(axes.shape[0]):
        for col in range(axes.shape[1]):
            for tt, _ in times:
                axes[row, col].axvline(tt, color="0.45", lw=0.8, ls=":", zorder=0)
    top = axes[0, -1]
    lo, hi = top.get_xlim() if window is None else window
    for tt, text in times:
        if lo <= tt <= hi:
            top.annotate(
                text, (tt, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                textcoords="offset points", fontsize=7, color="0.25", rotation=90, ha="left", va="top",
                bbox=dict(fc="white", ec="none", alpha=0.75, pad=0.5),
            )


def fit_y(ax, window, pad: float = 0.08):
    """Rescale y to the lines visible in `window` (matplotlib autoscales on all data)."""
    lo, hi = window
    ymin, ymax = np.inf, -np.inf
    for line in ax.get_lines():
        if line.get_transform() != ax.transData:  # axvline / axhline: axes-fraction coordinates
            continue
        xd, yd = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        sel = (xd >= lo) & (xd <= hi) & np.isfinite(yd)
        if sel.any():
            ymin, ymax = min(ymin, yd[sel].min()), max(ymax, yd[sel].max())
    if np.isfinite(ymin) and np.isfinite(ymax):
        span = ymax - ymin if ymax > ymin else max(abs(ymax), 1.0) * 0.1
        ax.set_ylim(ymin - pad * span, ymax + pad * span)


def finish_figure(fig, axes, scenario, window, title: str, path: Path, legend_at=None) -> list[str]:
    """Limits, grids, driver marks, titles and legends (row → (column, loc) in
    `legend_at`, default column 0 'best'), then save."""
    t0, t1 = float(scenario.t0), float(scenario.t1)
    for row in range(axes.shape[0]):
        axes[row, 0].set_xlim(t0, t1)
        if window is not None:
            axes[row, 1].set_xlim(*window)
            fit_y(axes[row, 1], window)
        for col in range(axes.shape[1]):
            axes[row, col].grid(True, alpha=0.3)
    mark_driver(axes, scenario, window)
    for col in range(axes.shape[1]):
        axes[-1, col].set_xlabel("time t [s]")
    axes[0, 0].set_title("whole run", fontsize=10)
    if window is not None:
        axes[0, 1].set_title(f"zoom {window[0]:g}–{window[1]:g} s", fontsize=10)
    legend_at = {} if legend_at is None else legend_at
    for row in range(axes.shape[0]):
        handles, labels = axes[row, 0].get_legend_handles_labels()
        col, loc = legend_at.get(row, (0, "best"))
        if handles:
            axes[row, min(col, axes.shape[1] - 1)].legend(handles, labels, fontsize=8, loc=loc, framealpha=0.85)
    fig.suptitle(title, fontsize=12)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [str(path)]


def plot_line(axes_row, t, y, **kw):
    """The same line in every column of one row (the legend is taken from column 0)."""
    for col, ax in enumerate(axes_row):
        ax.plot(t, y, **(kw if col == 0 else {k: v for k, v in kw.items() if k != "label"}))


def paired(scenario, sol, other, other_scenario, labels):
    runs = [(scenario, sol)]
    if other is not None:
        runs.append((scenario if other_scenario is None else other_scenario, other))
    if labels is None:
        labels = [label(s, x) for s, x in runs]
    return [(s, x, histories(s, x), lab) for (s, x), lab in zip(runs, labels)]


def out_path(out_dir, name) -> Path:
    return Path(os.fspath(out_dir)) / f"{name}.png"
