"""Sensitivity maps: one metric and its gradient over a grid of two parameters.

`sensitivity_map` computes the metric and its sensitivity to both parameters (pointwise
or smoothed) at every point of the grid, in one batch, and keeps them as a
`SensitivityMap`, the input of `jaxclunk.plot.plot_sensitivity_map`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..metrics.surrogates import Surrogates
from ..scenario.scenario import Scenario
from ..solve.options import SolverOptions
from .derivatives import (
    GRADIENT_EPSILON,
    gradients,
)
from .result import Sensitivity
from .smoothed_lanes import DEFAULT_SMOOTHING
from .smoothing import Smoothing
from .vocabulary import (
    one_metric,
)


@dataclasses.dataclass(frozen=True)
class SensitivityMap:
    """The metric and its gradient over a 2-D grid of two parameters: `axes`
    {name: values} (first axis = rows), `value` [n₀, n₁], `gradient` [n₀, n₁, 2]
    (∂m/∂p₀, ∂m/∂p₁), `result` [n₀, n₁]; NaN at failed points."""

    metric: str
    axes: dict
    value: np.ndarray
    gradient: np.ndarray
    result: np.ndarray
    sensitivity: Sensitivity

    @property
    def names(self) -> tuple[str, str]:
        return tuple(self.axes)

    @property
    def elasticity(self) -> np.ndarray:
        """[n₀, n₁, 2] ∂ ln m / ∂ ln p at each grid point."""
        return self.sensitivity.elasticity.reshape(self.value.shape + (2,))

    @property
    def significant(self) -> np.ndarray | None:
        """[n₀, n₁, 2] |∂m/∂p| > 2 standard errors (None for pointwise derivatives)."""
        sig = self.sensitivity.significant
        return None if sig is None else sig.reshape(self.value.shape + (2,))


def sensitivity_map(
    base: Scenario,
    metric: str,
    axes: dict,
    *,
    mode: str | None = None,
    chunk: int = 64,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    progress: bool = False,
    epsilon: float | None = GRADIENT_EPSILON,
    smoothing: Smoothing | None = DEFAULT_SMOOTHING,
) -> SensitivityMap:
    """Metric and gradient over the grid `axes` = {name₀: values, name₁: values} (two
    parameters, each with at least two increasing values), in one batched call
    (`gradients`, with its `smoothing`: each grid point's gradient with its standard
    error, so the map shows where the sign is significant)."""
    from ..sweeps.variants import Variants

    one_metric(metric)
    if len(axes) != 2:
        raise ValueError(f"sensitivity map: exactly two axes are needed, got {len(axes)} ({list(axes)})")
    for name, vals in axes.items():
        v = np.asarray(vals, dtype=float)
        if v.ndim != 1 or v.size < 2:
            raise ValueError(f"sensitivity map: axis {name!r} needs at least two points, got {v.size}")
        if not np.all(np.isfinite(v)) or np.any(np.diff(v) <= 0):
            raise ValueError(f"sensitivity map: axis {name!r} must be finite and increasing, got {v}")
    grid = Variants.grid(axes)
    sens = gradients(base, metric, grid.names, grid.values, mode=mode, chunk=chunk, options=options,
                     surrogates=surrogates, progress=progress, epsilon=epsilon, smoothing=smoothing)
    shape = grid.grid_shape
    return SensitivityMap(
        metric=metric,
        axes=dict(grid.axes),
        value=sens.metric_value.reshape(shape),
        gradient=sens.gradient.reshape(shape + (2,)),
        result=sens.result.reshape(shape),
        sensitivity=sens,
    )
