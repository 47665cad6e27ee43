"""Statistics of an ensemble, per cell: what a chaotic total is expected to be there.

For a cell with n successful replicates m_1 … m_n of a metric (`jaxclunk.sweeps.ensemble`):

    mean  m̄ = Σ m_r / n,   standard error  s / √n  (s the sample standard deviation),
    quantiles (linear interpolation), exceedance  P(m > threshold) = #{m_r > threshold} / n,

and against a reference cell, the paired difference over the common random numbers,
d_r = m_r − m_r(ref) over the replicates that succeeded in both: the cell differs from
the reference where |mean(d)| > t₀.₉₇₅,ₙ₋₁ s(d)/√n (a two-sided 5 % test per cell).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

#: Two-sided level of the per-cell test against the reference cell.
DIFFERENCE_LEVEL = 0.05


@dataclasses.dataclass(frozen=True)
class CellStatistics:
    """One metric over the cells (arrays of the cells' shape): `mean`, its
    `standard_error`, `quantiles` {q: values}, `exceedance` P(m > `threshold`) (None
    without a threshold), `n` successful replicates, and against the `reference` cell
    (its flat index) the paired `difference` mean − mean(ref), its `difference_error` and
    `differs` (significant at `DIFFERENCE_LEVEL`; False at the reference itself)."""

    metric: str
    mean: np.ndarray
    standard_error: np.ndarray
    quantiles: dict
    threshold: float | None
    exceedance: np.ndarray | None
    n: np.ndarray
    reference: int
    difference: np.ndarray
    difference_error: np.ndarray
    differs: np.ndarray

    def rows(self, cells) -> list[dict]:
        """One dict per cell: the cell's parameter values (`cells`, a Variants), mean,
        standard_error, the quantiles as q<percent>, exceedance, n, differs."""
        out = []
        for i in range(self.mean.size):
            row = dict(zip(cells.names, cells.values[i].tolist())) if cells.names else {}
            row.update(mean=float(self.mean.flat[i]), standard_error=float(self.standard_error.flat[i]))
            row.update({f"q{100 * q:g}": float(v.flat[i]) for q, v in self.quantiles.items()})
            if self.exceedance is not None:
                row["exceedance"] = float(self.exceedance.flat[i])
            row.update(n=int(self.n.flat[i]), differs=bool(self.differs.flat[i]), reference=i == self.reference)
            out.append(row)
        return out


def reference_cell(result) -> int:
    """The flat index of the cell nearest the scenario's own values (each varied
    parameter's distance in units of its axis span; 0 for a single cell)."""
    cells = result.ensemble.cells
    if not cells.names:
        return 0
    base = np.array([result.defaults.get(n, np.nan) for n in cells.names])
    span = np.ptp(cells.values, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.where(span > 0, (cells.values - base) / span, 0.0)
    dist = np.nan_to_num(dist, nan=0.0)
    return int(np.argmin(np.sum(dist**2, axis=1)))


def cell_statistics(result, metrics=None, *, quantiles=(0.05, 0.5, 0.95), thresholds=None, reference=None) -> dict:
    """{metric: CellStatistics} of an ensemble `result` (module docstring); `metrics`
    default every metric, `thresholds` {metric: value}, `reference` a flat cell index
    (default `reference_cell`)."""
    from scipy.stats import t

    if result.ensemble is None:
        raise ValueError("statistics: this sweep has no replicates (give sweep(..., replicates=K, jitter=...))")
    metrics = list(result.metrics) if metrics is None else ([metrics] if isinstance(metrics, str) else list(metrics))
    for m in metrics:
        if m not in result.metrics:
            raise ValueError(f"statistics: unknown metric {m!r}; metrics: {', '.join(result.metrics)}")
    thresholds = dict(thresholds or {})
    for m, v in thresholds.items():
        if m not in metrics or not np.isfinite(v):
            raise ValueError(f"statistics: threshold of {m!r} must be a finite number for one of the metrics, got {v!r}")
    qs = tuple(float(q) for q in quantiles)
    if any(not 0 <= q <= 1 for q in qs):
        raise ValueError(f"statistics: quantiles must lie in [0, 1], got {quantiles!r}")
    cell_shape = result.ensemble.cell_shape
    n_cells = int(np.prod(cell_shape, dtype=int))
    ref = reference_cell(result) if reference is None else int(reference)
    if not 0 <= ref < n_cells:
        raise ValueError(f"statistics: reference must be a cell index in [0, {n_cells}), got {reference!r}")
    out = {}
    for m in metrics:
        x = result.metric_grid(m).reshape(n_cells, -1)  # [cells, K], NaN where a solve failed
        n = np.sum(np.isfinite(x), axis=1)
        with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # an all-failed cell's statistics are NaN
            mean = np.nanmean(x, axis=1)
            se = np.nanstd(x, axis=1, ddof=1) / np.sqrt(n)
            quant = {q: np.nanquantile(x, q, axis=1).reshape(cell_shape) for q in qs}
            d = x - x[ref]
            nd = np.sum(np.isfinite(d), axis=1)
            diff = np.nanmean(d, axis=1)
            diff_se = np.nanstd(d, axis=1, ddof=1) / np.sqrt(nd)
            crit = t.ppf(1 - DIFFERENCE_LEVEL / 2, np.maximum(nd - 1, 1))
            differs = (np.abs(diff) > crit * diff_se) & (nd >= 2)
        differs[ref] = False
        exceed = None
        if m in thresholds:
            with np.errstate(invalid="ignore", divide="ignore"):
                exceed = (np.sum(x > thresholds[m], axis=1) / n).reshape(cell_shape)
        out[m] = CellStatistics(m, mean.reshape(cell_shape), se.reshape(cell_shape), quant, thresholds.get(m), exceed,
                                n.reshape(cell_shape), ref, diff.reshape(cell_shape), diff_se.reshape(cell_shape),
                                differs.reshape(cell_shape))
    return out

