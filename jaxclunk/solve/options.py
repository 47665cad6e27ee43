"""Solver options and result codes, shared by every simulation path.

Default: Rodas5P (`jaxclunk.solve.rosenbrock`), an L-stable, stiffly accurate Rosenbrock method:
no Newton iterations, one Jacobian and one small factorisation per step, so the lanes of
a batch do equal work. At the default tolerances it is closer to a tight Kvaerno5
reference than Kvaerno5 at the same tolerances is
(docs/methods/solver.md#the-default-solver-rodas5p; the benchmark records are in
docs/devdocs/benchmarks.md). Kvaerno5 (an
L-stable ESDIRK method) stays selectable and is what the event-driven reference
(`jaxclunk.solve.reference.REFERENCE_OPTIONS`) and the gradients
(`jaxclunk.sensitivity.derivatives.GRADIENT_OPTIONS`) use, the paths verified with it. BDF-type
methods above order 2 are stability-limited by the lightly damped 1.4–2.5 kHz mesh modes
of this model; L-stable implicit Runge–Kutta and Rosenbrock methods are not. Error control is per component: twist angles
(`atol_angle`), speeds (`atol_speed`), vehicle position and turbine mean speed, plus
the surrogate accumulators, each on its own absolute scale.
"""

from __future__ import annotations

import dataclasses

import diffrax
import equinox as eqx
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from jaxtyping import Array

from .._jax.validation import as_float_array, check_positive, is_concrete
from .lanewise import rms_norm
from .rosenbrock import AbstractRosenbrock, Rodas4, Rodas5P

SOLVERS = {
    "kvaerno3": diffrax.Kvaerno3,
    "kvaerno4": diffrax.Kvaerno4,
    "kvaerno5": diffrax.Kvaerno5,
    "rodas5p": Rodas5P,  # jaxclunk.solve.rosenbrock: no Newton iterations, fixed work per step
    "rodas4": Rodas4,
    "kencarp3": diffrax.KenCarp3,  # used as a plain implicit method (ODETerm)
    "implicit_euler": diffrax.ImplicitEuler,
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
}


ADJOINTS = ("reverse", "forward")


ROSENBROCK = {name for name, cls in SOLVERS.items() if issubclass(cls, AbstractRosenbrock)}


#: jaxclunk's integer code of each diffrax result: the codes of `Simulation.result`, sweeps,
#: their NetCDF files and the CLI. They are the positions diffrax 0.7 gives its RESULTS items,
#: fixed here, so that a code keeps its meaning whatever another diffrax numbers its items.
RESULT_CODES = {
    "successful": 0,
    "max_steps_reached": 1,
    "singular": 2,
    "breakdown": 3,
    "stagnation": 4,
    "conlim": 5,
    "nonfinite_input": 6,
    "nonlinear_max_steps_reached": 7,
    "nonlinear_divergence": 8,
    "nonfinite": 9,
    "dt_min_reached": 10,
    "event_occurred": 11,
    "max_steps_rejected": 12,
    "internal_error": 13,
}


#: The code of a diffrax result that `RESULT_CODES` does not name (none in the supported diffrax).
UNKNOWN_RESULT = -2


RESULT_NAMES = tuple(RESULT_CODES)


def result_code(name: str) -> int:
    """jaxclunk's integer code of the diffrax result named `name` (see `RESULT_CODES`)."""
    if name not in RESULT_CODES:
        raise ValueError(f"result_code: name must be one of {list(RESULT_CODES)}, got {name!r}")
    return RESULT_CODES[name]


def code_of(result) -> Array:
    """jaxclunk's integer code (int32, see `RESULT_CODES`) of a diffrax result (an item of
    `diffrax.RESULTS`, e.g. `sol.result`), by comparing it with each named item, diffrax's
    public way to read one: works on concrete results and under `jit` and `vmap`."""
    if not isinstance(result, diffrax.RESULTS):
        raise ValueError(f"code_of: result must be an item of diffrax.RESULTS, got {type(result).__name__}")
    code = jnp.asarray(UNKNOWN_RESULT, dtype=jnp.int32)
    for name, value in RESULT_CODES.items():
        item = getattr(diffrax.RESULTS, name, None)  # an older diffrax may lack an item
        if item is not None:
            code = jnp.where(result == item, jnp.int32(value), code)
    return code


