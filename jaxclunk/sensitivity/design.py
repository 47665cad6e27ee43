"""Gradient-based design: minimise a clunk surrogate over a few bounded parameters.

    minimise  m(p)   subject to  lo_i ≤ p_i ≤ hi_i,

solved by L-BFGS-B (scipy.optimize, a bounded quasi-Newton method) on the scaled
variables u_i = (p_i − lo_i)/(hi_i − lo_i) ∈ [0, 1], with the value and gradient from one
gradient solve per iteration (`jaxclunk.sensitivity`). A failed solve at a trial
point is reported as an infinite value, so the line search backs off from it.

By default the objective is the expected metric under a jitter of each parameter by
`DESIGN_JITTER` = 5 % of its bound's span hi − lo (absolute: one smoothing over the whole
design space, the same at every trial point; `jaxclunk.sensitivity.smoothing`) and the gradient its
smoothed derivative: after the brake release the pointwise metric is a chaotic function of
the parameters, whose pointwise gradient would steer the search by roughness. The span
sets the scale because the design moves over the span: a 1 % jitter of the point (the sensitivities' default before
the tolerance bands) jitters a 20 ms brake release by 0.2 ms, and on the chaotic impact energy that
leaves the gradient noise: L-BFGS-B stalls in its line search without a better point, where
with the span jitter it moves straight to the better bounds (the sensitivity notebook's
design study on the full crest). The history keeps each evaluation's
standard error, so a reduction smaller than it is visible as noise. `smoothing` may also
be a `Smoothing` (relative to each trial point) or None (the pointwise metric).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..metrics.surrogates import Surrogates
from ..scenario.parameters import check_parameter_bounds, get_parameter, set_parameters
from ..scenario.scenario import Scenario
from ..solve.options import SolverOptions
from .derivatives import GRADIENT_EPSILON, at_epsilon, gradient
from .smoothing import Smoothing
from .vocabulary import check_request, one_metric

#: The design's jitter unless given: this fraction of each bound's span (module docstring).
DESIGN_JITTER = 0.05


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
    smoothing=DESIGN_JITTER,
) -> Design:
    """Minimise surrogate `metric` of `base` over `bounds` {name: (lo, hi)} from `start`
    (default: the values in `base`, clipped into the bounds; given values must lie inside),
    at the smoothing width `epsilon` of the gradients (`jaxclunk.sensitivity.GRADIENT_EPSILON`).
    `smoothing`: a fraction f of each span (the jitter f (hi − lo), module docstring), a
    `Smoothing`, or None for the pointwise metric."""
    base = at_epsilon(base, epsilon)
    names, lo, hi = check_parameter_bounds(base, bounds)
    check_request(base, one_metric(metric), names, surrogates)
    span_jitter = not (smoothing is None or isinstance(smoothing, Smoothing))
    if span_jitter:
        if isinstance(smoothing, bool) or not isinstance(smoothing, (int, float)) or not 0 < smoothing <= 0.5:
            raise ValueError(f"design: smoothing must be a fraction of the span in (0, 0.5], a Smoothing or None, "
                             f"got {smoothing!r}")
        at_zero = [n for n, a, b in zip(names, lo, hi) if a <= 0 <= b]
        if at_zero:
            raise ValueError(f"design: the bounds of {at_zero} include 0, where a jitter relative to the point is "
                             "none; give a Smoothing with scales of your own, or bounds away from 0")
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
        sm = (Smoothing(scale={n: smoothing * w / abs(v) for n, w, v in zip(names, span, p)}) if span_jitter
              else smoothing)
        sens = gradient(trial, metric, names, mode=mode, options=options, surrogates=surrogates, epsilon=None,
                        smoothing=sm)
        if smoothing is None:
            value, error = float(sens.metric_value[0]), 0.0
        else:
            value, error = float(sens.expected_value[0]), float(sens.expected_error[0])
        grad = sens.gradient[0] * span
        ok = bool(sens.ok[0]) and np.isfinite(value) and np.all(np.isfinite(grad))
        history.append((p.copy(), value if ok else np.inf, error))
        return (value, grad) if ok else (np.inf, np.zeros_like(grad))

    u0 = (p_start - lo) / span
    from scipy.optimize import minimize  # on first use: a slow import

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
