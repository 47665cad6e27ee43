"""Designs of experiments: `Variants` names scalar scenario parameters and holds one row of
values per variant: a full-factorial grid (which keeps its grid shape) or a sample
(Sobol', Latin hypercube or random) of a box.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._jax.validation import check_bounds


@dataclasses.dataclass(frozen=True)
class Variants:
    """`names` of the varied parameters, `values` (n_variants, n_params), and the
    `grid_shape` of a full-factorial grid (None for lists and samples)."""

    names: tuple
    values: np.ndarray
    grid_shape: tuple | None = None
    axes: dict | None = None

    def __post_init__(self):
        values = np.asarray(self.values, dtype=float)
        if values.ndim != 2 or values.shape[1] != len(self.names):
            raise ValueError(
                f"variants: values must have shape (n_variants, {len(self.names)}), got {values.shape}"
            )
        if values.shape[0] < 1:
            raise ValueError("variants: at least one variant is required")
        if not np.all(np.isfinite(values)):
            raise ValueError("variants: values must be finite")
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "names", tuple(self.names))

    def __len__(self):
        return self.values.shape[0]

    @classmethod
    def grid(cls, axes: dict) -> "Variants":
        """Full-factorial grid: {name: 1-D values}; variant order is C order over axes."""
        if not axes:
            raise ValueError("grid: at least one axis is required")
        names = tuple(axes)
        arrays = []
        for name, vals in axes.items():
            arr = np.asarray(vals, dtype=float)
            if arr.ndim != 1 or arr.size < 1:
                raise ValueError(f"grid: axis {name!r} needs at least one value")
            arrays.append(arr)
        mesh = np.meshgrid(*arrays, indexing="ij")
        values = np.stack([m.ravel() for m in mesh], axis=1)
        return cls(names, values, tuple(a.size for a in arrays), dict(zip(names, arrays)))

    @classmethod
    def linspace(cls, spec: dict) -> "Variants":
        """Grid from {name: (start, stop, n)} (the CLI's NAME=START:STOP:N)."""
        axes = {}
        for name, (start, stop, n) in spec.items():
            n = int(n)
            if n < 1:
                raise ValueError(f"grid {name}: N must be at least 1, got {n}")
            if stop < start:
                raise ValueError(f"grid {name}: STOP ({stop}) must not be below START ({start})")
            axes[name] = np.linspace(start, stop, n)
        return cls.grid(axes)

    @classmethod
    def sample(cls, bounds: dict, n: int, method: str = "sobol", seed: int = 0) -> "Variants":
        """Random or quasi-random samples within {name: (low, high)}: method 'sobol',
        'lhs' (Latin hypercube) or 'random' (scipy.stats.qmc / numpy)."""
        from scipy.stats import qmc

        if n < 1:
            raise ValueError(f"sample: the number of samples must be at least 1, got {n}")
        names, low, high = check_bounds("sample", bounds)
        d = len(names)
        if method == "sobol":
            unit = qmc.Sobol(d, scramble=True, seed=seed).random(n)
        elif method == "lhs":
            unit = qmc.LatinHypercube(d, seed=seed).random(n)
        elif method == "random":
            unit = np.random.default_rng(seed).random((n, d))
        else:
            raise ValueError(f"sample: method must be 'sobol', 'lhs' or 'random', got {method!r}")
        return cls(names, qmc.scale(unit, low, high))
