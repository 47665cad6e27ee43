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
    """(ρ, ρ̃): the (primary) rigid-body mode and the same with its reference entry zeroed."""
    rho = model.rigid_body_mode()
    if rho is None:
        raise ValueError("scenario: the model is grounded (no rigid-body mode); a vehicle model is free")
    return rho, rho.at[model.reference].set(0.0)


def twist_basis(model):
    """The columns ρ̃_k of the twist coordinates, one per reference DOF r_k: the rigid-body
    modes of `Model.rigid_body_modes` with every reference entry zeroed. A model with one
    reference has the one column ρ̃ of `rigid_twist_basis`; a gearbox whose clutches slip
    has one per free motion, so that q stays a twist whichever members turn (the global
    coordinate that is piecewise in the gear held)."""
    if len(model.references) == 1:
        return (rigid_twist_basis(model)[1],)
    P = model.rigid_body_modes()
    refs = jnp.array(model.references)
    return tuple(P[:, k].at[refs].set(0.0) for k in range(len(model.references)))


def split_state(model, y):
    n = model.n_dofs
    return y[:n], y[n : 2 * n], y[2 * n], y[2 * n + 1]


def from_twist(model, v):
    """θ = q + Σ_k ρ̃_k q_{r_k} (or the same for speeds or accelerations)."""
    out = v
    for r, col in zip(model.references, twist_basis(model)):
        out = out + col * v[r]
    return out


def to_twist(model, v):
    """q = θ − Σ_k ρ̃_k θ_{r_k}: the inverse of `from_twist` (ρ̃_k vanishes at the references)."""
    out = v
    for r, col in zip(model.references, twist_basis(model)):
        out = out - col * v[r]
    return out


def without_references(model, v):
    """`v` with its reference entries zeroed (q⁰)."""
    for r in model.references:
        v = v.at[r].set(0.0)
    return v


def absolute(model, q, qd):
    """Absolute angles θ and speeds θ̇ from twist coordinates."""
    return from_twist(model, q), from_twist(model, qd)


def deformations(model, q, qd):
    """Element deformations x = B q⁰ and rates ẋ = B q̇⁰ (B ρ_k = 0 removes the reference
    entries). A friction element carries no stiffness, so its b is not in B's null space:
    its slip speed ẋ = bᵀθ̇ is taken from the absolute speeds (`friction_slips`)."""
    B = model.deformation_matrix()
    return matvec(B, without_references(model, q)), matvec(B, without_references(model, qd))


def friction_slips(model, qd):
    """Slip speeds v = bᵀ θ̇ [rad/s] of the friction elements (`model.friction_elements` order)."""
    if not model.friction_elements:
        return jnp.zeros(0)
    B = model.deformation_matrix()[jnp.array(model.friction_elements)]
    return matvec(B, from_twist(model, qd))


