"""Derivatives of the field written out from the model's structure, against forward-mode
differentiation of the field itself: the vehicle jerk of the surrogates
(jaxclunk.solve.smoothed.wheel_jerk) and the Jacobian of the dynamics that the Rosenbrock
solver factorises (jaxclunk.solve.jacobian.vector_field_jacobian)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk  # noqa: F401
from jaxclunk.solve import quasi_static_state, vector_field, vector_field_jacobian
from jaxclunk.scenario.crest import hill_crest
from jaxclunk.solve.smoothed import smoothed_lash_force, wheel_jerk


@pytest.mark.parametrize("wheel_node", ["vehicle", "right_hub", "ring_gear", "turbine"])
def test_wheel_jerk_is_the_derivative_of_the_wheel_acceleration(wheel_node):
    """d/dt θ̈_w(t, y(t)) = ∂θ̈_w/∂t + ∂θ̈_w/∂y · ẏ by `jax.jvp` of the whole field, at
    perturbed states with both meshes in contact, in the gap and at the flank; also with
    the wheel node moved onto a brake node, a lash element's node and the engine node, so
    that every term of the written-out rate is checked."""
    s = hill_crest()
    if wheel_node != "vehicle":
        import dataclasses

        s = dataclasses.replace(s, wheel_node=wheel_node)
    force = smoothed_lash_force(s)
    m = s.model
    w = m.dof_index(s.wheel_node)
    y0, _ = quasi_static_state(hill_crest(), force)
    rng = np.random.default_rng(3)
    for t, scale in [(4.05, 1e-6), (4.5, 1e-3), (4.6, 2e-3)]:
        y = y0 + jnp.asarray(rng.standard_normal(y0.shape)) * jnp.r_[jnp.full(10, scale), jnp.full(10, 0.5),
                                                                        jnp.zeros(2)]
        t = jnp.asarray(t)
        dy, (_, _, _, acc) = vector_field(s, t, y, force)

        def wheel_acc(t_, y_):
            return vector_field(s, t_, y_, force)[1][3][w]

        _, expected = jax.jvp(wheel_acc, (t, y), (jnp.ones_like(t), dy))
        got = wheel_jerk(s, t, y, dy, acc, force)
        np.testing.assert_allclose(float(got), float(s.rolling_radius * expected), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("wheel_node", ["vehicle", "right_hub", "ring_gear", "turbine"])
def test_structural_jacobian_equals_jacfwd(wheel_node):
    """`vector_field_jacobian` (rows q̈, ṡ, dω̄/dt over [q, q̇, s, ω̄], and ∂/∂t) equals
    `jax.jacfwd` of `vector_field` during the tip-out (throttle ramp), the brake tap
    (brake ramp) and in the rattle (both contact laws' partials), with the wheel node
    moved as above so that every external-torque term is exercised."""
    import dataclasses

    s = hill_crest()
    if wheel_node != "vehicle":
        s = dataclasses.replace(s, wheel_node=wheel_node)
    force = smoothed_lash_force(s)
    y0, _ = quasi_static_state(hill_crest(), force)
    rng = np.random.default_rng(5)
    for t, scale in [(4.1, 1e-6), (4.05, 1e-6), (4.5, 1e-3), (4.6, 2e-3)]:
        y = y0 + jnp.asarray(rng.standard_normal(22)) * jnp.r_[jnp.full(10, scale), jnp.full(10, 0.5), 1.0, 1.0]
        t = jnp.asarray(t)
        ref_jac, ref_t = jax.jacfwd(lambda y_, t_: vector_field(s, t_, y_, force)[0][10:], argnums=(0, 1))(y, t)
        jac, f_t = vector_field_jacobian(s, t, y, force)
        np.testing.assert_allclose(np.asarray(jac), np.asarray(ref_jac), rtol=1e-12,
                                   atol=1e-12 * float(jnp.max(jnp.abs(ref_jac))))
        np.testing.assert_allclose(np.asarray(f_t), np.asarray(ref_t), rtol=1e-12, atol=1e-9)
