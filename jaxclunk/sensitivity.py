"""Gradients of the clunk-metric surrogates with respect to scenario parameters.

For parameters p (named as in `jaxclunk.scenario.parameter_names`) and a surrogate
metric m (a name of `metric_names`, e.g. `transmission.impact_energy`),

    m(p) = finalise(∫₀ᵀ rates(t, y(t; p); p) dt)[metric],

the smoothed solve of `jaxclunk.simulate` with the accumulators as extra states. The
gradient ∂m/∂p is the exact derivative of the discrete solve (discretise-then-optimise)
with the accepted step sizes held fixed (diffrax stops gradients through its step-size
controller):

- `mode="forward"` (default): `jax.jacfwd`, one tangent per parameter
  (`diffrax.ForwardMode`); every metric comes out of the same solve;
- `mode="reverse"`: backpropagation through the steps with diffrax's recursive
  checkpointing (`SolverOptions.checkpoints`); one backward pass per metric, cost
  independent of the number of parameters.

Gradients run at `GRADIENT_OPTIONS` (tolerances 1000x tighter than the value
defaults) unless given options, and at the smoothing width `GRADIENT_EPSILON` (10 nm,
not the scenario default 1 nm) unless given `epsilon`: see there why.

Forward mode is the default because for the few parameters a study usually asks about
it is the cheaper: the tangents share the implicit stages' Newton iterations and linear
solves. Measured on the full crest (benchmarks/README.md, 20,000 checkpoints): 8
parameters, forward 3.6× one solve at the same tolerances, reverse 6.8× (compile 22 s
and 53 s); all 58 parameters, forward 17.7×, reverse 9.3× (compile 12 s and 108 s, peak
memory 1.1 and 2.2 GB).

Elasticities e_i = ∂ ln m / ∂ ln p_i = (p_i / m) ∂m/∂p_i make parameters of different
units comparable: a 1 % change of p_i changes m by about e_i %.

Both modes run under `jax.vmap` (`gradients`: many parameter points in one compiled
batch), and every solve keeps its diffrax result code: a failed member is reported, its
value and gradient set to NaN and flagged, never passed off as a number.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .batch import batched_scenario, map_chunks
from .scenario import Scenario, get_parameter, parameter_names, set_parameters
from .simulate import SurrogateRates, _solve, mesh_names
from .smoothing import Estimate, Smoothing, estimate, resolved
from .solver import SolverOptions, result_code, result_name
from .surrogates import Surrogates

MODES = ("reverse", "forward")

#: Default solver options of every gradient: Kvaerno5 (where the gradients were verified
#: against finite differences), at tolerances 1000x tighter than `SolverOptions()`. The
#: gradient is the derivative of the discrete solve, and at the value defaults it is not
#: converged: on the short crest halving the tolerances moved the final-drive impact
#: energy by 1e-4 but its derivative w.r.t. the brake release time from +115 to −81 J/s.
#: At 1e-3x the gradients match central finite differences to ~1e-3 (tests/test_gradients.py)
#: for about 2.2x the steps.
GRADIENT_OPTIONS = SolverOptions(solver="kvaerno5").scaled(1e-3)

#: Backlash smoothing width ε [m] every gradient is taken at unless told otherwise
#: (`epsilon=None` keeps the scenario's). The scenario default (1 nm,
#: `scenario.DEFAULT_EPSILON`) follows the exact law best, but its 5 ns flank crossings
#: fall inside the steps, and the derivative of the discrete solve through them is off:
#: on the short crest ∂E_transmission/∂D came out −0.2026 against central differences
#: of −0.2118 (4.4 %; steady to 5e-4 between two steps h). At 10 nm the gradients match
#: the differences to ~1e-3 (tests/test_gradients.py).
GRADIENT_EPSILON = 1e-8

#: Scenario attributes a user may ask about that have no derivative: structure, not value.
NON_DIFFERENTIABLE = {
    "t0": "the start of the horizon fixes the initial state rule, not a model value",
    "t1": "the horizon decides which events are inside the metric window",
    "engine_node": "a node name (structure)",
    "brake_nodes": "node names (structure)",
    "wheel_node": "a node name (structure)",
    "solver": "a solver choice, not a value",
}


def metric_names(scenario: Scenario, surrogates: Surrogates | None = None) -> tuple[str, ...]:
    """The differentiable surrogate metrics of `scenario` (with `surrogates`, default
    `Surrogates()`): per lash element `<mesh>.time_in_clearance` [s], `.onsets` [-],
    `.impact_energy` [J], `.peak_impact_velocity` [m/s], `.first_reengagement_time` [s],
    `_velocity` [m/s] and `_energy` [J], and the vehicle's `vehicle.jerk_lp` [m/s³]."""
    return (Surrogates() if surrogates is None else surrogates).metric_names(mesh_names(scenario))


