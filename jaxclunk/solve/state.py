"""The state of a solve as a pytree with named parts, and the one place it is laid flat.

A solver integrates one flat vector; everything else reads the state by name:

    State(q, qd, position, mean_speed, accumulators)

with `q`, `qd` the twist positions [rad] and speeds [rad/s] of every DOF
(`jaxclunk.model.assembled`), `position` the vehicle position s along the road [m],
`mean_speed` the low-passed engine speed ω̄ [rad/s] of the turbine drag, and
`accumulators` the online accumulators' states (integrals the metrics read, never fed
back into the dynamics; empty for a plain solve). The flat layout is

    y = [q (n), q̇ (n), s, ω̄, accumulators (m)],

the dynamics' rows first: `jaxclunk.solve.stage_matrix.SecondOrderStageMatrix` reads its
blocks through `blocks`. Every function here takes a trailing state axis and any leading
axes (a saved trajectory (T, 2n + 2 + m) gives arrays of shape (T, n), (T,), …).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array

#: The first-order states after the DOFs' [q, q̇]: vehicle position s and ω̄.
N_EXTRA = 2


class State(eqx.Module):
    """The named parts of a state (or of its time derivative, or of a saved trajectory
    with leading axes): see the module docstring."""

    q: Array
    qd: Array
    position: Array
    mean_speed: Array
    accumulators: Array

    @property
    def dynamics(self) -> "State":
        """The same state without its accumulators."""
        return State(self.q, self.qd, self.position, self.mean_speed, self.q[..., :0])

    def flat(self) -> Array:
        """y = [q, q̇, s, ω̄, accumulators] (the solver's layout)."""
        extra = jnp.stack([jnp.asarray(self.position), jnp.asarray(self.mean_speed)], axis=-1)
        return jnp.concatenate([self.q, self.qd, extra, self.accumulators], axis=-1)


def base_size(n_dofs: int) -> int:
    """Length 2n + 2 of the dynamics' part of the flat state."""
    return 2 * n_dofs + N_EXTRA


def unflatten(n_dofs: int, y) -> State:
    """The `State` of a flat `y` (trailing axis; see the module docstring)."""
    y = jnp.asarray(y)
    n, nb = n_dofs, base_size(n_dofs)
    if y.shape[-1] < nb:
        raise ValueError(f"state: a state of {n} DOFs has at least {nb} entries, got shape {y.shape}")
    return State(y[..., :n], y[..., n:2 * n], y[..., 2 * n], y[..., 2 * n + 1], y[..., nb:])


def dynamics_part(n_dofs: int, y):
    """The flat dynamics' part [q, q̇, s, ω̄] of a flat `y` (trailing axis)."""
    return jnp.asarray(y)[..., :base_size(n_dofs)]


def accumulator_part(n_dofs: int, y):
    """The accumulators' part of a flat `y` (trailing axis)."""
    return jnp.asarray(y)[..., base_size(n_dofs):]


def with_accumulators(y_dynamics, accumulators):
    """[y_dynamics, accumulators] along the trailing axis."""
    return jnp.concatenate([jnp.asarray(y_dynamics), jnp.asarray(accumulators)], axis=-1)


def split_quadrature(y, n_dofs: int, n_first_order: int):
    """([q, v, e], a) of a flat vector of the solver's second-order layout [q (n), v (n),
    e (n_first_order), a (the rest)]: the states the dynamics' Jacobian covers, and the
    quadratures."""
    nd = 2 * n_dofs + n_first_order
    return y[..., :nd], y[..., nd:]


def blocks(y, n_dofs: int, n_first_order: int):
    """(q, q̇, e, a) of a flat vector of the solver's second-order layout (`split_quadrature`):
    the blocks `SecondOrderStageMatrix` reduces."""
    n = n_dofs
    y_d, y_a = split_quadrature(y, n_dofs, n_first_order)
    return y_d[..., :n], y_d[..., n:2 * n], y_d[..., 2 * n:], y_a


def jacobian_blocks(jac, n_dofs: int):
    """The column blocks (∂/∂q, ∂/∂q̇, ∂/∂e) of a Jacobian over [q, q̇, e]."""
    n = n_dofs
    return jac[..., :n], jac[..., n:2 * n], jac[..., 2 * n:]