def friction_torques(scenario: Scenario, t, slips):
    """Torques [N m] of the friction elements at slip speeds `slips`, smoothed law
    T = C(p(t)) μ(v) tanh(v/w) (`jaxclunk.model.friction`)."""
    from ..model.friction import smoothed_friction_torque

    m = scenario.model
    p = scenario.shift.pressure(t)
    out = [smoothed_friction_torque(slips[j], m.elements[i].capacity(p[j]), m.elements[i].friction,
                                    scenario.shift.width) for j, i in enumerate(m.friction_elements)]
    return jnp.stack(out)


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
    and speed θ̇_e (times the shift's torque factor 1 − r(t), if the scenario shifts), the
    firing harmonics in θ_e (None, not computed, if `harmonics` is False), and the
    turbine's dynamic drag."""
    mean = scenario.engine(scenario.throttle(t), speed)
    if scenario.shift is not None:
        mean = mean * scenario.shift.torque_factor(t)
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


def exact_friction_torques(scenario: Scenario, t, slips, modes, F, tau_ext):
    """Torques [N m] of the friction elements under the exact law in `modes`
    (`jaxclunk.model.friction`: STICK, SLIP_POS, SLIP_NEG): ±C(p) μ(v) while slipping; while
    stuck, the torques λ that keep every stuck slip speed constant,

        (G_S J⁻¹ G_Sᵀ) λ = G_S J⁻¹ (τ_ext − Bᵀ F_others),

    G_S the rows b_fᵀ of the stuck elements and F_others every other element force (the
    slipping elements' included). Fixed shapes: the system is written over every friction
    element with the rows of the slipping ones replaced by λ = 0."""
    from ..model.friction import STICK, slip_torque

    m = scenario.model
    fi = jnp.array(m.friction_elements)
    p = scenario.shift.pressure(t)
    T_slip = jnp.stack([slip_torque(slips[j], m.elements[i].capacity(p[j]), m.elements[i].friction, modes[j])
                        for j, i in enumerate(m.friction_elements)])
    B = m.deformation_matrix()
    G = B[fi]
    Jinv = 1.0 / m.inertia_vector()
    stuck = modes == STICK
    acc_free = (tau_ext - vecmat(F.at[fi].set(T_slip), B)) * Jinv
    A = matmul(G * Jinv[None, :], G.T)
    A = jnp.where(stuck[:, None] & stuck[None, :], A, jnp.eye(len(m.friction_elements)))
    lam = solve(A, jnp.where(stuck, matvec(G, acc_free), 0.0))
    return jnp.where(stuck, lam, T_slip)


def vector_field(scenario: Scenario, t, y, lash_force: Callable, friction_modes=None):
    """dy/dt and the element forces F, for the state layout of the module docstring. The
    friction elements follow the smoothed law, or the exact law in `friction_modes`."""
    m = scenario.model
    q, qd, pos, wbar = split_state(m, y)
    theta, omega = absolute(m, q, qd)
    x, xd = deformations(m, q, qd)
    F = element_forces(m, x, xd, lash_force)
    tau_ext, s_dot, wbar_dot = external_torques(scenario, t, theta, omega, pos, wbar)
    if m.friction_elements:
        slips = friction_slips(m, qd)
        xd = xd.at[jnp.array(m.friction_elements)].set(slips)
        T = (friction_torques(scenario, t, slips) if friction_modes is None
             else exact_friction_torques(scenario, t, slips, friction_modes, F, tau_ext))
        F = F.at[jnp.array(m.friction_elements)].set(T)
    B = m.deformation_matrix()
    acc = (tau_ext - vecmat(F, B)) / m.inertia_vector()
    qdd = to_twist(m, acc)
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
    if scenario.shift is not None:
        return geared_quasi_static_state(scenario, lash_force, newton_steps)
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


def geared_rigid_mode(model, locked_elements):
    """The rigid-body mode ρ_g of `model` with the friction elements `locked_elements` (indices)
    stuck, ρ_g = 1 at the primary reference: B_s ρ_g = 0 for the stiff elements and b_fᵀ ρ_g = 0
    for the stuck ones (least squares on the row-normalised rows, exact when the locks give one
    gear)."""
    rows = [i for i, e in enumerate(model.elements) if e.carries_stiffness] + list(locked_elements)
    B = model.deformation_matrix()[jnp.array(rows)]
    B = B / jnp.linalg.norm(B, axis=1, keepdims=True)
    r = model.reference
    free = jnp.array([i for i in range(model.n_dofs) if i != r])
    rho_f = jnp.linalg.solve(B[:, free].T @ B[:, free], -(B[:, free].T @ B[:, r]))
    return jnp.zeros(model.n_dofs).at[free].set(rho_f).at[r].set(1.0)


def geared_quasi_static_state(scenario: Scenario, lash_force: Callable | None = None, newton_steps: int = 12):
    """Initial state of a shift scenario: the quasi-static state in the gear it starts in.

    The friction elements of `shift.locked_at_start` (S) are stuck: with their torques λ as
    unknowns, solves J ρ_g a + Bᵀ F(Bθ, 0) + B_Sᵀ λ = τ_ext(t₀) and B_S θ = 0 for θ (θ at the
    primary reference = 0), the common acceleration a along the gear's rigid-body mode ρ_g
    (`geared_rigid_mode`), and λ; the other friction elements carry their torque at the rigid
    speeds. First with the law of every lash element on the flank its load presses (linear;
    the flank from a solve without clearance), then Newton steps of the smoothed
    `lash_force`, as `quasi_static_state`. Speeds: ρ_g v₀/r_w. The smoothed
    friction law carries no torque at zero slip, so a stuck element of the smoothed model
    takes up λ within microseconds of the start, at a creep slip w λ/(μ_s C)."""
    m = scenario.model
    n = m.n_dofs
    r = m.reference
    names = [m.elements[i].name for i in m.friction_elements]
    stuck = [m.friction_elements[names.index(nm)] for nm in scenario.shift.locked_at_start]
    loose = [j for j, i in enumerate(m.friction_elements) if i not in stuck]
    rho = geared_rigid_mode(m, stuck)
    omega = rho * (scenario.initial_speed / scenario.rolling_radius)
    J = m.inertia_vector()
    B = m.deformation_matrix()
    t0 = jnp.asarray(scenario.t0, dtype=float)
    e = m.dof_index(scenario.engine_node)
    tau, _, _ = external_torques(scenario, t0, jnp.zeros(n), omega, scenario.initial_position, omega[e],
                                 harmonics=False)
    if m.friction_elements:
        slips = matvec(B[jnp.array(m.friction_elements)], omega)
        T_f = friction_torques(scenario, t0, slips)
        for j in loose:
            tau = tau - B[m.friction_elements[j]] * T_f[j]
    free = [i for i in range(n) if i != r]
    B_S = B[jnp.array(stuck)] if stuck else jnp.zeros((0, n))
    xd = jnp.zeros(B.shape[0])
    k_lash, _, lash = lash_parameters(m)

    def no_clearance(x_l, xd_l):
        return k_lash * x_l

    def residual(z, force_fn):
        theta = jnp.zeros(n).at[jnp.array(free)].set(z[: n - 1])
        a, lam = z[n - 1], z[n:]
        F = element_forces(m, matvec(B, theta), xd, force_fn)
        if m.friction_elements:
            F = F.at[jnp.array(m.friction_elements)].set(0.0)
        balance = J * rho * a + vecmat(F, B) + vecmat(lam, B_S) - tau
        return jnp.concatenate([balance, matvec(B_S, theta)])

    z = jnp.zeros(n + len(stuck))
    z = z - jnp.linalg.solve(jax.jacfwd(residual)(z, no_clearance), residual(z, no_clearance))
    # each mesh on the flank its load presses (in a planetary set some are loaded at x < 0)
    flank = jnp.sign(at_lash(m, matvec(B, jnp.zeros(n).at[jnp.array(free)].set(z[: n - 1]))))

    def loaded_flank(x_l, xd_l):
        return k_lash * (x_l - 0.5 * flank * lash)

    z = jnp.zeros(n + len(stuck))
    z = z - jnp.linalg.solve(jax.jacfwd(residual)(z, loaded_flank), residual(z, loaded_flank))
    if lash_force is not None:
        for _ in range(newton_steps):
            z = z - jnp.linalg.solve(jax.jacfwd(residual)(z, lash_force), residual(z, lash_force))
    theta = jnp.zeros(n).at[jnp.array(free)].set(z[: n - 1])
    q, qd = to_twist(m, theta), to_twist(m, omega)
    y0 = jnp.concatenate([q, qd, jnp.stack([jnp.asarray(scenario.initial_position, float), omega[e]])])
    return y0, z[n - 1]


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
    cols = twist_basis(m)
    B = m.deformation_matrix()
    Jinv = 1.0 / m.inertia_vector()
    F_x, F_xd = force_partials(m, x, xd, lash_force)
    BZ = B
    for ref in m.references:
        BZ = BZ.at[:, ref].set(0.0)
    # scalar sources of the external torques
    T_t, T_th, T_om, T_wb = jax.grad(
        lambda t_, a, v, wb: engine_torque(scenario, t_, a, v, wb), argnums=(0, 1, 2, 3)
    )(t, theta[e], omega[e], wbar)
    brake_t = jax.grad(lambda t_: brake_torque(scenario, t_))(t)
    road_s = jax.grad(lambda p: road_torque(scenario, p))(pos)
    # θ = A q, θ̇ = A q̇ with A = I + ρ̃ e_refᵀ: the rows of A at e and w
    A_e, A_w = jnp.zeros(n).at[e].set(1.0), jnp.zeros(n).at[w].set(1.0)
    for ref, col in zip(m.references, cols):
        A_e, A_w = A_e.at[ref].add(col[e]), A_w.at[ref].add(col[w])
    unit_e, unit_w = jnp.zeros(n).at[e].set(1.0), jnp.zeros(n).at[w].set(1.0)
    acc_q = Jinv[:, None] * (T_th * jnp.outer(unit_e, A_e) - matmul(B.T, F_x[:, None] * BZ))
    acc_v = Jinv[:, None] * (T_om * jnp.outer(unit_e, A_e) - matmul(B.T, F_xd[:, None] * BZ))
    acc_s = Jinv * road_s * unit_w
    acc_wb = Jinv * T_wb * unit_e
    tau_t = T_t * unit_e
    for node in scenario.brake_nodes:
        tau_t = tau_t.at[m.dof_index(node)].add(brake_t)
    acc_t = Jinv * tau_t
    if m.friction_elements:  # T(t, v) with v = b_fᵀ θ̇ = b_fᵀ A q̇ (absolute speeds)
        fi = jnp.array(m.friction_elements)
        B_f = B[fi]
        slips = friction_slips(m, qd)
        dT_dv = jax.jvp(lambda v: friction_torques(scenario, t, v), (slips,), (jnp.ones_like(slips),))[1]
        dT_dt = jax.jvp(lambda t_: friction_torques(scenario, t_, slips), (t,), (jnp.ones_like(t),))[1]
        B_fA = B_f
        for ref, col in zip(m.references, cols):
            B_fA = B_fA.at[:, ref].add(matvec(B_f, col))
        acc_v = acc_v - Jinv[:, None] * matmul(B_f.T, dT_dv[:, None] * B_fA)
        acc_t = acc_t - Jinv * vecmat(dT_dt, B_f)

    def project(a):  # q̈ = θ̈ − Σ_k ρ̃_k θ̈_{r_k}, row-wise on a Jacobian block
        for ref, col in zip(m.references, cols):
            a = a - jnp.outer(col, a[ref]) if a.ndim == 2 else a - col * a[ref]
        return a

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