def _leaf_positions(scenario: Scenario, names) -> list[int]:
    """Position of each parameter's leaf in the scenario pytree: two names with the same
    position (a named parameter and its dotted alias) are one parameter."""
    from .scenario import accessor

    leaves, treedef = jax.tree_util.tree_flatten(scenario)
    indexed = jax.tree_util.tree_unflatten(treedef, list(range(len(leaves))))
    return [accessor(scenario, n)(indexed) for n in names]


def default_parameters(scenario: Scenario, *, nonzero: bool = False) -> tuple[str, ...]:
    """Every scalar parameter the CLI's `--set` accepts for `scenario` (named and dotted),
    each leaf once: a dotted alias of a named parameter (`element.transmission_mesh.lash`
    for `lash_transmission`) is left out. `nonzero`: also those that are 0 at the
    scenario's point, where a relative jitter is none (a smoothed sensitivity's default)."""
    scalars = []
    for name in parameter_names(scenario):
        try:
            if np.ndim(get_parameter(scenario, name)) == 0:
                scalars.append(name)
        except ValueError:
            continue
    out, seen = [], set()
    for name, leaf in zip(scalars, _leaf_positions(scenario, scalars)):  # one flatten for all
        if leaf not in seen:
            seen.add(leaf)
            out.append(name)
    if nonzero:
        out = [name for name in out if float(get_parameter(scenario, name)) != 0.0]
    return tuple(out)


def check_request(scenario: Scenario, metric, parameters, surrogates=None) -> tuple[tuple[str, ...], np.ndarray]:
    """Validate a gradient request before anything is traced: the metric (a name or a
    sequence of names) is a surrogate, every parameter is a known, scalar,
    differentiable parameter, listed once. Returns (names, values at the scenario's point)."""
    known = metric_names(scenario, surrogates)
    for m in _metrics_arg(metric)[0]:
        if m not in known:
            raise ValueError(f"sensitivity: unknown metric {m!r}; differentiable metrics: {', '.join(known)}")
    names = (parameters,) if isinstance(parameters, str) else tuple(parameters)
    if not names:
        raise ValueError("sensitivity: no parameters given")
    if len(set(names)) != len(names):
        raise ValueError(f"sensitivity: a parameter is listed twice in {names}")
    values = []
    for name in names:
        if name in NON_DIFFERENTIABLE:
            raise ValueError(f"sensitivity: parameter {name!r} is not differentiable: {NON_DIFFERENTIABLE[name]}")
        value = get_parameter(scenario, name)  # unknown names raise with the valid list
        if np.ndim(value) != 0:
            raise ValueError(f"sensitivity: parameter {name!r} is not a scalar (shape {np.shape(value)})")
        values.append(float(value))
    leaves = {}
    for name, leaf in zip(names, _leaf_positions(scenario, names)):
        if leaf in leaves:
            raise ValueError(f"sensitivity: {name!r} and {leaves[leaf]!r} are the same parameter")
        leaves[leaf] = name
    return names, np.asarray(values)


def _options(options: SolverOptions | None, mode: str | None, smoothing=None) -> SolverOptions:
    """The options of a gradient solve: `mode` if given, else the adjoint of `options`
    if given, else forward mode; tolerances `GRADIENT_OPTIONS` (pointwise) or
    `SMOOTHED_OPTIONS` (with a smoothing) unless `options` are given."""
    if mode is not None and mode not in MODES:
        raise ValueError(f"sensitivity: mode must be one of {MODES}, got {mode!r}")
    if smoothing is not None and not isinstance(smoothing, Smoothing):
        raise ValueError(f"sensitivity: smoothing must be a jaxclunk.smoothing.Smoothing or None, got {smoothing!r}")
    if options is None:
        default = GRADIENT_OPTIONS if smoothing is None else SMOOTHED_OPTIONS
        return dataclasses.replace(default, adjoint=mode or "forward")
    return options if mode is None else dataclasses.replace(options, adjoint=mode)


