"""Equations of motion of a scenario, shared by the smoothed and the exact model.

Only the force of the lash elements differs between the two (`lash_force` argument);
everything else (element forces, excitations, coordinates, initial state) is here once.
`lash_force(x, ẋ)` takes the deformations and rates of all lash elements at once (arrays
in `model.lash_elements` order, m and m/s) and returns their forces [N]: one vectorised
evaluation of the contact law per field call, not one per element (on the CPU every
separate transcendental is a kernel of its own; see `jaxclunk._jax.runtime`).

Coordinates. Absolute angles grow to ~1000 rad while the metrics hinge on µm mesh
deflections, so the state is written in twist coordinates: with ρ the rigid-body mode
(ρ_ref = 1) and ρ̃ = ρ except ρ̃_ref = 0,

    q_ref = θ_ref,     q_j = θ_j − ρ_j θ_ref  (j ≠ ref),      θ = q + ρ̃ q_ref.

Since B ρ = 0, element deformations are x = B q⁰ and ẋ = B q̇⁰, with q⁰ = q with its ref
entry zeroed: no large numbers enter the deformations, and an error tolerance on q is a
tolerance on twist. State vector y = [q (n), q̇ (n), s (vehicle position, m),
ω̄ (turbine mean speed, rad/s)].

Equations: J θ̈ = −Bᵀ F(x, ẋ) + τ_ext(t, θ, θ̇, s, ω̄), q̈ = θ̈ − ρ̃ θ̈_ref,
ṡ = r_w θ̇_ref cos φ(s), dω̄/dt = (θ̇_e − ω̄)/τ.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from ..scenario.excitations import GRAVITY
from ..scenario.scenario import Scenario
from .lanewise import matmul, matvec, solve, vecmat

N_EXTRA = 2  # vehicle position, turbine mean speed


def rigid_twist_basis(model):
    """(ρ, ρ̃): the rigid-body mode and the same with its reference entry zeroed."""
    rho = model.rigid_body_mode()
    if rho is None:
        raise ValueError("scenario: the model is grounded (no rigid-body mode); a vehicle model is free")
    return rho, rho.at[model.reference].set(0.0)


def split_state(model, y):
    n = model.n_dofs
    return y[:n], y[n : 2 * n], y[2 * n], y[2 * n + 1]


def absolute(model, q, qd):
    """Absolute angles θ and speeds θ̇ from twist coordinates."""
    _, rho_t = rigid_twist_basis(model)
    r = model.reference
    return q + rho_t * q[r], qd + rho_t * qd[r]


def deformations(model, q, qd):
    """Element deformations x = B q⁰ and rates ẋ = B q̇⁰ (B ρ = 0 removes q_ref, q̇_ref)."""
    B = model.deformation_matrix()
    r = model.reference
    return matvec(B, q.at[r].set(0.0)), matvec(B, qd.at[r].set(0.0))


def linear_forces(model, x, xd):
    """F = k x + c ẋ for every element (lash elements are overwritten by the caller)."""
    return model.stiffness_vector() * x + model.damping_vector() * xd


def lash_parameters(model):
    """(stiffness k [N/m], damping c [N s/m], total clearance δ [m]) of the lash
    elements, arrays in `model.lash_elements` order."""
    elements = [model.elements[i] for i in model.lash_elements]
    if not elements:
        return (jnp.zeros(0),) * 3
    return tuple(jnp.stack([jnp.asarray(getattr(e, f), dtype=float) for e in elements])
                 for f in ("stiffness", "damping", "lash"))


def at_lash(model, v):
    """The entries of a per-element array `v` (leading axis) at the lash elements."""
    return v[jnp.array(model.lash_elements)]


def with_lash(model, v, values):
    """`v` with its lash-element entries replaced by `values`."""
    return v.at[jnp.array(model.lash_elements)].set(values)


def element_forces(model, x, xd, lash_force: Callable):
    """Element forces: k x + c ẋ, with the lash elements' entries `lash_force(x, ẋ)`."""
    F = linear_forces(model, x, xd)
    if not model.lash_elements:
        return F
    return with_lash(model, F, lash_force(at_lash(model, x), at_lash(model, xd)))


