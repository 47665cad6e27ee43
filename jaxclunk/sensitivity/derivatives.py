"""Gradients of the clunk-metric surrogates with respect to scenario parameters.

For parameters p (named as in `jaxclunk.scenario.parameters.parameter_names`) and a surrogate
metric m (a name of `metric_names`, e.g. `transmission.impact_energy`),

    m(p) = finalise(∫₀ᵀ rates(t, y(t; p); p) dt)[metric],

the smoothed solve of `jaxclunk.solve.smoothed` with the accumulators as extra states. The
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
solves. Its cost grows with the number of parameters, reverse mode's does not, so
reverse mode pays off only for many parameters, and it compiles for longer and needs
more memory for its checkpoints (the measurements are in docs/devdocs/benchmarks.md).

Elasticities e_i = ∂ ln m / ∂ ln p_i = (p_i / m) ∂m/∂p_i make parameters of different
units comparable: a 1 % change of p_i changes m by about e_i %.

Both modes run under `jax.vmap` (`gradients`: many parameter points in one compiled
batch), and every solve keeps its diffrax result code: a failed member is reported, its
value and gradient set to NaN and flagged, never passed off as a number.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..metrics.surrogates import Surrogates
from ..scenario.parameters import set_parameters
from ..scenario.tolerances import tolerance_bands
from ..scenario.scenario import Scenario
from ..solve.options import SolverOptions
from ..sweeps.chunks import map_chunks
from ..sweeps.lanes import batched_scenario
from .kernels import GRADIENT_EPSILON, GRADIENT_OPTIONS, jacobian_at, jacobian_batch
from .result import to_sensitivities
from .smoothed_lanes import DEFAULT_SMOOTHING, SMOOTHED_OPTIONS, smoothed_sensitivity
from .smoothing import Smoothing
from .vocabulary import (
    MODES,
    check_chunk,
    check_request,
    computed_metrics,
    default_parameters,
    metrics_arg,
)


def _options(options: SolverOptions | None, mode: str | None, smoothing=None) -> SolverOptions:
    """The options of a gradient solve: `mode` if given, else the adjoint of `options`
    if given, else forward mode; tolerances `GRADIENT_OPTIONS` (pointwise) or
    `SMOOTHED_OPTIONS` (with a smoothing) unless `options` are given."""
    if mode is not None and mode not in MODES:
        raise ValueError(f"sensitivity: mode must be one of {MODES}, got {mode!r}")
    if smoothing is not None and not isinstance(smoothing, Smoothing):
        raise ValueError(f"sensitivity: smoothing must be a jaxclunk.sensitivity.smoothing.Smoothing or None, got {smoothing!r}")
    if options is None:
        default = GRADIENT_OPTIONS if smoothing is None else SMOOTHED_OPTIONS
        return dataclasses.replace(default, adjoint=mode or "forward")
    return options if mode is None else dataclasses.replace(options, adjoint=mode)


def default_request(scenario: Scenario, smoothing: Smoothing | None) -> tuple[str, ...]:
    """The parameters a sensitivity is taken by unless told: at the tolerance bands every
    parameter with a band of non-zero width (`jaxclunk.scenario.tolerances.tolerance_bands`)
    and those `smoothing.bands` adds; at a relative scale every scalar parameter that is not
    0 (a relative jitter of 0 is none); pointwise every scalar parameter."""
    if smoothing is None:
        return default_parameters(scenario)
    if not smoothing.at_bands:
        return default_parameters(scenario, nonzero=True)
    names = list(tolerance_bands(scenario))
    extra = [n for n in (smoothing.bands or {}) if n not in names]
    return tuple(names + extra)


def at_epsilon(scenario: Scenario, epsilon) -> Scenario:
    """`scenario` with the smoothing width `epsilon` [m] (None: unchanged)."""
    if epsilon is None:
        return scenario
    if not (isinstance(epsilon, (int, float, np.floating)) and np.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"sensitivity: epsilon must be a positive finite width [m] or None, got {epsilon!r}")
    return set_parameters(scenario, {"epsilon": float(epsilon)})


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
    dict {name: Sensitivity}) with respect to `parameters` (default: `default_request`)
    at the scenario's own parameter values, with the backlash smoothing width `epsilon`
    (default `GRADIENT_EPSILON`; None: the scenario's).

    `smoothing` (default `DEFAULT_SMOOTHING`: every parameter jittered together over its
    tolerance band, uniform, K = max(64, 64 n) shared samples, the zeroth-order
    estimator): the derivative of the expected metric under that jitter with its standard
    error, and the effect of each parameter across its band (`Sensitivity.effect`, by
    which `Sensitivity.ranked` orders them; `jaxclunk.sensitivity.smoothing`), `chunk`
    lanes per batch; None: the pointwise derivative. The
    zeroth-order lanes are a sweep over every JAX device: a process sees one CPU device
    unless it sets `jax.config.update("jax_num_cpu_devices", n)` before JAX starts
    (`jaxclunk sensitivity` does; n devices take about 1/n of the time of one)."""
    scenario = at_epsilon(scenario, epsilon)
    if parameters is None:
        parameters = default_request(scenario, smoothing)
    surrogates = Surrogates() if surrogates is None else surrogates
    names, p0 = check_request(scenario, metric, parameters, surrogates)
    metrics, single = metrics_arg(metric)
    options = _options(options, mode, smoothing)
    if smoothing is not None:
        check_chunk(chunk)
        return smoothed_sensitivity(scenario, names, metrics, single, p0[None], smoothing, surrogates, options, chunk, progress)
    computed = computed_metrics(scenario, metrics, options.adjoint, surrogates)
    out = jacobian_at(scenario, names, computed, surrogates, options, jnp.asarray(p0))
    return to_sensitivities(metrics, computed, single, names, p0[None], *(np.asarray(a)[None] for a in out), options.adjoint,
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
    base = at_epsilon(base, epsilon)
    surrogates = Surrogates() if surrogates is None else surrogates
    names, _ = check_request(base, metric, parameters, surrogates)
    metrics, single = metrics_arg(metric)
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(names) or values.shape[0] < 1:
        raise ValueError(f"sensitivity: values must have shape (n_points, {len(names)}), got {values.shape}")
    check_chunk(chunk)
    batched_scenario(base, names, values)  # every point validated at once (knot order, signs)
    options = _options(options, mode, smoothing)
    if smoothing is not None:
        return smoothed_sensitivity(base, names, metrics, single, values, smoothing, surrogates, options, chunk, progress)
    computed = computed_metrics(base, metrics, options.adjoint, surrogates)
    out = map_chunks(
        lambda ps: jacobian_batch(base, names, computed, surrogates, options, ps),
        jnp.asarray,
        values,
        int(min(chunk, values.shape[0])),
        progress=progress,
    ).outputs
    return to_sensitivities(metrics, computed, single, names, values, *out, options.adjoint, float(base.epsilon))