def _at_epsilon(scenario: Scenario, epsilon) -> Scenario:
    """`scenario` with the smoothing width `epsilon` [m] (None: unchanged)."""
    if epsilon is None:
        return scenario
    if not (isinstance(epsilon, (int, float, np.floating)) and np.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"sensitivity: epsilon must be a positive finite width [m] or None, got {epsilon!r}")
    return set_parameters(scenario, {"epsilon": float(epsilon)})


def _check_chunk(chunk) -> None:
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"sensitivity: chunk size must be a positive integer, got {chunk!r}")


def _one_metric(metric) -> str:
    if not isinstance(metric, str):
        raise ValueError(f"sensitivity: one metric name is expected here, got {metric!r}")
    return metric


def _metric_function(scenario, names, metrics, surrogates, options):
    """p ↦ (m [n_metrics], (result code, steps)): the metrics of one smoothed solve at
    the values p (1-D, one per name) of the parameters `names`."""

    def f(p):
        sc = set_parameters(scenario, dict(zip(names, p)))
        extra = SurrogateRates(sc, surrogates)
        ys, result, n_steps, _ = _solve(sc, extra, options, None)
        out = extra.metrics(sc, ys[-1])
        return jnp.stack([out[m] for m in metrics]), (result, n_steps)

    return f


def _jacobian(scenario, names, metrics, surrogates, options, p):
    """(m [n_metrics], ∂m/∂p [n_metrics, n_params], result code, steps) at parameter
    values p (1-D, one per name): jacfwd in forward mode, jacrev in reverse mode."""
    f = _metric_function(scenario, names, metrics, surrogates, options)

    def with_value(p):
        value, aux = f(p)
        return value, (value, *aux)

    jac = jax.jacrev if options.adjoint == "reverse" else jax.jacfwd
    grad, (value, result, n_steps) = jac(with_value, has_aux=True)(p)
    return value, grad, result, n_steps


def _directional(scenario, names, metrics, surrogates, options, p, direction):
    """(m [n_metrics], ∂m/∂p · direction [n_metrics], result code, steps) at p: one
    forward-mode tangent, a lane of a separate-design smoothed sensitivity."""
    f = _metric_function(scenario, names, metrics, surrogates, options)
    value, tangent, (result, n_steps) = jax.jvp(f, (p,), (direction,), has_aux=True)
    return value, tangent, result, n_steps


@eqx.filter_jit
def _directional_batch(scenario, names, metrics, surrogates, options, rows):
    n = len(names)
    return jax.vmap(lambda r: _directional(scenario, names, metrics, surrogates, options, r[:n], r[n:]))(rows)


@eqx.filter_jit
def _single(scenario, names, metrics, surrogates, options, p):
    return _jacobian(scenario, names, metrics, surrogates, options, p)


@eqx.filter_jit
def _batched(scenario, names, metrics, surrogates, options, ps):
    return jax.vmap(lambda p: _jacobian(scenario, names, metrics, surrogates, options, p))(ps)


def _computed_metrics(scenario, metrics, mode, surrogates) -> tuple[str, ...]:
    """Forward mode costs the same for any number of outputs: it computes every metric
    (one compiled program serves them all); reverse mode only those asked for."""
    return metric_names(scenario, surrogates) if mode == "forward" else tuple(metrics)


def _metrics_arg(metric) -> tuple[tuple[str, ...], bool]:
    single = isinstance(metric, str)
    metrics = (metric,) if single else tuple(metric)
    if not metrics:
        raise ValueError("sensitivity: no metric given")
    return metrics, single


