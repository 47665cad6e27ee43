"""The result of a sweep: one row per variant (`SweepResult`), with the provenance that
goes with it. No I/O here: `jaxclunk.sweeps.io` writes and reads results.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..scenario.parameters import get_parameter, named_parameter, named_parameters, parameter_unit
from ..scenario.scenario import Scenario
from ..solve.options import result_code, result_name
from .ensemble import Ensemble
from .variants import Variants

#: Result code of the variants of a chunk that failed twice on a cluster (its worker died
#: or it raised, twice): not a diffrax code; their metrics are NaN and their steps -1.
CHUNK_FAILED = -1


@dataclasses.dataclass
class SweepResult:
    """One row per variant: `values` of the varied parameters, every surrogate
    `metrics[name]`, the diffrax `result` code (`CHUNK_FAILED` where the chunk could not
    be solved), `n_steps`, `n_rejected`; `ok` flags successful solves. `wall_time` [s]
    is this run's, compile included; `compile_time` [s] the time spent compiling (or
    loading compiled programs from the persistent cache), summed over the processes
    that solved chunks, one `ChunkTiming` each in `timings`; `n_devices` chunks were
    split over; `n_resumed` chunks were read back from an interrupted run's store;
    `errors` {chunk index: message} of chunks that failed twice on a cluster.
    `defaults` are the scenario's scalar parameters (the values of those not varied),
    `attrs` provenance written with the results (`jaxclunk.sweeps.store`). `ensemble`
    (`jaxclunk.sweeps.ensemble.Ensemble`, None for a plain sweep): the variants are its
    cells' replicates, cell major. `units` {parameter: unit} of the named parameters
    among the defaults and the varied ones, `metric_classes` {metric: class} as the
    scenario's preset declares them ("" where it declares none)."""

    variants: Variants
    metrics: dict
    result: np.ndarray
    n_steps: np.ndarray
    n_rejected: np.ndarray
    wall_time: float
    compile_time: float
    n_devices: int = 1
    timings: tuple = ()
    defaults: dict = dataclasses.field(default_factory=dict)
    attrs: dict = dataclasses.field(default_factory=dict)
    n_resumed: int = 0
    errors: dict = dataclasses.field(default_factory=dict)
    ensemble: Ensemble | None = None
    units: dict = dataclasses.field(default_factory=dict)
    metric_classes: dict = dataclasses.field(default_factory=dict)

    @property
    def ok(self) -> np.ndarray:
        return self.result == result_code("successful")

    @property
    def n_failed(self) -> int:
        return int(np.sum(~self.ok))

    @property
    def shape(self) -> tuple:
        """The layout of the variants: the grid shape (an ensemble: its cells' shape, then
        the replicates), or (n_variants,)."""
        if self.ensemble is not None:
            return (*self.ensemble.cell_shape, self.ensemble.replicates)
        return tuple(self.variants.grid_shape or (len(self.variants),))

    def metric_grid(self, name: str) -> np.ndarray:
        """A metric reshaped to `shape` (failed variants NaN)."""
        return np.where(self.ok, self.metrics[name], np.nan).reshape(self.shape)

    def parameter_grid(self, name: str) -> np.ndarray:
        """The values of a varied (or jittered) parameter, reshaped to `shape`."""
        return self.variants.values[:, self.variants.names.index(name)].reshape(self.shape)

    def statistics(self, metrics=None, *, quantiles=(0.05, 0.5, 0.95), thresholds: dict | None = None,
                   reference=None) -> dict:
        """Per cell of an ensemble, {metric: `jaxclunk.sweeps.statistics.CellStatistics`}:
        the mean, its standard error, `quantiles`, P(metric > threshold) for the metrics of
        `thresholds`, and whether each cell differs from the `reference` cell (paired over
        the common random numbers; default: the cell nearest the scenario's values)."""
        from .statistics import cell_statistics

        return cell_statistics(self, metrics, quantiles=quantiles, thresholds=thresholds, reference=reference)

    def failures(self) -> list[dict]:
        return [
            {**dict(zip(self.variants.names, self.variants.values[i])), "result": result_label(self.result[i])}
            for i in np.flatnonzero(~self.ok)
        ]

    def by_worker(self) -> dict:
        """{worker: {"chunks", "compile", "solve"}} over `timings` [s]."""
        out = {}
        for t in self.timings:
            row = out.setdefault(t.worker, {"chunks": 0, "compile": 0.0, "solve": 0.0})
            row["chunks"] += 1
            row["compile"] += t.compile
            row["solve"] += t.solve
        return out


def result_label(code) -> str:
    return "chunk_failed" if int(code) == CHUNK_FAILED else result_name(code)


def scenario_defaults(scenario: Scenario) -> dict:
    """{name: value} of every named scalar parameter `scenario` has (SI units,
    `jaxclunk.scenario.parameters.named_parameters`)."""
    out = {}
    for name in named_parameters(scenario):  # (composite ones raise where they do not apply)
        try:
            value = get_parameter(scenario, name)
        except ValueError:
            continue
        if np.ndim(value) == 0:
            out[name] = float(value)
    return out


def parameter_units(scenario: Scenario, names) -> dict:
    """{name: unit} of the named parameters among `names` (a dotted name has none here)."""
    return {n: parameter_unit(scenario, n) for n in names if named_parameter(scenario, n) is not None}


@dataclasses.dataclass(frozen=True)
class ChunkTiming:
    """One solved chunk: its `index`, the `worker` process that solved it
    ("host:pid"), the seconds it spent `compile`-ing (trace, lowering and XLA compile,
    or loading the program from the persistent cache: `jaxclunk._jax.compile_clock`) and
    the rest of its wall time, `solve` [s]."""

    index: int
    worker: str
    compile: float
    solve: float
