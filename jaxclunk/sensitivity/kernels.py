"""The derivative kernels of the sensitivities: the metrics of one smoothed solve as a
function of parameter values p, m(p), and its Jacobian ∂m/∂p (`jax.jacfwd` in forward
mode, `jax.jacrev` in reverse mode) or one directional derivative ∂m/∂p · v (`jax.jvp`),
compiled for one point or vmapped over a batch of points."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..metrics.surrogates import SurrogateRates
from ..scenario.parameters import set_parameters
from ..solve.options import SolverOptions
from ..solve.smoothed import integrate

#: Default solver options of every gradient: Kvaerno5 (the solver the gradients are
#: verified with against finite differences), at tolerances 1000x tighter than
#: `SolverOptions()`. The gradient is the derivative of the discrete solve, and at the
#: value defaults it is not converged: halving the tolerances barely moves a metric but
#: can change its derivative, even its sign. At 1e-3x the gradients match central finite
#: differences to ~1e-3 (tests/test_gradients.py), for about twice the steps.
GRADIENT_OPTIONS = SolverOptions(solver="kvaerno5").scaled(1e-3)


#: Backlash smoothing width ε [m] every gradient is taken at unless told otherwise
#: (`epsilon=None` keeps the scenario's). The scenario default (1 nm,
#: `jaxclunk.scenario.crest.DEFAULT_EPSILON`) follows the exact law best, but its 5 ns
#: flank crossings fall inside the steps, and the derivative of the discrete solve
#: through them is off central differences by several per cent on the short crest. At
#: 10 nm the gradients match the differences to ~1e-3 (tests/test_gradients.py).
GRADIENT_EPSILON = 1e-8


def metric_function(scenario, names, metrics, surrogates, options):
    """p ↦ (m [n_metrics], (result code, steps)): the metrics of one smoothed solve at
    the values p (1-D, one per name) of the parameters `names`."""

    def f(p):
        sc = set_parameters(scenario, dict(zip(names, p)))
        extra = SurrogateRates(sc, surrogates)
        ys, result, n_steps, _ = integrate(sc, extra, options, None)
        out = extra.metrics(sc, ys[-1])
        return jnp.stack([out[m] for m in metrics]), (result, n_steps)

    return f


def jacobian(scenario, names, metrics, surrogates, options, p):
    """(m [n_metrics], ∂m/∂p [n_metrics, n_params], result code, steps) at parameter
    values p (1-D, one per name): jacfwd in forward mode, jacrev in reverse mode."""
    f = metric_function(scenario, names, metrics, surrogates, options)

    def with_value(p):
        value, aux = f(p)
        return value, (value, *aux)

    jac = jax.jacrev if options.adjoint == "reverse" else jax.jacfwd
    grad, (value, result, n_steps) = jac(with_value, has_aux=True)(p)
    return value, grad, result, n_steps


def directional(scenario, names, metrics, surrogates, options, p, direction):
    """(m [n_metrics], ∂m/∂p · direction [n_metrics], result code, steps) at p: one
    forward-mode tangent, a lane of a separate-design smoothed sensitivity."""
    f = metric_function(scenario, names, metrics, surrogates, options)
    value, tangent, (result, n_steps) = jax.jvp(f, (p,), (direction,), has_aux=True)
    return value, tangent, result, n_steps


@eqx.filter_jit
def directional_batch(scenario, names, metrics, surrogates, options, rows):
    n = len(names)
    return jax.vmap(lambda r: directional(scenario, names, metrics, surrogates, options, r[:n], r[n:]))(rows)


@eqx.filter_jit
def jacobian_at(scenario, names, metrics, surrogates, options, p):
    return jacobian(scenario, names, metrics, surrogates, options, p)


@eqx.filter_jit
def jacobian_batch(scenario, names, metrics, surrogates, options, ps):
    return jax.vmap(lambda p: jacobian(scenario, names, metrics, surrogates, options, p))(ps)