def result_name(code) -> str:
    """Human-readable name of a jaxclunk result code (an int, see `RESULT_CODES`)."""
    code = int(code)
    for name, value in RESULT_CODES.items():
        if value == code:
            return name
    return "unknown" if code == UNKNOWN_RESULT else f"code_{code}"


class FirstStepPIDController(diffrax.PIDController):
    """diffrax's PID controller with the first step `first_step` [s] as its own field,
    which rejects a non-finite candidate and stops a lane whose step has vanished.

    `diffeqsolve(..., dt0=None)` then starts with that step, exactly as with
    `dt0=first_step`, but without diffrax's check (t1 − t0)·dt0 ≥ 0, which on traced
    times is a host callback: JAX keeps a program with a host callback out of its
    persistent compilation cache. (t1 > t0 and dt0 > 0 are validated before tracing.)

    Failed steps (see `adapt_step_size`): a candidate y₁ with an inf or NaN component is
    rejected with the smallest factor, and a lane whose next step no longer advances t
    (t + h == t in floating point) ends with `dt_min_reached` instead of running on to
    `max_steps` and holding up its batch."""

    first_step: float | None = None

    def init(self, terms, t0, t1, y0, dt0, args, func, error_order):
        if dt0 is None and self.first_step is not None:
            dt0 = jnp.asarray(self.first_step, dtype=jnp.result_type(t0, float))
        return super().init(terms, t0, t1, y0, dt0, args, func, error_order)

    def adapt_step_size(self, t0, t1, y0, y1_candidate, args, y_error, error_order, controller_state):
        """diffrax's PID update, with a non-finite candidate taken as y₁ = y₀ and an
        infinite error. (diffrax maps a NaN error to inf but scales it by max(|y₀|, |y₁|):
        an inf in y₁ gives inf/inf = NaN, a NaN step size, and every later step of that lane
        is rejected until `max_steps`, holding up its batch.)"""
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in jtu.tree_leaves(y1_candidate)]))
        y1_candidate = jtu.tree_map(lambda a, b: jnp.where(finite, b, a), y0, y1_candidate)
        y_error = jtu.tree_map(lambda e: jnp.where(finite, e, jnp.inf), y_error)
        keep, next_t0, next_t1, made_jump, state, result = super().adapt_step_size(
            t0, t1, y0, y1_candidate, args, y_error, error_order, controller_state)
        vanished = ~(next_t1 > next_t0)  # also catches a NaN step
        result = diffrax.RESULTS.where(vanished, diffrax.RESULTS.dt_min_reached, result)
        return keep, next_t0, next_t1, made_jump, state, result


