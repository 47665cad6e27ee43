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
    are blank. `chaotic`: note under the plot that each cell is one solve of a chaotic
    total (default: when the metric's class is "chaotic", `jaxclunk.metrics.names.metric_class`;
    pass False for a horizon that ends before the rattle)."""
    import matplotlib.pyplot as plt

    v = result.variants
    values = np.where(result.ok, result.metrics[metric], np.nan)
    fig, ax = plt.subplots(figsize=(7, 5))
    names = v.names
    if v.grid_shape is not None and len(v.grid_shape) >= 2:
        grid = values.reshape(v.grid_shape)
        grid = grid.reshape(v.grid_shape[0], v.grid_shape[1], -1)[:, :, 0]
        x, y = v.axes[names[1]], v.axes[names[0]]
        mesh = ax.pcolormesh(x, y, grid, shading="nearest")
        fig.colorbar(mesh, ax=ax, label=metric)
        ax.set_xlabel(names[1])
        ax.set_ylabel(names[0])
        if len(v.grid_shape) > 2:
            ax.set_title(f"{metric} (first value of the other axes)")
    elif len(names) >= 2:
        sc = ax.scatter(v.values[:, 1], v.values[:, 0], c=values)
        fig.colorbar(sc, ax=ax, label=metric)
        ax.set_xlabel(names[1])
        ax.set_ylabel(names[0])
    else:
        ax.plot(v.values[:, 0], values, "o-")
        ax.set_xlabel(names[0])
        ax.set_ylabel(metric)
    ax.set_title(ax.get_title() or f"{metric} over the sweep")
    from ..metrics.names import metric_class

    if metric_class(metric) == "chaotic" if chaotic is None else chaotic:
        fig.text(0.01, 0.01, "chaotic total, one solve per cell: each value is one sample of its spread",
                 fontsize=8, color="0.3", ha="left", va="bottom")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def plot_sensitivity_map(smap, path, units: dict | None = None) -> str:
    """Sensitivity map: the metric as a heat map with its gradient as arrows (each
    component scaled by its axis span, so an arrow shows the direction of steepest
    ascent in the plotted, normalised axes), and the elasticity ∂ ln m/∂ ln p of each
    parameter as its own map, with the points where a smoothed derivative's sign is not
    significant (|∂m/∂p| ≤ 2 standard errors) crossed out."""
    from ..scenario.parameters import PARAMETERS

    units = {} if units is None else units
    n0, n1 = smap.names
    y, x = smap.axes[n0], smap.axes[n1]

    def label(name):
        unit = units.get(name, PARAMETERS.get(name, (None, ""))[1])
        return f"{name} [{unit}]" if unit else name

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    ax = axes[0]
    mesh = ax.pcolormesh(x, y, smap.value, shading="nearest")
    fig.colorbar(mesh, ax=ax, label=smap.metric)
    X, Y = np.meshgrid(x, y)
    span = np.array([np.ptp(y), np.ptp(x)])
    g0 = smap.gradient[..., 0] * span[0]
    g1 = smap.gradient[..., 1] * span[1]
    norm = np.nanmax(np.hypot(g0, g1)) if np.any(np.isfinite(g0 * g1)) else 1.0
    norm = norm if np.isfinite(norm) and norm > 0 else 1.0
    c = 0.8 / (max(len(x), len(y)) - 1)  # longest arrow: 0.8 of a cell in normalised axes
    ax.quiver(X, Y, g1 / norm * span[1] * c, g0 / norm * span[0] * c, angles="xy", scale_units="xy",
              scale=1.0, color="white", width=0.006)
    ax.set_xlabel(label(n1))
    ax.set_ylabel(label(n0))
    ax.set_title(f"{smap.metric}\nand its gradient (arrows: uphill)")
    e = smap.elasticity
    for k, (ax, name) in enumerate(zip(axes[1:], (n0, n1))):
        lim = np.nanmax(np.abs(e[..., k])) if np.any(np.isfinite(e[..., k])) else 1.0
        lim = lim if lim > 0 else 1.0  # each parameter on its own symmetric scale
        mesh = ax.pcolormesh(x, y, e[..., k], shading="nearest", cmap="RdBu_r", vmin=-lim, vmax=lim)
        fig.colorbar(mesh, ax=ax, label=f"∂ ln m / ∂ ln {name} [-]")
        if smap.significant is not None and not np.all(smap.significant[..., k]):
            weak = ~smap.significant[..., k]
            ax.plot(X[weak], Y[weak], "kx", markersize=6, label="sign not significant (≤ 2 s.e.)")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xlabel(label(n1))
        ax.set_ylabel(label(n0))
        ax.set_title(f"elasticity w.r.t. {name}")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return str(path)
