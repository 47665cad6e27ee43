"""The smoothed, differentiable solve: one `diffrax.diffeqsolve` per scenario.

State: the twist-coordinate state of `jaxclunk.solve.dynamics`, followed by the states
of an accumulator (`jaxclunk.solve.accumulators`). Output either at requested times `ts`
or only the final state (metrics only, no dense storage): the form batches and gradients
use. The solve runs with `throw=False`; its result code is part of the output, so a
failed member of a batch is reported, not turned into an exception.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from ..model import contact
from ..model.presets import MESHES
from ..scenario.scenario import Scenario
from .dynamics import (
    N_EXTRA,
    absolute,
    at_lash,
    brake_torque,
    engine_torque,
    lash_parameters,
    quasi_static_state,
    road_torque,
    split_state,
    vector_field,
    vector_field_jacobian,
    without_references,
)
from .lanewise import dot, matvec
from .options import SolverOptions
from .stage_matrix import SecondOrderStageMatrix


def smoothed_lash_force(scenario: Scenario):
    """`lash_force(x, ẋ)` of the smoothed law at the scenario's ε, over all lash elements
    at once (see `jaxclunk.solve.dynamics`)."""
    k, c, lash = lash_parameters(scenario.model)

    def force(x, xd):
        return contact.smoothed_lash_force(x, xd, k, c, lash, scenario.epsilon)

    return force


def mesh_names(scenario: Scenario) -> tuple[str, ...]:
    """Short names of the lash elements (`transmission`, `final_drive` for the preset)."""
    reverse = {v: k for k, v in MESHES.items()}
    m = scenario.model
    return tuple(reverse.get(m.elements[i].name, m.elements[i].name) for i in m.lash_elements)


def lash_properties(scenario: Scenario):
    """(lash δ, effective mass m_eff) arrays over the lash elements."""
    m = scenario.model
    J = m.inertia_vector()
    meff = [m.elements[i].effective_mass(J[m.node_index[i][0]], J[m.node_index[i][1]]) for i in m.lash_elements]
    return lash_parameters(m)[2], jnp.stack(meff)


def wheel_jerk(scenario: Scenario, t, y, dy, acc, lash_force):
    """Vehicle fore-aft jerk [m/s³], the time derivative of the wheel's torque balance
    along the motion, written out (no nested differentiation of the whole field):

        j = r_w (τ̇_w − Σ_e B_ew Ḟ_e) / J_w,

    summed over the elements e at the wheel node, with Ḟ_e = k_e ẋ_e + c_e ẍ_e
    (ẍ = B θ̈) for a linear element and the directional derivative of the contact law
    for a lash element; τ̇_w from the torques on the wheel node: the road torque along
    ṡ, and engine or brake torque should the wheel node carry them."""
    m = scenario.model
    w = m.dof_index(scenario.wheel_node)
    n = m.n_dofs
    q, qd, pos, wbar = split_state(m, y)
    s_dot, wbar_dot = dy[2 * n], dy[2 * n + 1]
    B = m.deformation_matrix()
    q0, qd0 = without_references(m, q), without_references(m, qd)
    k, c = m.stiffness_vector(), m.damping_vector()
    lash = {i: j for j, i in enumerate(m.lash_elements)}
    at_wheel = [e for e, nodes in enumerate(m.node_index) if w in nodes]
    lash_rates = None
    if any(e in lash for e in at_wheel):  # Ḟ of every lash element, one jvp of the law
        B_l = at_lash(m, B)
        x_l, xd_l, xdd_l = matvec(B_l, q0), matvec(B_l, qd0), matvec(B_l, acc)
        _, lash_rates = jax.jvp(lash_force, (x_l, xd_l), (xd_l, xdd_l))
    force_rate = 0.0
    for e in at_wheel:
        if e in lash:
            f_dot = lash_rates[lash[e]]
        else:
            f_dot = k[e] * dot(B[e], qd0) + c[e] * dot(B[e], acc)
        force_rate = force_rate + B[e, w] * f_dot
    _, tau_rate = jax.jvp(lambda p: road_torque(scenario, p), (pos,), (s_dot,))
    if w == m.dof_index(scenario.engine_node):
        theta, omega = absolute(m, q, qd)
        _, engine_rate = jax.jvp(
            lambda t_, a, v, wb: engine_torque(scenario, t_, a, v, wb),
            (t, theta[w], omega[w], wbar), (jnp.ones_like(t), omega[w], acc[w], wbar_dot),
        )
        tau_rate = tau_rate + engine_rate
    if scenario.wheel_node in scenario.brake_nodes:
        _, brake_rate = jax.jvp(lambda t_: brake_torque(scenario, t_), (t,), (jnp.ones_like(t),))
        tau_rate = tau_rate + brake_rate
    return scenario.rolling_radius * (tau_rate - force_rate) / m.inertia_vector()[w]


def augmented_field(scenario: Scenario, extra, t, y):
    """d/dt of [base state, accumulators] for the smoothed law: `vector_field` on the base
    state and `extra.rates` (e.g. `SurrogateRates`, given the whole state) on what
    follows it. The field `integrate` integrates, and the one the benchmarks' baselines
    integrate."""
    n_base = 2 * scenario.model.n_dofs + 2
    dy, aux = vector_field(scenario, t, y[:n_base], smoothed_lash_force(scenario))
    return jnp.concatenate([dy, extra.rates(scenario, t, y, dy, aux)])


#: `augmented_field` as its own jitted function: a solver evaluates the field at every stage,
#: and diffrax traces a step more than once; the jitted function is traced once per
#: program (one call site, inlined by XLA) instead of at every evaluation, which would
#: take most of the time to lower a solve (the arithmetic is the same).
_augmented_field_traced_once = eqx.filter_jit(augmented_field)


def stage_matrix(scenario: Scenario, extra) -> SecondOrderStageMatrix:
    """The Jacobian structure of the augmented state for a Rosenbrock solver: [q, q̇]
    of the DOFs, (s, ω̄), then the accumulators of `extra`, which never feed the
    dynamics (their rows are taken with J = 0; where one accumulator's rate reads another,
    as the first re-engagement's weights do, the error control sees that coupling
    integrated explicitly); the dynamics rows from `vector_field_jacobian`."""
    return SecondOrderStageMatrix(scenario.model.n_dofs, N_EXTRA, int(extra.atol.shape[0]),
                                  jacobian=_dynamics_jacobian)


def _dynamics_jacobian(t, y_d, scenario):
    return vector_field_jacobian(scenario, t, y_d, smoothed_lash_force(scenario))


def smoothed_problem(scenario: Scenario, extra, options: SolverOptions):
    """(term, solver, step-size controller, y0) of the smoothed solve of the base state
    plus the accumulators `extra` (an object with `atol` and `rates(scenario, t, y, dy,
    aux)`, started at zero and under error control); the term's args are the scenario.
    What `integrate` integrates, and what `jaxclunk.solve.crossings` re-takes steps of."""
    m = scenario.model
    y0, _ = quasi_static_state(scenario, smoothed_lash_force(scenario))
    y0 = jnp.concatenate([y0, jnp.zeros_like(extra.atol)])

    def field(t, y, sc):
        return _augmented_field_traced_once(sc, extra, t, y)

    solver = options.make_solver(stage_matrix(scenario, extra))
    controller = options.controller(options.atol_vector(m.n_dofs, extra.atol))
    return diffrax.ODETerm(field), solver, controller, y0


def smoothed_diffeqsolve(scenario: Scenario, extra, options: SolverOptions, saveat: diffrax.SaveAt):
    """`diffrax.diffeqsolve` of `smoothed_problem` over [t0, t1] with `saveat` (inside a jit)."""
    term, solver, controller, y0 = smoothed_problem(scenario, extra, options)
    return diffrax.diffeqsolve(
        term,
        solver,
        t0=scenario.t0,
        t1=scenario.t1,
        dt0=None,  # the controller's first step: options.dt0
        y0=y0,
        args=scenario,
        saveat=saveat,
        stepsize_controller=controller,
        max_steps=options.max_steps,
        adjoint=options.make_adjoint(),
        throw=False,
    )


@eqx.filter_jit
def integrate(scenario: Scenario, extra, options: SolverOptions, ts):
    """One smoothed solve of the base state plus the accumulators `extra` (see
    `smoothed_problem`); saved at `ts` (if given) and at t1."""
    saveat = diffrax.SaveAt(t1=True) if ts is None else diffrax.SaveAt(ts=ts, t1=True)
    sol = smoothed_diffeqsolve(scenario, extra, options, saveat)
    return sol.ys, SolverOptions.code_of(sol.result), sol.stats["num_steps"], sol.stats["num_rejected_steps"]