def force_partials(model, x, xd, lash_force: Callable):
    """(∂F/∂x, ∂F/∂ẋ) of every element's force at (x, ẋ): (k, c) for a linear element,
    the contact law's partials for a lash element. The law acts element by element, so its
    Jacobian is diagonal: one forward-mode tangent per partial."""
    F_x, F_xd = model.stiffness_vector(), model.damping_vector()
    if not model.lash_elements:
        return F_x, F_xd
    x_l, xd_l = at_lash(model, x), at_lash(model, xd)
    ones, zeros = jnp.ones_like(x_l), jnp.zeros_like(x_l)
    fx = jax.jvp(lash_force, (x_l, xd_l), (ones, zeros))[1]
    fxd = jax.jvp(lash_force, (x_l, xd_l), (zeros, ones))[1]
    return with_lash(model, F_x, fx), with_lash(model, F_xd, fxd)


def engine_torques(scenario: Scenario, t, angle, speed, mean_speed, *, harmonics=True):
    """The three torques on the engine node [N m]: the map's mean torque at the throttle
    and speed θ̇_e, the firing harmonics in θ_e (None, not computed, if `harmonics` is
    False), and the turbine's dynamic drag."""
    mean = scenario.engine(scenario.throttle(t), speed)
    harmonic = scenario.harmonics(mean, angle) if harmonics else None
    return mean, harmonic, scenario.turbine_drag.torque(speed, mean_speed)


def engine_torque(scenario: Scenario, t, angle, speed, mean_speed, *, harmonics=True):
    """Torque on the engine node [N m]: the sum of `engine_torques` (without the firing
    harmonics if `harmonics` is False)."""
    mean, harmonic, drag = engine_torques(scenario, t, angle, speed, mean_speed, harmonics=harmonics)
    torque = mean if harmonic is None else mean + harmonic
    return torque + drag


def brake_torque(scenario: Scenario, t):
    """Torque on each brake node [N m]: −T_brake(t) shared equally."""
    return -scenario.brake(t) / len(scenario.brake_nodes)


def gradient_torque(scenario: Scenario, position):
    """Torque of the road gradient on the wheel node [N m]: −m g sin φ(s) r_w."""
    sin_phi, _ = scenario.hill.sin_cos(position)
    return -scenario.vehicle_mass * GRAVITY * sin_phi * scenario.rolling_radius


def road_torque(scenario: Scenario, position):
    """Torque on the wheel node [N m]: the gradient's and the road load's."""
    return gradient_torque(scenario, position) - scenario.road_load


def vehicle_speed(scenario: Scenario, wheel_speed, position):
    """ṡ = r_w θ̇_wheel cos φ(s) [m/s], the rate of the vehicle position along the road."""
    return scenario.rolling_radius * wheel_speed * scenario.hill.sin_cos(position)[1]


def external_torques(scenario: Scenario, t, theta, omega, position, mean_speed, *, harmonics=True):
    """τ_ext [N m] on every DOF (engine, brake and road torques on their nodes), plus
    (ṡ, dω̄/dt) with ṡ = r_w θ̇_wheel cos φ(s)."""
    m = scenario.model
    e = m.dof_index(scenario.engine_node)
    w = m.dof_index(scenario.wheel_node)
    tau = jnp.zeros(m.n_dofs)
    speed = omega[e]
    tau = tau.at[e].add(engine_torque(scenario, t, theta[e], speed, mean_speed, harmonics=harmonics))
    brake = brake_torque(scenario, t)
    for node in scenario.brake_nodes:
        tau = tau.at[m.dof_index(node)].add(brake)
    tau = tau.at[w].add(road_torque(scenario, position))
    s_dot = vehicle_speed(scenario, omega[w], position)
    wbar_dot = scenario.turbine_drag.mean_speed_rate(speed, mean_speed)
    return tau, s_dot, wbar_dot


def vector_field(scenario: Scenario, t, y, lash_force: Callable):
    """dy/dt and the element forces F, for the state layout of the module docstring."""
    m = scenario.model
    q, qd, pos, wbar = split_state(m, y)
    theta, omega = absolute(m, q, qd)
    x, xd = deformations(m, q, qd)
    F = element_forces(m, x, xd, lash_force)
    B = m.deformation_matrix()
    tau_ext, s_dot, wbar_dot = external_torques(scenario, t, theta, omega, pos, wbar)
    acc = (tau_ext - vecmat(F, B)) / m.inertia_vector()
    _, rho_t = rigid_twist_basis(m)
    qdd = acc - rho_t * acc[m.reference]
    dy = jnp.concatenate([qd, qdd, jnp.stack([s_dot, wbar_dot])])
    return dy, (x, xd, F, acc)


