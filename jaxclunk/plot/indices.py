"""Sobol' indices over the number of base samples: do the estimates settle?"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .layout import DPI


def plot_sobol_convergence(indices, path, metric: str | None = None, top: int = 6) -> str:
    """First-order (left) and total (right) Sobol' indices of `metric` (default the first)
    against the base sample count n' (`SobolIndices.convergence`: the first n' rows of the
    same scrambled Sobol' sequence), for the `top` parameters by total index at the full
    n, with the bootstrap interval at the full n as an error bar; the band [0, 1] that a
    converged index lies in is shaded."""
    metric = indices.metrics[0] if metric is None else metric
    if metric not in indices.metrics:
        raise ValueError(f"sobol plot: unknown metric {metric!r}; metrics: {', '.join(indices.metrics)}")
    i = indices.metrics.index(metric)
    ns = sorted(indices.convergence)
    order = np.argsort(-indices.total[i])[:top]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, which, k in ((axes[0], "first-order S1", 0), (axes[1], "total ST", 1)):
        ax.axhspan(0, 1, color="0.93", zorder=0)
        for j in order:
            line, = ax.plot(ns, [indices.convergence[n][k][i, j] for n in ns], "o-", ms=3,
                            label=indices.names[j])
            ci = indices.first_order_interval if k == 0 else indices.total_interval
            if ci is not None:
                est = (indices.first_order if k == 0 else indices.total)[i, j]
                ax.errorbar([ns[-1]], [est], yerr=[[est - ci[0, i, j]], [ci[1, i, j] - est]], color=line.get_color(),
                            capsize=3)
        ax.set_xscale("log", base=2)
        ax.set_xlabel("base samples n' (solves: n' (d + 2))")
        ax.set_title(f"{which} of {metric}", fontsize=9)
    axes[0].set_ylabel("index [-]")
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle(f"Sobol' indices over n ({100 * indices.confidence_level:g} % bootstrap interval at n = "
                 f"{indices.n}); a converged index lies in the shaded [0, 1], with S1 <= ST", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return str(path)
