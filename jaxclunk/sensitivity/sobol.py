"""Variance-based (Sobol') global sensitivity of the clunk metrics over parameter bounds.

With the parameters independent and uniform on their bounds, the first-order index of
p_i is S_i = V[E(m | p_i)] / V[m] (the share of the variance of m that p_i explains
alone) and the total index S_Ti = E[V(m | p_~i)] / V[m] (its share with all its
interactions). They are estimated by Saltelli's scheme: two scrambled-Sobol' sample
matrices A, B of n points and, for each i, A with column i taken from B; the n (d + 2)
variants run as one `jaxclunk.sweeps.engine.sweep`, and scipy.stats.sobol_indices (Saltelli 2010
/ Jansen estimators) turns the evaluations into indices.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..metrics.surrogates import Surrogates
from ..scenario.parameters import check_parameter_bounds
from ..scenario.scenario import Scenario
from ..solve.options import SolverOptions
from ..sweeps.engine import sweep
from ..sweeps.variants import Variants


@dataclasses.dataclass(frozen=True)
class SobolIndices:
    """`first_order` and `total` [n_metrics, n_params] per metric name and parameter;
    `n` base samples, `n_variants` = n (d + 2) solved, `n_failed` of them failed."""

    names: tuple[str, ...]
    metrics: tuple[str, ...]
    first_order: np.ndarray
    total: np.ndarray
    n: int
    n_variants: int
    n_failed: int
    wall_time: float

    def table(self) -> list[dict]:
        return [
            {"metric": m, "parameter": p, "first_order": float(self.first_order[i, j]),
             "total": float(self.total[i, j])}
            for i, m in enumerate(self.metrics)
            for j, p in enumerate(self.names)
        ]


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
    bounds: dict,
    metrics,
    *,
    n: int = 64,
    seed: int = 0,
    chunk: int = 256,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    progress: bool = False,
) -> SobolIndices:
    """Sobol' indices of the surrogate `metrics` over uniform `bounds` {name: (lo, hi)}
    with `n` base samples (a power of 2): n (d + 2) smoothed solves in one sweep."""
    from ..metrics.names import metric_names

    names, lo, hi = check_parameter_bounds(base, bounds)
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
    first, total = indices_from_evaluations(f, n, d)
    return SobolIndices(
        names=names,
        metrics=metrics,
        first_order=first,
        total=total,
        n=n,
        n_variants=len(rows),
        n_failed=res.n_failed,
        wall_time=res.wall_time,
    )


def saltelli_rows(lo, hi, n: int, seed: int = 0) -> np.ndarray:
    """The n (d + 2) evaluation points [A; B; AB₁; …; AB_d] as rows."""
    A, B, AB = saltelli_matrices(lo, hi, n, seed)
    return np.concatenate([A, B, AB.reshape(-1, len(lo))])


def indices_from_evaluations(f, n: int, d: int):
    """First-order and total indices [s, d] from evaluations f [s, n (d + 2)] at the
    points of `saltelli_rows` (scipy.stats.sobol_indices on the split evaluations)."""
    f = np.atleast_2d(np.asarray(f, dtype=float))
    f_A, f_B = f[:, :n], f[:, n : 2 * n]
    f_AB = np.moveaxis(f[:, 2 * n :].reshape(f.shape[0], d, n), 1, 0)  # [d, s, n]
    from scipy.stats import sobol_indices as scipy_sobol_indices

    out = scipy_sobol_indices(func={"f_A": f_A, "f_B": f_B, "f_AB": f_AB}, n=n)
    shape = (f.shape[0], d)
    return np.reshape(out.first_order, shape), np.reshape(out.total_order, shape)
