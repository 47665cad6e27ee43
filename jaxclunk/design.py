"""Gradient-based design: minimise a clunk surrogate over a few bounded parameters.

    minimise  m(p)   subject to  lo_i ≤ p_i ≤ hi_i,

solved by L-BFGS-B (scipy.optimize, a bounded quasi-Newton method) on the scaled
variables u_i = (p_i − lo_i)/(hi_i − lo_i) ∈ [0, 1], with the value and gradient from one
gradient solve per iteration (`jaxclunk.sensitivity`). A failed solve at a trial
point is reported as an infinite value, so the line search backs off from it.

By default the objective is the expected metric under the declared jitter
(`jaxclunk.smoothing`, `smoothing=DEFAULT_SMOOTHING`) and the gradient its smoothed
derivative: after the brake release the pointwise metric is a chaotic function of the
parameters, whose pointwise gradient would steer the search by roughness. The history
keeps each evaluation's standard error, so a reduction smaller than it is visible as
noise. `smoothing=None` optimises the pointwise metric.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize

from .scenario import Scenario, check_parameter_bounds, get_parameter, set_parameters
from .sensitivity import DEFAULT_SMOOTHING, GRADIENT_EPSILON, _at_epsilon, _one_metric, check_request, gradient
from .solver import SolverOptions
from .surrogates import Surrogates


@dataclasses.dataclass(frozen=True)
class Design:
    """Result of `optimise`: the parameter `names`, `bounds` [(lo, hi)], the `start` and
    `optimum` values, the metric at both, the `history` of (values, metric, standard
    error of the metric: 0 for a pointwise objective) per evaluation, and scipy's
    `message` and `success`."""

    metric: str
    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    start: np.ndarray
    optimum: np.ndarray
    start_value: float
    optimum_value: float
    history: list
    n_iterations: int
    success: bool
    message: str

    @property
    def reduction(self) -> float:
        """Relative reduction 1 − m(optimum)/m(start) [-] (NaN when m(start) is 0 or failed)."""
        if not np.isfinite(self.start_value) or self.start_value == 0:
            return float("nan")
        return 1.0 - self.optimum_value / self.start_value

    def scenario(self, base: Scenario) -> Scenario:
        """`base` with the optimum set (for re-simulation, e.g. with the exact reference)."""
        return set_parameters(base, dict(zip(self.names, self.optimum)))


def optimise(
    base: Scenario,
    metric: str,
    bounds: dict,
    *,
    start: dict | None = None,
    mode: str | None = None,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    max_iterations: int = 15,
    tolerance: float = 1e-4,
    epsilon: float | None = GRADIENT_EPSILON,
    smoothing=DEFAULT_SMOOTHING,
) -> Design:
    """Minimise surrogate `metric` of `base` over `bounds` {name: (lo, hi)} from `start`
    (default: the values in `base`, clipped into the bounds; given values must lie inside),
    at the smoothing width `epsilon` of the gradients (`sensitivity.GRADIENT_EPSILON`)."""
    base = _at_epsilon(base, epsilon)
    names, lo, hi = check_parameter_bounds(base, bounds)
    check_request(base, _one_metric(metric), names)
    if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"design: max_iterations must be a positive integer, got {max_iterations!r}")
    if start is not None:
        unknown = set(start) - set(names)
        if unknown:
            raise ValueError(f"design: start values for parameters without bounds: {sorted(unknown)}")
        for n, v in start.items():
            lo_n, hi_n = bounds[n]
            if not (np.isfinite(v) and float(lo_n) <= v <= float(hi_n)):
                raise ValueError(f"design: start value {v} of {n!r} is outside its bounds {bounds[n]}")
    p_start = np.array([float(get_parameter(base, n)) if start is None or n not in start else float(start[n])
                        for n in names])
    p_start = np.clip(p_start, lo, hi)
    span = hi - lo
    history = []

    def objective(u):
        p = lo + span * np.asarray(u)
        try:  # a trial point may break a combination (e.g. knot order): report it as inf
            trial = set_parameters(base, dict(zip(names, p)))
        except ValueError:
            history.append((p.copy(), np.inf, 0.0))
            return np.inf, np.zeros(len(names))
        sens = gradient(trial, metric, names, mode=mode, options=options, surrogates=surrogates, epsilon=None,
                        smoothing=smoothing)
        if smoothing is None:
            value, error = float(sens.metric_value[0]), 0.0
        else:
            value, error = float(sens.expected_value[0]), float(sens.expected_error[0])
        grad = sens.gradient[0] * span
        ok = bool(sens.ok[0]) and np.isfinite(value) and np.all(np.isfinite(grad))
        history.append((p.copy(), value if ok else np.inf, error))
        return (value, grad) if ok else (np.inf, np.zeros_like(grad))

    u0 = (p_start - lo) / span
    res = minimize(objective, u0, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(names),
                   options={"maxiter": max_iterations, "ftol": tolerance, "gtol": 1e-10})
    start_value = history[0][1]
    best = min(history, key=lambda h: h[1])
    return Design(
        metric=metric,
        names=names,
        bounds=tuple(zip(lo.tolist(), hi.tolist())),
        start=p_start,
        optimum=best[0],
        start_value=float(start_value),
        optimum_value=float(best[1]),
        history=history,
        n_iterations=int(res.nit),
        success=bool(res.success),
        message=str(res.message),
    )
