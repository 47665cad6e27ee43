"""Maps: the heat map of a sweep's metric over two grid axes, and the sensitivity map of
one metric over a grid of two parameters (its gradient and elasticities).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .layout import (
    DPI,
)


def plot_sweep_heatmap(result, metric: str, path, *, chaotic: bool | None = None) -> str:
    """Heat map of `metric` over the first two grid axes of a sweep (a line plot for a
    one-axis grid, a scatter over the first two parameters for samples); failed variants
    are blank, and the title names the values the other axes are held at.

    An ensemble (`sweep(..., replicates=K, jitter=...)`) shows each cell's mean over its
    replicates, marks with "×" the cells whose mean does not differ significantly from the
    reference cell's (paired over the common random numbers, `SweepResult.statistics`;
    the reference is ringed), and draws error bars of ± 1 s.e. on a line plot. A plain
    sweep with `chaotic` (default: when the metric's class is "chaotic",
    `SweepResult.metric_classes`) notes that each cell is one solve."""
    from ..metrics.names import metric_unit

    ens = result.ensemble
    unit = metric_unit(metric)
    label = f"{metric} [{unit}]" + (" (mean of the replicates)" if ens is not None else "")
    cells = result.variants if ens is None else ens.cells
    names = cells.names
    axis_label = lambda n: f"{n} [{result.units[n]}]" if n in result.units else n  # noqa: E731
    if ens is not None:
        st = result.statistics(metric)[metric]
        values, se, differs, ref = st.mean, st.standard_error, st.differs, st.reference
    else:
        values = np.where(result.ok, result.metrics[metric], np.nan).reshape(result.shape)
    fig, ax = plt.subplots(figsize=(7.5, 5))
    held = ""
    if cells.grid_shape is not None and len(cells.grid_shape) >= 2:
        shape = tuple(cells.grid_shape)
        # the other axes are held at the reference cell (an ensemble) or at their first value
        at = np.unravel_index(ref, shape) if ens is not None else (0,) * len(shape)
        index = (slice(None), slice(None), *at[2:])
        grid = values.reshape(shape)[index]
        held = ", ".join(f"{n} = {cells.axes[n][i]:.4g}" for n, i in zip(names[2:], at[2:]))
        x, y = cells.axes[names[1]], cells.axes[names[0]]
        mesh = ax.pcolormesh(x, y, grid, shading="nearest")
        fig.colorbar(mesh, ax=ax, label=label, pad=0.02)
        if ens is not None:
            same = ~differs.reshape(shape)[index]
            yy, xx = np.meshgrid(y, x, indexing="ij")
            ax.scatter(xx[same], yy[same], marker="x", color="w", s=30, label="not different from the reference")
            r = np.unravel_index(ref, shape)
            if all(a == b for a, b in zip(r[2:], at[2:])):
                ax.scatter([x[r[1]]], [y[r[0]]], s=160, facecolors="none", edgecolors="r", label="reference cell")
            ax.legend(loc="upper right", fontsize=7, framealpha=0.7)
        ax.set_xlabel(axis_label(names[1]))
        ax.set_ylabel(axis_label(names[0]))
    elif len(names) >= 2:
        flat = np.asarray(values).ravel()
        sc = ax.scatter(cells.values[:, 1], cells.values[:, 0], c=flat)
        fig.colorbar(sc, ax=ax, label=label, pad=0.02)
        ax.set_xlabel(axis_label(names[1]))
        ax.set_ylabel(axis_label(names[0]))
    elif len(names) == 1:
        flat = np.asarray(values).ravel()
        if ens is not None:
            ax.errorbar(cells.values[:, 0], flat, yerr=np.asarray(se).ravel(), fmt="o-", capsize=3,
                        label="mean ± 1 s.e.")
            same = ~np.asarray(differs).ravel()
            ax.plot(cells.values[same, 0], flat[same], "x", color="k", ms=9, label="not different from the reference")
            ax.legend(fontsize=7)
        else:
            ax.plot(cells.values[:, 0], flat, "o-")
        ax.set_xlabel(axis_label(names[0]))
        ax.set_ylabel(label)
    else:  # one cell: the replicates' distribution
        x = result.metric_grid(metric).ravel()
        ax.hist(x[np.isfinite(x)], bins=max(5, int(np.sqrt(np.isfinite(x).sum()))))
        ax.axvline(float(values), color="r", label=f"mean {float(values):.4g} ± {float(se):.2g} {unit}")
        ax.set_xlabel(f"{metric} [{unit}]")
        ax.set_ylabel("replicates")
        ax.legend(fontsize=8)
    title = f"{metric} over the sweep"
    if ens is not None:
        title = f"{metric}: mean of {ens.replicates} replicates ({ens.distribution} {ens.describe()})"
    if held:
        title += f"\nheld at {held}"
    ax.set_title(title, fontsize=9)
    if ens is None and (result.metric_classes.get(metric) == "chaotic" if chaotic is None else chaotic):
        fig.text(0.01, 0.01, "chaotic total, one solve per cell: each value is one sample of its spread "
                 "(an ensemble, --replicates, gives means)", fontsize=8, color="0.3", ha="left", va="bottom")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def plot_sensitivity_map(smap, path, units: dict | None = None, *, scales: dict | None = None,
                         held: str | None = None) -> str:
    """Sensitivity map: the metric as a heat map with its gradient as arrows (each
    component scaled by its axis span, so an arrow shows the direction of steepest
    ascent in the plotted, normalised axes), and the elasticity ∂ ln m/∂ ln p of each
    parameter as its own map.

    Only what is significant is coloured: an elasticity whose smoothed derivative's sign
    is not significant (|∂m/∂p| ≤ 2 standard errors) is left grey and hatched, and the
    colour scale spans the significant cells only; an arrow component that is not
    significant is dropped (a point with neither is a dot). `units` {name: unit}
    overrides the parameters' SI units, `scales` {name: (factor, unit)} shows an axis in
    other units (e.g. lash in mm: (1e3, "mm")), `held` (e.g. "other parameters at the
    preset") goes into the title."""
    from matplotlib.patches import Patch, Rectangle

    from ..metrics.names import metric_unit
    from ..scenario.parameters import PARAMETERS

    units = {} if units is None else units
    scales = {} if scales is None else scales
    n0, n1 = smap.names

    def factor(name):
        return scales[name][0] if name in scales else 1.0

    def label(name):
        unit = scales[name][1] if name in scales else units.get(name, PARAMETERS.get(name, (None, ""))[1])
        return f"{name} [{unit}]" if unit else name

    y, x = np.asarray(smap.axes[n0]) * factor(n0), np.asarray(smap.axes[n1]) * factor(n1)
    sig = smap.significant
    sig = np.ones(smap.value.shape + (2,), bool) if sig is None else np.asarray(sig, bool)
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.2), constrained_layout=True)
    ax = axes[0]
    mesh = ax.pcolormesh(x, y, smap.value, shading="nearest")
    unit = metric_unit(smap.metric).replace("^3", "³")
    fig.colorbar(mesh, ax=ax, label=f"{smap.metric} [{unit}]" if unit else smap.metric)
    X, Y = np.meshgrid(x, y)
    span = np.array([np.ptp(y), np.ptp(x)])
    span = np.where(span > 0, span, 1.0)
    # the gradient in the plotted units, each component kept only where its sign is significant
    g0 = np.where(sig[..., 0], smap.gradient[..., 0] / factor(n0), 0.0) * span[0]
    g1 = np.where(sig[..., 1], smap.gradient[..., 1] / factor(n1), 0.0) * span[1]
    length = np.hypot(g0, g1)
    norm = np.nanmax(length) if np.any(np.isfinite(length) & (length > 0)) else 1.0
    norm = norm if np.isfinite(norm) and norm > 0 else 1.0
    c = 0.8 / max(max(len(x), len(y)) - 1, 1)  # longest arrow: 0.8 of a cell in normalised axes
    ax.quiver(X, Y, g1 / norm * span[1] * c, g0 / norm * span[0] * c, angles="xy", scale_units="xy",
              scale=1.0, color="white", width=0.006)
    none = ~(sig[..., 0] | sig[..., 1])
    if np.any(none):
        ax.plot(X[none], Y[none], "o", color="white", markersize=3, label="no significant component")
        ax.legend(loc="upper right", fontsize=7)
    ax.set_xlabel(label(n1))
    ax.set_ylabel(label(n0))
    ax.set_title(f"{smap.metric}\nand its significant gradient (arrows: uphill)", fontsize=10)

    def edges(v):
        mid = (v[1:] + v[:-1]) / 2 if len(v) > 1 else np.array([])
        step = (v[1] - v[0]) if len(v) > 1 else 1.0
        return np.concatenate([[v[0] - (mid[0] - v[0] if len(v) > 1 else step / 2)], mid,
                               [v[-1] + (v[-1] - mid[-1] if len(v) > 1 else step / 2)]])

    xe, ye = edges(x), edges(y)
    e = smap.elasticity
    for k, (ax, name) in enumerate(zip(axes[1:], (n0, n1))):
        shown = np.ma.masked_where(~sig[..., k] | ~np.isfinite(e[..., k]), e[..., k])
        lim = float(np.max(np.abs(shown))) if shown.count() else 1.0
        lim = lim if lim > 0 else 1.0  # each parameter on its own symmetric scale, set by its significant cells
        ax.set_facecolor("0.85")
        mesh = ax.pcolormesh(x, y, shown, shading="nearest", cmap="RdBu_r", vmin=-lim, vmax=lim)
        fig.colorbar(mesh, ax=ax, label=f"∂ ln m / ∂ ln {name} [-]")
        for i, j in zip(*np.nonzero(~sig[..., k])):
            ax.add_patch(Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i], facecolor="0.85",
                                   edgecolor="0.5", hatch="//", lw=0.0))
        n_sig = int(sig[..., k].sum())
        ax.legend(handles=[Patch(facecolor="0.85", edgecolor="0.5", hatch="//",
                                 label="sign not significant (≤ 2 s.e.): not coloured")], loc="upper right", fontsize=7)
        ax.set_xlabel(label(n1))
        ax.set_ylabel(label(n0))
        ax.set_title(f"elasticity w.r.t. {name}\n{n_sig} of {sig[..., k].size} points significant", fontsize=10)
    if held:
        fig.suptitle(held, fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return str(path)