def rigid_speeds(scenario: Scenario):
    """θ̇ of every DOF at the rigid-body speed of v₀ (θ̇_wheel = v₀/r_w)."""
    rho, _ = rigid_twist_basis(scenario.model)
    return rho * (scenario.initial_speed / scenario.rolling_radius)


def quasi_static_state(scenario: Scenario, lash_force: Callable | None = None, newton_steps: int = 12):
    """Initial state of the model, §6 (docs/model.md#s6-hill-crest): rigid-body speeds,
    quasi-static twist, ω̄ = θ̇_e.

    Solves J ρ a + Bᵀ F(Bθ, 0) = τ_ext(t₀) (harmonics left out) for θ (θ_ref = 0) and
    the common rigid-body acceleration a. With each lash element loaded on one flank the
    exact law is linear there: F = k (x − δ/2) on the drive flank, k (x + δ/2) on the
    coast flank. A first linear solve puts every element on its drive flank (the crest,
    §6); an element whose load F = k (x − δ/2) there is negative is coasting (a closed-
    throttle start, `jaxclunk.scenario.tipin`), and a second solve puts it on its coast
    flank. The loads of the driveline's chain follow from the torque balance, not from
    the flank offsets, so the second solve keeps every sign and needs no third. When every
    element drives, the first solve is the result, bit for bit. With `lash_force` given
    (the smoothed law), Newton iterations start from that solution.
    """
    m = scenario.model
    n = m.n_dofs
    r = m.reference
    rho, rho_t = rigid_twist_basis(m)
    omega = rigid_speeds(scenario)
    J = m.inertia_vector()
    B = m.deformation_matrix()
    t0 = jnp.asarray(scenario.t0, dtype=float)
    tau, _, _ = external_torques(
        scenario, t0, jnp.zeros(n), omega, scenario.initial_position, omega[m.dof_index(scenario.engine_node)],
        harmonics=False,
    )
    free = [i for i in range(n) if i != r]
    xd = jnp.zeros(B.shape[0])

    def theta_of(z):
        return jnp.zeros(n).at[jnp.array(free)].set(z[:-1])

    def residual(z, force_fn):
        theta = theta_of(z)
        x = matvec(B, theta)
        F = element_forces(m, x, xd, force_fn)
        return J * rho * z[-1] + vecmat(F, B) - tau

    k_lash, _, lash = lash_parameters(m)

    def drive_flank(x_l, xd_l):
        return k_lash * (x_l - 0.5 * lash)

    def jacobian(z, force_fn):  # ∂r/∂z = [Bᵀ diag(F_x) B (free columns), J ρ]
        F_x, _ = force_partials(m, matvec(B, theta_of(z)), xd, force_fn)
        stiffness = matmul(B.T, F_x[:, None] * B)
        return jnp.concatenate([stiffness[:, jnp.array(free)], (J * rho)[:, None]], axis=1)

    z0 = jnp.zeros(n)
    linear_jacobian = jacobian(z0, drive_flank)
    z = solve(linear_jacobian, -residual(z0, drive_flank))
    if m.lash_elements:
        # the flank of each element from the sign of its drive-flank load
        x_lash = at_lash(m, matvec(B, theta_of(z)))
        flank = jnp.where(drive_flank(x_lash, None) >= 0.0, 1.0, -1.0)

        def loaded_flank(x_l, xd_l):
            return k_lash * (x_l - flank * (0.5 * lash))

        z_flanks = solve(linear_jacobian, -residual(z0, loaded_flank))
        z = jnp.where(jnp.all(flank > 0.0), z, z_flanks)
    if lash_force is not None:
        for _ in range(newton_steps):
            z = z - solve(jacobian(z, lash_force), residual(z, lash_force))
    theta = theta_of(z)
    q = theta - rho_t * theta[r]  # θ_ref = 0, so q = θ
    qd = omega - rho_t * omega[r]
    e = m.dof_index(scenario.engine_node)
    y0 = jnp.concatenate([q, qd, jnp.stack([jnp.asarray(scenario.initial_position, float), omega[e]])])
    return y0, z[-1]


