"""Variance-based (Sobol') global sensitivity of the clunk metrics over parameter bounds.

With the parameters independent and uniform on their bounds, the first-order index of
p_i is S_i = V[E(m | p_i)] / V[m] (the share of the variance of m that p_i explains
alone) and the total index S_Ti = E[V(m | p_~i)] / V[m] (its share with all its
interactions). They are estimated by Saltelli's scheme: two scrambled-Sobol' sample
matrices A, B of n points and, for each i, A with column i taken from B; the n (d + 2)
variants run as one `jaxclunk.sweeps.engine.sweep`, and scipy.stats.sobol_indices (Saltelli 2010
/ Jansen estimators) turns the evaluations into indices, with bootstrap confidence
intervals (`.bootstrap()`: BCa over the n base rows resampled with replacement; scipy draws
the resamples unseeded, so the interval ends move a little between runs).

An estimate is `converged` where it is a possible index: 0 ≤ S_i ≤ S_Ti ≤ 1 (the true ones
always are; the estimators are not bound to it, and on a chaotic metric with a small n
they leave it). The first rows of a scrambled Sobol' sequence are a balanced sequence of
their own, so the estimates at n/2, n/4, … come from the same solves: `convergence`
holds them, for a plot over n (`jaxclunk.plot.plot_sobol_convergence`).

The bounds default to the tolerance bands: each parameter uniform on [p − h, p + h]
(`jaxclunk.scenario.tolerances`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..metrics.surrogates import Surrogates
from ..scenario.parameters import check_parameter_bounds, get_parameter
from ..scenario.tolerances import tolerance_bands
from ..scenario.scenario import Scenario
from ..solve.options import SolverOptions
from ..sweeps.engine import sweep
from ..sweeps.variants import Variants


@dataclasses.dataclass(frozen=True)
class SobolIndices:
    """`first_order` and `total` [n_metrics, n_params] per metric name and parameter, with
    their bootstrap `confidence_level` intervals `first_order_interval`, `total_interval`
    ([2, n_metrics, n_params]: low, high), `converged` flags (0 ≤ S₁ ≤ S_T ≤ 1),
    `convergence` {n': (first, total)} the estimates from the first n' base samples; `n`
    base samples, `n_variants` = n (d + 2) solved, `n_failed` of them failed, and the
    `bounds` {name: (lo, hi)}."""

    names: tuple[str, ...]
    metrics: tuple[str, ...]
    first_order: np.ndarray
    total: np.ndarray
    n: int
    n_variants: int
    n_failed: int
    wall_time: float
    first_order_interval: np.ndarray | None = None
    total_interval: np.ndarray | None = None
    confidence_level: float = 0.95
    convergence: dict = dataclasses.field(default_factory=dict)
    bounds: dict = dataclasses.field(default_factory=dict)

    @property
    def converged(self) -> np.ndarray:
        """[n_metrics, n_params] 0 ≤ S₁ ≤ S_T ≤ 1 (module docstring): where not, the
        estimate is not an index yet, and more samples are needed."""
        return converged(self.first_order, self.total)

    def table(self) -> list[dict]:
        """One row per metric and parameter: the indices, their intervals and `converged`."""
        rows = []
        for i, m in enumerate(self.metrics):
            for j, p in enumerate(self.names):
                row = {"metric": m, "parameter": p, "first_order": float(self.first_order[i, j]),
                       "total": float(self.total[i, j]), "converged": bool(self.converged[i, j])}
                if self.first_order_interval is not None:
                    row.update(first_order_low=float(self.first_order_interval[0, i, j]),
                               first_order_high=float(self.first_order_interval[1, i, j]),
                               total_low=float(self.total_interval[0, i, j]),
                               total_high=float(self.total_interval[1, i, j]))
                rows.append(row)
        return rows

    def text(self, metric: str | None = None) -> str:
        """The table as text, by total index, unconverged rows flagged."""
        lines = [(f"Sobol' indices, n = {self.n} ({self.n_variants} solves), {100 * self.confidence_level:g} % "
                  f"bootstrap intervals; 'unconverged': not 0 <= S1 <= ST <= 1, more samples needed")]
        for m in self.metrics if metric is None else [metric]:
            rows = sorted((r for r in self.table() if r["metric"] == m), key=lambda r: -r["total"])
            lines.append(f"{m}:")
            lines.append(f"  {'parameter':<34} {'S1':>7} {'[95 % interval]':>17} {'ST':>7} {'[95 % interval]':>17}")
            for r in rows:
                first_ci, total_ci = (_interval_text(r, k) for k in ("first_order", "total"))
                flag = "" if r["converged"] else "  unconverged"
                lines.append(f"  {r['parameter']:<34} {r['first_order']:7.3f} {first_ci:>17} {r['total']:7.3f} "
                             f"{total_ci:>17}{flag}")
        return "\n".join(lines)


def _interval_text(row: dict, key: str) -> str:
    return f"[{row[key + '_low']:6.3f}, {row[key + '_high']:6.3f}]" if key + "_low" in row else ""


def converged(first, total) -> np.ndarray:
    """0 ≤ S₁ ≤ S_T ≤ 1, elementwise (NaN: not converged)."""
    first, total = np.asarray(first, dtype=float), np.asarray(total, dtype=float)
    return (first >= 0) & (first <= total) & (total <= 1)


def saltelli_matrices(lo, hi, n: int, seed: int = 0):
    """A, B [n, d] and AB [d, n, d] (A with column i from B), scaled into [lo, hi]."""
    d = len(lo)
    from scipy.stats import qmc  # scipy.stats on first use: it takes longer to import than jaxclunk's own modules

    u = qmc.Sobol(2 * d, scramble=True, seed=seed).random(n)
    A = qmc.scale(u[:, :d], lo, hi)
    B = qmc.scale(u[:, d:], lo, hi)
    AB = np.repeat(A[None], d, axis=0)
    for i in range(d):
        AB[i, :, i] = B[:, i]
    return A, B, AB


def sobol_indices(
    base: Scenario,
    bounds,
    metrics,
    *,
    n: int = 64,
    seed: int = 0,
    chunk: int = 256,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    progress: bool = False,
    confidence_level: float = 0.95,
    n_resamples: int = 999,
) -> SobolIndices:
    """Sobol' indices of the surrogate `metrics` over uniform `bounds`: {name: (lo, hi)},
    a list of names (each over its tolerance band), or None (every parameter with a band),
    with `n` base samples (a power of 2): n (d + 2) smoothed solves in one sweep, and
    `n_resamples` bootstrap resamples for the `confidence_level` intervals."""
    from ..metrics.names import metric_names

    if not (isinstance(confidence_level, float) and 0 < confidence_level < 1):
        raise ValueError(f"sobol: confidence_level must be a float in (0, 1), got {confidence_level!r}")
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, (int, np.integer)) or n_resamples < 10:
        raise ValueError(f"sobol: n_resamples must be an integer of at least 10, got {n_resamples!r}")
    if bounds is None or isinstance(bounds, (list, tuple)):
        bands = tolerance_bands(base, None if bounds is None else list(bounds))
        bounds = {k: (float(get_parameter(base, k)) - h, float(get_parameter(base, k)) + h) for k, h in bands.items()}
    names, lo, hi = check_parameter_bounds(base, bounds)
    if len(names) < 2:
        raise ValueError(f"sobol: give at least two parameters, got {list(names)} (one alone explains all of the "
                         "variance: S1 = ST = 1)")
    metrics = (metrics,) if isinstance(metrics, str) else tuple(metrics)
    known = metric_names(base)
    if not metrics or any(m not in known for m in metrics):
        raise ValueError(f"sobol: metrics must be a non-empty list of {', '.join(known)}; got {list(metrics)}")
    if not isinstance(n, (int, np.integer)) or n < 2 or n & (n - 1):
        raise ValueError(f"sobol: n must be a power of 2 (≥ 2), got {n!r}")
    d = len(names)
    rows = saltelli_rows(lo, hi, n, seed)
    res = sweep(base, Variants(names, rows), chunk=chunk, options=options, surrogates=surrogates,
                progress=progress)
    if res.n_failed:
        raise RuntimeError(
            f"sobol: {res.n_failed} of {len(rows)} solves failed (first: {res.failures()[:3]}); "
            "indices need every sample — tighten the bounds or raise max_steps"
        )
    f = np.stack([res.metrics[m] for m in metrics])  # [s, n (d + 2)]
    first, total, first_ci, total_ci = indices_from_evaluations(f, n, d, confidence_level=confidence_level,
                                                                n_resamples=n_resamples)
    convergence = {}
    k = 8
    while k < n:  # the first k base rows: a scrambled Sobol' sequence of its own
        convergence[k] = indices_from_evaluations(subsample(f, n, d, k), k, d)[:2]
        k *= 2
    convergence[n] = (first, total)
    return SobolIndices(
        names=names,
        metrics=metrics,
        first_order=first,
        total=total,
        n=n,
        n_variants=len(rows),
        n_failed=res.n_failed,
        wall_time=res.wall_time,
        first_order_interval=first_ci,
        total_interval=total_ci,
        confidence_level=confidence_level,
        convergence=convergence,
        bounds={k: (float(a), float(b)) for k, a, b in zip(names, lo, hi)},
    )


def subsample(f, n: int, d: int, k: int) -> np.ndarray:
    """The evaluations [s, k (d + 2)] of the first k base rows of `saltelli_rows`'s n."""
    f = np.atleast_2d(np.asarray(f, dtype=float))
    blocks = f.reshape(f.shape[0], d + 2, n)[:, :, :k]
    return blocks.reshape(f.shape[0], -1)


def saltelli_rows(lo, hi, n: int, seed: int = 0) -> np.ndarray:
    """The n (d + 2) evaluation points [A; B; AB₁; …; AB_d] as rows."""
    A, B, AB = saltelli_matrices(lo, hi, n, seed)
    return np.concatenate([A, B, AB.reshape(-1, len(lo))])


def indices_from_evaluations(f, n: int, d: int, *, confidence_level: float | None = None, n_resamples: int = 999):
    """First-order and total indices [s, d] from evaluations f [s, n (d + 2)] at the
    points of `saltelli_rows` (scipy.stats.sobol_indices on the split evaluations), and
    with a `confidence_level` their bootstrap intervals [2, s, d] (low, high)."""
    f = np.atleast_2d(np.asarray(f, dtype=float))
    f_A, f_B = f[:, :n], f[:, n : 2 * n]
    f_AB = np.moveaxis(f[:, 2 * n :].reshape(f.shape[0], d, n), 1, 0)  # [d, s, n]
    from scipy.stats import sobol_indices as scipy_sobol_indices

    out = scipy_sobol_indices(func={"f_A": f_A, "f_B": f_B, "f_AB": f_AB}, n=n)
    shape = (f.shape[0], d)
    first, total = np.reshape(out.first_order, shape), np.reshape(out.total_order, shape)
    if confidence_level is None:
        return first, total
    boot = out.bootstrap(confidence_level=confidence_level, n_resamples=n_resamples)
    interval = lambda ci: np.stack([np.reshape(ci.low, shape), np.reshape(ci.high, shape)])  # noqa: E731
    return first, total, interval(boot.first_order.confidence_interval), interval(boot.total_order.confidence_interval)
