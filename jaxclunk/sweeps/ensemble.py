"""Ensembles: every cell of a sweep as K jittered replicates.

The clunk totals after the brake release are chaotic: one solve per cell is one sample of
its spread, and neighbouring cells differ by chance as much as by trend. An ensemble
solves each cell K times, each replicate r with the jittered parameters at

    p_j = p_j(cell) + u_rj h_j,     u_rj uniform on [−1, 1] (or normal, σ = 1/2, truncated),

h_j the half-width of parameter j's jitter: absolute [its unit], or relative to its value
in the cell ("5%": h = 0.05 |p_j(cell)|). The draws u are common random numbers: replicate
r has the same u_r in every cell, so the difference of two cells is paired, replicate by
replicate, and its spread is that of the trend, not of two independent samples.

`jittered_variants` lays the ensemble out as the plain variants the engine solves (cell
major, replicate minor); `Ensemble` keeps the cells and draws, so the result can put the
replicates on their own dimension (`SweepResult.metric_grid`, `jaxclunk.sweeps.io`) and
summarise each cell (`jaxclunk.sweeps.statistics`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..scenario.parameters import get_parameter
from ..scenario.scenario import Scenario
from ..scenario.tolerances import tolerance_bands
from .variants import Variants

#: The distributions of a jitter over its band [−h, h].
JITTER_DISTRIBUTIONS = ("uniform", "normal")


@dataclasses.dataclass(frozen=True)
class Ensemble:
    """`cells` the grid or list of cells (a single cell with no varied parameter: names
    () and one empty row), `replicates` K, the `jittered` parameters with their `spec`
    {name: absolute half-width [unit] or "R%"}, the `distribution`, the `seed` and the
    unit draws `noise` [K, n_jittered] (common to every cell)."""

    cells: Variants
    replicates: int
    jittered: tuple
    spec: dict
    distribution: str
    seed: int
    noise: np.ndarray

    @property
    def cell_shape(self) -> tuple:
        """The cells' grid shape ((n_cells,) for a list, () for a single cell)."""
        if self.cells.grid_shape is not None:
            return tuple(self.cells.grid_shape)
        return () if not self.cells.names else (len(self.cells),)

    def describe(self) -> str:
        """The jitter in words: "name ± h, ..." (h as given: a half-width or "R%")."""
        return ", ".join(f"{n} ± {h}" if isinstance(h, str) else f"{n} ± {h:g}" for n, h in self.spec.items())

    def spec_json(self) -> dict:
        return {"spec": {k: (v if isinstance(v, str) else float(v)) for k, v in self.spec.items()},
                "distribution": self.distribution, "seed": int(self.seed), "replicates": int(self.replicates)}


def jitter_noise(distribution: str, shape, seed: int) -> np.ndarray:
    """Unit jitter draws on [−1, 1] (multiples of a half-width): "uniform", or "normal"
    with σ = 1/2 truncated to [−1, 1] (draws outside are drawn again, so the band holds
    95.4 % of the untruncated normal and every value lies in the band)."""
    if distribution not in JITTER_DISTRIBUTIONS:
        raise ValueError(f"jitter: unknown distribution {distribution!r}; distributions: "
                         f"{', '.join(JITTER_DISTRIBUTIONS)}")
    rng = np.random.default_rng(seed)
    if distribution == "uniform":
        return rng.uniform(-1.0, 1.0, size=shape)
    out = 0.5 * rng.standard_normal(shape)
    outside = np.abs(out) > 1
    while outside.any():
        out[outside] = 0.5 * rng.standard_normal(int(outside.sum()))
        outside = np.abs(out) > 1
    return out


def parse_jitter(base: Scenario, jitter) -> dict:
    """{name: half-width} from `jitter`: a dict {name: h [unit] (a positive number) or
    "R%" (relative to the value in each cell)}, or "bands": every parameter of the
    scenario's tolerance table (`jaxclunk.scenario.tolerances.tolerance_bands`)."""
    if isinstance(jitter, str):
        if jitter != "bands":
            raise ValueError(f"sweep: jitter must be a dict {{name: half-width or 'R%'}} or 'bands', got {jitter!r}")
        return tolerance_bands(base)
    if not isinstance(jitter, dict) or not jitter:
        raise ValueError(f"sweep: jitter must be a non-empty dict {{name: half-width or 'R%'}} or 'bands', "
                         f"got {jitter!r}")
    out = {}
    for name, h in jitter.items():
        get_parameter(base, name)  # an unknown name raises with the valid list
        if isinstance(h, str):
            text = h.strip()
            try:
                value = float(text[:-1]) if text.endswith("%") else None
            except ValueError:
                value = None
            if value is None or not np.isfinite(value) or value <= 0:
                raise ValueError(f"sweep: jitter of {name!r} must be a positive number (its half-width in its "
                                 f"own unit) or a positive percentage like '5%', got {h!r}")
            out[name] = f"{value:g}%"
        elif isinstance(h, bool) or not isinstance(h, (int, float, np.floating)) or not (np.isfinite(h) and h > 0):
            raise ValueError(f"sweep: jitter half-width of {name!r} must be a positive finite number in its own "
                             f"unit, got {h!r}")
        else:
            out[name] = float(h)
    return out


def jittered_variants(base: Scenario, variants: Variants | None, replicates, jitter, distribution: str = "uniform",
                      seed: int = 0) -> tuple[Variants, Ensemble]:
    """The variants of an ensemble, cell major and replicate minor, and its `Ensemble`:
    each cell of `variants` (None: one cell at the scenario's values) `replicates` times,
    the parameters of `jitter` (`parse_jitter`) drawn around their value in the cell."""
    if isinstance(replicates, bool) or not isinstance(replicates, (int, np.integer)) or replicates < 2:
        raise ValueError(f"sweep: replicates must be an integer of at least 2 (a mean needs a spread), "
                         f"got {replicates!r}")
    if jitter is None:
        raise ValueError("sweep: replicates need a jitter (identical replicates would repeat one solve)")
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        raise ValueError(f"sweep: seed must be an integer, got {seed!r}")
    spec = parse_jitter(base, jitter)
    cells = variants if variants is not None else Variants((), np.zeros((1, 0)))
    jittered = tuple(spec)
    names = tuple(cells.names) + tuple(n for n in jittered if n not in cells.names)
    k = int(replicates)
    noise = jitter_noise(distribution, (k, len(jittered)), int(seed))
    fixed = [float(get_parameter(base, n)) for n in names[len(cells.names):]]
    rows = np.concatenate([cells.values, np.broadcast_to(fixed, (len(cells), len(fixed)))], axis=1)
    values = np.repeat(rows[:, None, :], k, axis=1)  # [n_cells, K, n_names]
    for j, name in enumerate(jittered):
        col = names.index(name)
        h = spec[name]
        half = (float(h[:-1]) / 100 * np.abs(rows[:, col]) if isinstance(h, str)
                else np.full(len(cells), float(h)))  # [n_cells]
        values[:, :, col] += half[:, None] * noise[None, :, j]
    ensemble = Ensemble(cells, k, jittered, spec, distribution, int(seed), noise)
    return Variants(names, values.reshape(-1, len(names))), ensemble