def vector_field_jacobian(scenario: Scenario, t, y, lash_force: Callable):
    """∂/∂y and ∂/∂t of the rows [q̈, ṡ, dω̄/dt] of `vector_field` (the q rows are q̇ = q̇),
    assembled from the model's structure instead of differentiating the whole field:

        ∂q̈/∂q = P J⁻¹ (∂τ/∂q − Bᵀ diag(F_x) B Z),   ∂q̈/∂q̇ = P J⁻¹ (∂τ/∂q̇ − Bᵀ diag(F_ẋ) B Z),

    with Z zeroing the reference column (x = B q⁰), P = I − ρ̃ e_refᵀ (q̈ = θ̈ − ρ̃ θ̈_ref),
    F_x, F_ẋ the element force partials (k, c for linear elements; the contact law's for
    lash elements), and the external torques' partials from their few scalar sources:
    engine torque in (t, θ_e, θ̇_e, ω̄), brake torque in t, road torque in s; ṡ and dω̄/dt
    in (θ̇_wheel, s) and (θ̇_e, ω̄). Returns (jacobian (n + 2, 2n + 2), ∂f/∂t (n + 2,))."""
    m = scenario.model
    n, r = m.n_dofs, m.reference
    e = m.dof_index(scenario.engine_node)
    w = m.dof_index(scenario.wheel_node)
    q, qd, pos, wbar = split_state(m, y)
    theta, omega = absolute(m, q, qd)
    x, xd = deformations(m, q, qd)
    _, rho_t = rigid_twist_basis(m)
    B = m.deformation_matrix()
    Jinv = 1.0 / m.inertia_vector()
    F_x, F_xd = force_partials(m, x, xd, lash_force)
    BZ = B.at[:, r].set(0.0)
    # scalar sources of the external torques
    T_t, T_th, T_om, T_wb = jax.grad(
        lambda t_, a, v, wb: engine_torque(scenario, t_, a, v, wb), argnums=(0, 1, 2, 3)
    )(t, theta[e], omega[e], wbar)
    brake_t = jax.grad(lambda t_: brake_torque(scenario, t_))(t)
    road_s = jax.grad(lambda p: road_torque(scenario, p))(pos)
    # θ = A q, θ̇ = A q̇ with A = I + ρ̃ e_refᵀ: the rows of A at e and w
    A_e = jnp.zeros(n).at[e].set(1.0).at[r].add(rho_t[e])
    A_w = jnp.zeros(n).at[w].set(1.0).at[r].add(rho_t[w])
    unit_e, unit_w = jnp.zeros(n).at[e].set(1.0), jnp.zeros(n).at[w].set(1.0)
    acc_q = Jinv[:, None] * (T_th * jnp.outer(unit_e, A_e) - matmul(B.T, F_x[:, None] * BZ))
    acc_v = Jinv[:, None] * (T_om * jnp.outer(unit_e, A_e) - matmul(B.T, F_xd[:, None] * BZ))
    acc_s = Jinv * road_s * unit_w
    acc_wb = Jinv * T_wb * unit_e
    tau_t = T_t * unit_e
    for node in scenario.brake_nodes:
        tau_t = tau_t.at[m.dof_index(node)].add(brake_t)
    acc_t = Jinv * tau_t

    def project(a):  # q̈ = θ̈ − ρ̃ θ̈_ref, row-wise on a Jacobian block
        return a - jnp.outer(rho_t, a[r]) if a.ndim == 2 else a - rho_t * a[r]

    rows_acc = jnp.concatenate(
        [project(acc_q), project(acc_v), project(acc_s)[:, None], project(acc_wb)[:, None]], axis=1
    )
    # ṡ = r_w θ̇_w cos φ(s), dω̄/dt = g(θ̇_e, ω̄)
    sd_om, sd_s = jax.grad(lambda v, p: vehicle_speed(scenario, v, p), argnums=(0, 1))(omega[w], pos)
    g_om, g_wb = jax.grad(scenario.turbine_drag.mean_speed_rate, argnums=(0, 1))(omega[e], wbar)
    zeros_n = jnp.zeros(n)
    row_s = jnp.concatenate([zeros_n, sd_om * A_w, jnp.stack([sd_s, 0.0 * sd_s])])
    row_wb = jnp.concatenate([zeros_n, g_om * A_e, jnp.stack([0.0 * g_wb, g_wb])])
    jac = jnp.concatenate([rows_acc, row_s[None], row_wb[None]], axis=0)
    f_t = jnp.concatenate([project(acc_t), jnp.zeros(2)])
    return jac, f_t