@dataclasses.dataclass(frozen=True)
class Sensitivity:
    """Value and gradient of one metric at one or many parameter points.

    `values` [n_points, n_params] are the parameter values (SI units of each parameter),
    `metric_value` [n_points] the metric, `gradient` [n_points, n_params] ∂m/∂p,
    `result` the diffrax result codes and `n_steps` the step counts, `epsilon` [m] the
    backlash smoothing width they were computed at. Failed points (result ≠
    successful) carry NaN in `metric_value` and `gradient`.

    With a `smoothing` (`jaxclunk.smoothing.Smoothing`), `gradient` is the derivative of
    the expected metric under its jitter, and `estimate` (`jaxclunk.smoothing.Estimate`,
    arrays [n_points, n_params]) holds its `standard_error`, the `chaotic` flags (the
    pointwise derivative is dominated by the roughness there), the metric's roughness and
    the pathwise and zeroth-order estimates; `pointwise` is the raw derivative at the
    point where the estimator took tangents (None for the zeroth-order one; `mode` is
    then "none"). Without a smoothing, `gradient` is the pointwise derivative and those
    fields are None.
    """

    metric: str
    names: tuple[str, ...]
    values: np.ndarray
    metric_value: np.ndarray
    gradient: np.ndarray
    result: np.ndarray
    n_steps: np.ndarray
    mode: str
    epsilon: float
    smoothing: Smoothing | None = None
    estimate: Estimate | None = None
    pointwise: np.ndarray | None = None

    @property
    def standard_error(self) -> np.ndarray | None:
        """[n_points, n_params] standard error of `gradient` (None without smoothing)."""
        return None if self.estimate is None else self.estimate.standard_error

    @property
    def expected_value(self) -> np.ndarray | None:
        """[n_points] the expected metric under the jitter (the regression's intercept;
        None without smoothing), with `expected_error` its standard error."""
        return None if self.estimate is None else self.estimate.expected

    @property
    def expected_error(self) -> np.ndarray | None:
        return None if self.estimate is None else self.estimate.expected_se

    @property
    def roughness(self) -> np.ndarray | None:
        """[n_points, n_params] R of the metric over the jitter (`jaxclunk.smoothing`:
        ≈ 0 smooth, ≈ 1 chaotic; per parameter in the separate design, one for all in the
        joint one; None without smoothing)."""
        return None if self.estimate is None else self.estimate.roughness

    @property
    def chaotic(self) -> np.ndarray | None:
        """[n_points, n_params] the pointwise derivative is chaos-dominated (None without smoothing)."""
        return None if self.estimate is None else self.estimate.chaotic

    @property
    def ok(self) -> np.ndarray:
        return self.result == result_code("successful")

    @property
    def elasticity(self) -> np.ndarray:
        """∂ ln m / ∂ ln p = (p / m) ∂m/∂p [-]; NaN where m = 0."""
        return self._relative(self.gradient)

    @property
    def elasticity_error(self) -> np.ndarray | None:
        """Standard error of the elasticity (p / |m|) SE [-] (None without smoothing)."""
        return None if self.standard_error is None else np.abs(self._relative(self.standard_error))

    def _relative(self, g):
        m = self.metric_value[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(m != 0, g * self.values / m, np.nan)

    @property
    def significant(self) -> np.ndarray | None:
        """|gradient| > 2 standard errors: the sign is resolved (None without smoothing)."""
        return None if self.standard_error is None else np.abs(self.gradient) > 2 * self.standard_error

    @property
    def resolved(self) -> np.ndarray | None:
        """[n_points, n_params] the sensitivity is resolved from 0 jointly over the
        parameters of its point (`jaxclunk.smoothing.resolved`: Holm, family-wise 5 %, on
        Student's t with the fit's residual degrees of freedom);
        None without smoothing."""
        if self.standard_error is None:
            return None
        return resolved(self.gradient, self.standard_error, self.smoothing.dof(len(self.names)))

    def failures(self) -> list[dict]:
        return [
            {"index": int(i), "result": result_name(self.result[i]), **dict(zip(self.names, self.values[i]))}
            for i in np.flatnonzero(~self.ok)
        ]

    def ranked(self, point: int = 0) -> list[dict]:
        """Rows {parameter, value, gradient, elasticity, and with a smoothing
        standard_error, elasticity_error, pointwise (None without tangents), chaotic,
        significant, resolved, roughness, separation} of one point, most influential first: by
        |elasticity|, with a smoothing the resolved parameters first (an unresolved one's place
        is noise), parameters with undefined elasticity last. `separation` is how far the
        row's |elasticity| lies above the next row's, in combined standard errors (None for
        the last row): at ≤ `SEPARATED` another seed may swap the two."""
        e = self.elasticity[point]
        if self.smoothing is not None:  # each derived array once, not once per parameter
            se, e_se, chaotic, significant, res, rough = (
                a[point] for a in (self.standard_error, self.elasticity_error, self.chaotic, self.significant,
                                   self.resolved, self.roughness))
        rows = []
        for i, n in enumerate(self.names):
            row = {"parameter": n, "value": float(self.values[point, i]), "gradient": float(self.gradient[point, i]),
                   "elasticity": float(e[i])}
            if self.smoothing is not None:
                row.update(standard_error=float(se[i]), elasticity_error=float(e_se[i]),
                           pointwise=None if self.pointwise is None else float(self.pointwise[point, i]),
                           chaotic=bool(chaotic[i]), significant=bool(significant[i]), resolved=bool(res[i]),
                           roughness=float(rough[i]))
            rows.append(row)
        rows = sorted(rows, key=lambda r: (not r.get("resolved", True),
                                           -abs(r["elasticity"]) if np.isfinite(r["elasticity"]) else np.inf))
        if self.smoothing is not None:
            for r, after in zip(rows, rows[1:] + [None]):
                r["separation"] = None if after is None else _separation(r, after)
        return rows

    def table(self, point: int = 0, top: int | None = None) -> str:
        """The ranked table of one point as text. With a smoothing, "≈ next" marks a row
        whose |elasticity| is within `SEPARATED` combined standard errors of the next
        one's (another seed may swap them), and with `top` a last line says whether the
        top `top` are set apart from the rest that way."""
        ranked = self.ranked(point)
        rows = ranked[:top]
        how = f"{self.mode} mode"
        tangents = self.pointwise is not None
        if self.smoothing is not None:
            sm = self.smoothing
            how = (f"expected under a {self._scale_text()} {sm.design} jitter, {sm.samples_for(len(self.names))} "
                   f"samples, {sm.estimator} estimator; {int(self.resolved[point].sum())} of {len(self.names)} "
                   f"parameters resolved (Holm, family-wise 5 %), the others ranked by noise")
        lines = [
            f"{self.metric} = {self.metric_value[point]:.6g}  ({how}, ε = {self.epsilon:g} m, "
            f"{result_name(self.result[point])}, {int(self.n_steps[point])} steps)",
            f"{'rank':>4}  {'parameter':<34} {'value':>12} {'dm/dp':>13} {'elasticity':>11}"
            + ("  ± s.e.       R" if self.smoothing is not None else "") + ("  pointwise dm/dp" if tangents else ""),
        ]
        for k, r in enumerate(rows, 1):
            line = f"{k:>4}  {r['parameter']:<34} {r['value']:>12.5g} {r['gradient']:>13.5g} {r['elasticity']:>11.4g}"
            if self.smoothing is not None:
                flag = " chaotic" if r["chaotic"] else ""
                sig = ("" if r["resolved"] else " (not resolved among all)" if r["significant"]
                       else " (sign not significant)")
                pointwise = f" {r['pointwise']:>11.4g}" if tangents else ""
                near = "" if r["separation"] is None or _settled(r["separation"]) else " ≈ next"
                line += f"  ±{r['elasticity_error']:<8.3g} {r['roughness']:5.2f}{pointwise}{flag}{sig}{near}"
            lines.append(line)
        if self.smoothing is not None and top is not None and top < len(ranked):
            z = ranked[top - 1]["separation"]
            settled = _settled(z)
            lines.append(
                f"the top {top} {'is' if settled else 'is NOT'} settled at these samples: |elasticity| of rank {top} "
                f"exceeds rank {top + 1}'s by {z:.2g} combined s.e." + ("" if settled else (
                    f" (≤ {SEPARATED:g}: another seed may rank them the other way; more samples, or a larger scale "
                    "where the metric is chaotic)")))
        return "\n".join(lines)

    def _scale_text(self) -> str:
        sm = self.smoothing
        if isinstance(sm.scale, dict):
            return "per-parameter (" + ", ".join(f"{k} {v:g}" for k, v in sm.scale.items()) + f", else {sm.default:g})"
        return f"{100 * sm.scale:g} %"

    def to_json(self, point: int = 0) -> dict:
        """{"metric", "value", "gradients": {p: dm/dp}, "elasticities": {p: e}} (None
        where a number is undefined), plus the solver status; with a smoothing also
        "standard_errors" {p: s.e. of dm/dp}, "smoothing" {scale, samples, estimator, seed,
        design}, "roughness" {p: R of the metric over the jitter}, "expected_value" with its
        "expected_error", "chaotic" and "resolved" {p: bool} and, for the estimators with tangents,
        "pointwise" {p: raw dm/dp at the point}."""
        num = lambda x: float(x) if np.isfinite(x) else None  # noqa: E731
        e = self.elasticity[point]
        out = {
            "metric": self.metric,
            "value": num(self.metric_value[point]),
            "gradients": {n: num(self.gradient[point, i]) for i, n in enumerate(self.names)},
            "elasticities": {n: num(e[i]) for i, n in enumerate(self.names)},
            "mode": self.mode,
            "epsilon": self.epsilon,
            "solver": {"result": result_name(self.result[point]), "n_steps": int(self.n_steps[point])},
        }
        if self.smoothing is not None:
            out["standard_errors"] = {n: num(self.standard_error[point, i]) for i, n in enumerate(self.names)}
            out["smoothing"] = self.smoothing.to_json(len(self.names))
            out["roughness"] = {n: num(self.roughness[point, i]) for i, n in enumerate(self.names)}
            out["expected_value"] = num(self.expected_value[point])
            out["expected_error"] = num(self.expected_error[point])
            if self.pointwise is not None:
                out["pointwise"] = {n: num(self.pointwise[point, i]) for i, n in enumerate(self.names)}
            out["chaotic"] = {n: bool(self.chaotic[point, i]) for i, n in enumerate(self.names)}
            out["resolved"] = {n: bool(self.resolved[point, i]) for i, n in enumerate(self.names)}
        return out


#: Separation (combined standard errors) past which two adjacent ranks count as settled.
SEPARATED = 2.0


def _settled(z) -> bool:
    return z is not None and bool(np.isfinite(z)) and z > SEPARATED


def _separation(row: dict, after: dict) -> float:
    """(|e| − |e'|) / √(s.e.² + s.e.'²) of two ranked rows: how far apart their
    |elasticities| are in combined standard errors (NaN where either is undefined)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = abs(row["elasticity"]) - abs(after["elasticity"])
        return float(gap / np.hypot(row["elasticity_error"], after["elasticity_error"]))


def _finish(metrics, computed, single, names, values, value, grad, result, n_steps, mode, epsilon):
    """Sensitivity (or {metric: Sensitivity}) from the batched outputs: value
    [n_points, n_computed], grad [n_points, n_computed, n_params]."""
    result = np.atleast_1d(np.asarray(result)).astype(int)
    ok = result == result_code("successful")
    value = np.where(ok[:, None], np.asarray(value, dtype=float).reshape(len(result), -1), np.nan)
    grad = np.where(ok[:, None, None], np.asarray(grad, dtype=float).reshape(len(result), len(computed), -1), np.nan)
    n_steps = np.atleast_1d(np.asarray(n_steps))
    out = {
        m: Sensitivity(m, names, np.atleast_2d(values), value[:, computed.index(m)],
                       grad[:, computed.index(m), :], result, n_steps, mode, epsilon)
        for m in metrics
    }
    return out[metrics[0]] if single else out


#: Solver options of a smoothed sensitivity unless given: `SolverOptions()` (Rodas5P at
#: the value defaults), forward mode for the estimators with tangents. Its K + 1 lanes per
#: point are one batch; the tolerance-level scatter of a chaotic metric is part of what
#: the jitter averages, and the standard error carries it.
SMOOTHED_OPTIONS = SolverOptions(adjoint="forward")

#: The smoothing every sensitivity is taken at unless told otherwise (`smoothing=None`:
#: the raw pointwise derivative).
DEFAULT_SMOOTHING = Smoothing()


def _smoothed(base, names, metrics, single, points, smoothing, surrogates, options, chunk, progress):
    """Smoothed sensitivities (`jaxclunk.smoothing`) of `metrics` at `points`
    [n_points, n_params], all lanes in one chunked batch. Separate design: per point and
    parameter K + 1 lanes (the point itself, then K values of that parameter alone);
    joint: per point K + 1 lanes (the point, then K jointly jittered neighbours). Lanes
    are plain solves (a sweep) for the zeroth-order estimator; for the others each lane
    carries forward-mode tangents: along its parameter (separate), along all (joint)."""
    if options.adjoint != "forward":
        raise ValueError("sensitivity: a smoothed sensitivity takes forward-mode tangents or none; "
                         "reverse mode applies to the pointwise derivative only (smoothing=None)")
    points = np.atleast_2d(np.asarray(points, dtype=float))
    n_points, n = points.shape
    for j, name in enumerate(names):
        if np.any(points[:, j] == 0):
            raise ValueError(f"sensitivity: parameter {name!r} is 0 at a point, where a relative jitter "
                             f"is no jitter; smooth it at another point or leave it out")
    sigma = np.array([smoothing.scale_of(name) for name in names])
    noise = smoothing.noise(n)
    xi = np.concatenate([np.zeros((1, noise.shape[1])), noise])  # lane 0: the point itself
    joint = smoothing.design == "joint"
    if joint:
        offsets = points[:, None, :] * sigma * xi  # [n_points, K + 1, n]
        lanes = points[:, None, :] + offsets
    else:
        offsets = points[:, :, None] * sigma[None, :, None] * xi[:, 0]  # [n_points, n, K + 1]
        lanes = np.repeat(points[:, None, None, :], n, axis=1).repeat(xi.shape[0], axis=2)
        for j in range(n):
            lanes[:, j, :, j] += offsets[:, j, :]
    shape = lanes.shape[:-1]
    flat = lanes.reshape(-1, n)
    batched_scenario(base, names, flat)  # every jittered point validated (knot order, signs)
    per_chunk = _least_padding(flat.shape[0], chunk)
    deriv = None
    if not smoothing.tangents:
        from .batch import Variants, sweep

        run = sweep(base, Variants(names, flat), chunk=per_chunk, options=options, surrogates=surrogates,
                    progress=progress)
        value = np.stack([run.metrics[m] for m in metrics], axis=-1)
        result, n_steps = run.result, run.n_steps
    elif joint:
        value, deriv, result, n_steps = map_chunks(
            lambda ps: _batched(base, names, tuple(metrics), surrogates, options, ps),
            jnp.asarray, flat, per_chunk, progress=progress).outputs
        deriv = np.moveaxis(np.asarray(deriv, dtype=float).reshape(*shape, len(metrics), n), -2, 0)
    else:
        directions = np.broadcast_to(np.eye(n)[None, :, None, :], lanes.shape).reshape(-1, n)
        value, deriv, result, n_steps = map_chunks(
            lambda r: _directional_batch(base, names, tuple(metrics), surrogates, options, r),
            jnp.asarray, np.concatenate([flat, directions], axis=1), per_chunk, progress=progress).outputs
        deriv = np.moveaxis(np.asarray(deriv, dtype=float).reshape(*shape, len(metrics)), -1, 0)
    result = np.asarray(result).astype(int).reshape(shape)
    lane_ok = result == result_code("successful")
    value = np.moveaxis(np.where(lane_ok[..., None], np.asarray(value, dtype=float).reshape(*shape, -1), np.nan),
                        -1, 0)  # [n_metrics, *shape]
    if deriv is not None:
        deriv = np.where(lane_ok[..., None] if joint else lane_ok, deriv, np.nan)
    bad = ~lane_ok.reshape(n_points, -1)
    flat_result = result.reshape(n_points, -1)
    point_result = np.where(bad.any(axis=1), flat_result[np.arange(n_points), bad.argmax(axis=1)], flat_result[:, 0])
    point_ok = ~bad.any(axis=1)
    steps = np.asarray(n_steps).reshape(n_points, -1)[:, 0]
    out = {}
    for j, m in enumerate(metrics):
        v = value[j]
        d = None if deriv is None else deriv[j]
        if joint:
            est = estimate(smoothing, offsets[:, 1:], v[:, 1:], None if d is None else d[:, 1:])
            at_point, pointwise = v[:, 0], None if d is None else d[:, 0]
        else:
            est = estimate(smoothing, offsets[:, :, 1:], v[:, :, 1:], None if d is None else d[:, :, 1:])
            at_point, pointwise = v[:, 0, 0], None if d is None else d[:, :, 0]
        out[m] = Sensitivity(
            m, names, points, np.where(point_ok, at_point, np.nan), np.where(point_ok[:, None], est.gradient, np.nan),
            point_result, steps, "forward" if smoothing.tangents else "none", float(base.epsilon), smoothing, est,
            pointwise,
        )
    return out[metrics[0]] if single else out


def _least_padding(n_lanes: int, chunk: int) -> int:
    """The chunk size of at most `chunk` that pads `n_lanes` lanes the least."""
    return int(math.ceil(n_lanes / math.ceil(n_lanes / chunk)))


def gradient(
    scenario: Scenario,
    metric,
    parameters=None,
    *,
    mode: str | None = None,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    epsilon: float | None = GRADIENT_EPSILON,
    smoothing: Smoothing | None = DEFAULT_SMOOTHING,
    chunk: int = 256,
    progress: bool = False,
):
    """Value and gradient of surrogate `metric` (a name, or a sequence of names: then a
    dict {name: Sensitivity}) with respect to `parameters` (default:
    `default_parameters(scenario)`, with a smoothing those that are not 0: a relative
    jitter of 0 is none) at the scenario's own parameter values, with the
    backlash smoothing width `epsilon` (default `GRADIENT_EPSILON`; None: the scenario's).

    `smoothing` (default `DEFAULT_SMOOTHING`: a 1 % jitter of each parameter alone,
    K = 16 samples each, the zeroth-order estimator): the derivative of the
    expected metric under that jitter with its standard error
    (`jaxclunk.smoothing`), `chunk` lanes per batch; None: the pointwise derivative. The
    zeroth-order lanes are a sweep over every JAX device: a process sees one CPU device
    unless it sets `jax.config.update("jax_num_cpu_devices", n)` before JAX starts
    (`jaxclunk sensitivity` does; 8 parameters on the full crest: 10.9 s on two, 21.4 s on one)."""
    scenario = _at_epsilon(scenario, epsilon)
    if parameters is None:  # with a smoothing, a parameter that is 0 has no relative jitter: left out
        parameters = default_parameters(scenario, nonzero=smoothing is not None)
    surrogates = Surrogates() if surrogates is None else surrogates
    names, p0 = check_request(scenario, metric, parameters, surrogates)
    metrics, single = _metrics_arg(metric)
    options = _options(options, mode, smoothing)
    if smoothing is not None:
        _check_chunk(chunk)
        return _smoothed(scenario, names, metrics, single, p0[None], smoothing, surrogates, options, chunk, progress)
    computed = _computed_metrics(scenario, metrics, options.adjoint, surrogates)
    out = _single(scenario, names, computed, surrogates, options, jnp.asarray(p0))
    return _finish(metrics, computed, single, names, p0[None], *(np.asarray(a)[None] for a in out), options.adjoint,
                   float(scenario.epsilon))


def gradients(
    base: Scenario,
    metric,
    parameters,
    values,
    *,
    mode: str | None = None,
    chunk: int = 64,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    progress: bool = False,
    epsilon: float | None = GRADIENT_EPSILON,
    smoothing: Smoothing | None = DEFAULT_SMOOTHING,
):
    """Value and gradient at many points: `values` [n_points, n_params] of `parameters`,
    the other parameters as in `base` (`epsilon` and `smoothing` as in `gradient`);
    `chunk` points (pointwise) or lanes (smoothed) per compiled vmap batch. Every point
    is validated (e.g. knot order) before anything is solved."""
    base = _at_epsilon(base, epsilon)
    surrogates = Surrogates() if surrogates is None else surrogates
    names, _ = check_request(base, metric, parameters, surrogates)
    metrics, single = _metrics_arg(metric)
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(names) or values.shape[0] < 1:
        raise ValueError(f"sensitivity: values must have shape (n_points, {len(names)}), got {values.shape}")
    _check_chunk(chunk)
    batched_scenario(base, names, values)  # every point validated at once (knot order, signs)
    options = _options(options, mode, smoothing)
    if smoothing is not None:
        return _smoothed(base, names, metrics, single, values, smoothing, surrogates, options, chunk, progress)
    computed = _computed_metrics(base, metrics, options.adjoint, surrogates)
    out = map_chunks(
        lambda ps: _batched(base, names, computed, surrogates, options, ps),
        jnp.asarray,
        values,
        int(min(chunk, values.shape[0])),
        progress=progress,
    ).outputs
    return _finish(metrics, computed, single, names, values, *out, options.adjoint, float(base.epsilon))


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
    from .batch import Variants

    _one_metric(metric)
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