class SolverOptions(eqx.Module):
    """`solver` name (see `SOLVERS`), `rtol`, absolute tolerances `atol_angle` [rad],
    `atol_speed` [rad/s], `atol_position` [m]; `dt0` first step [s]; `max_steps`;
    `pcoeff`, `icoeff` of the PID step-size controller; `dtmax` [s] or None; `adjoint`
    ("reverse" or "forward", see `make_adjoint`) and reverse-mode `checkpoints`.

    PID coefficients 0.3/0.4 instead of diffrax's integral-only default: on the crest the
    I-controller rejects about half of its steps, the PID takes far fewer steps with few
    rejections, and its metrics change less when the tolerances are halved.

    The tolerances are traced array leaves (every other option is static): programs
    compiled for one set of tolerances run any other. (So options are not hashable.)"""

    solver: str = eqx.field(static=True, default="rodas5p")
    rtol: Array = eqx.field(converter=as_float_array, default=1e-6)
    atol_angle: Array = eqx.field(converter=as_float_array, default=1e-9)
    atol_speed: Array = eqx.field(converter=as_float_array, default=1e-6)
    atol_position: Array = eqx.field(converter=as_float_array, default=1e-6)
    dt0: float = eqx.field(static=True, default=1e-5)
    max_steps: int = eqx.field(static=True, default=400_000)
    pcoeff: float = eqx.field(static=True, default=0.3)
    icoeff: float = eqx.field(static=True, default=0.4)
    dtmax: float | None = eqx.field(static=True, default=None)
    adjoint: str = eqx.field(static=True, default="reverse")
    checkpoints: int | None = eqx.field(static=True, default=None)

    #: `code_of` (module function), for the solves that have their options at hand.
    code_of = staticmethod(code_of)

    def __check_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"solver: unknown solver {self.solver!r}; choose from {sorted(SOLVERS)}")
        for name in ("rtol", "atol_angle", "atol_speed", "atol_position", "dt0"):
            check_positive(f"solver: {name}", getattr(self, name))
            if is_concrete(getattr(self, name)) and np.ndim(getattr(self, name)) != 0:
                raise ValueError(f"solver: {name} must be a scalar, got shape {np.shape(getattr(self, name))}")
        if not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ValueError(f"solver: max_steps must be a positive integer, got {self.max_steps!r}")
        if self.dtmax is not None:
            check_positive("solver: dtmax", self.dtmax)
        if self.adjoint not in ADJOINTS:
            raise ValueError(f"solver: adjoint must be one of {ADJOINTS}, got {self.adjoint!r}")
        if self.checkpoints is not None and (not isinstance(self.checkpoints, int) or self.checkpoints < 1):
            raise ValueError(f"solver: checkpoints must be a positive integer or None, got {self.checkpoints!r}")

    def make_solver(self, stage_matrix=None):
        """The diffrax solver. `stage_matrix` (see `jaxclunk.solve.stage_matrix`) tells a
        Rosenbrock solver the structure of the Jacobian; the other solvers ignore it."""
        cls = SOLVERS[self.solver]
        if self.solver in ROSENBROCK and stage_matrix is not None:
            return cls(stage_matrix=stage_matrix)
        return cls()

    def make_adjoint(self):
        """diffrax adjoint: "reverse" is discretise-then-optimise backpropagation with
        recursive checkpointing (`checkpoints` states kept; None: diffrax's log(max_steps),
        O(n log n) recomputation); "forward" enables `jax.jvp`/`jax.jacfwd` through the
        solve (diffrax.ForwardMode)."""
        if self.adjoint == "forward":
            return diffrax.ForwardMode()
        return diffrax.RecursiveCheckpointAdjoint(checkpoints=self.checkpoints)

    def controller(self, atol_vector):
        """The PID step-size controller, starting with the step `dt0` (pass dt0=None to
        `diffeqsolve`: see `FirstStepPIDController`)."""
        return FirstStepPIDController(
            rtol=self.rtol,
            atol=atol_vector,
            pcoeff=self.pcoeff,
            icoeff=self.icoeff,
            dtmax=self.dtmax,
            first_step=self.dt0,
            norm=rms_norm,
        )

    def atol_vector(self, n_dofs: int, extra=None):
        """Per-component absolute tolerances for [q, q̇, s, ω̄, extra...]."""
        parts = [
            jnp.full(n_dofs, self.atol_angle),
            jnp.full(n_dofs, self.atol_speed),
            jnp.array([self.atol_position, self.atol_speed]),
        ]
        if extra is not None:
            parts.append(extra)
        return jnp.concatenate(parts)

    def scaled(self, factor: float) -> "SolverOptions":
        """The same options with every tolerance multiplied by `factor` (convergence checks)."""
        return dataclasses.replace(
            self,
            rtol=self.rtol * factor,
            atol_angle=self.atol_angle * factor,
            atol_speed=self.atol_speed * factor,
            atol_position=self.atol_position * factor,
        )
