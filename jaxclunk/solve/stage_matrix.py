"""The linear algebra of a Rosenbrock step: build J = ∂f/∂y and ∂f/∂t at the step's
start, factorise (or invert) W = α I − J (α = 1/(h γ)) once, and solve W k = r for every
stage.

`DenseStageMatrix`: J by `jax.jacfwd` of the whole field, LU of the full W. For any ODE.

`SecondOrderStageMatrix`: a state laid out as y = [q (n), v (n), e (m), a (p)] with

    q̇ = v,    v̇ = F(t, q, v, e),    ė = G(t, q, v, e),    ȧ = R(t, q, v, e),

i.e. a second-order mechanical system (n degrees of freedom), m first-order states
coupled to it, and p quadrature states (accumulators) that never feed back. Then

    J = [[0, I, 0, 0], [F_q, F_v, F_e, 0], [G_q, G_v, G_e, 0], [R_q, R_v, R_e, 0]],

and W k = r reduces to n + m unknowns. With k_v = α k_q − r_q (first block row),

    [α I − F_v − F_q/α     −F_e/α  ] [k_q]   [r_q + (r_v − F_v r_q)/α]
    [−G_q − α G_v           α I − G_e] [k_e] = [r_e − G_v r_q           ]

(the first block row divided by α): one (n + m)×(n + m) matrix, inverted once per step
(`gauss_jordan_inverse`), instead of an LU of the (2n + m + p)² one; each stage is then a
matrix–vector product. The quadrature rows are taken with R_y = 0, i.e. k_a = r_a/α: an approximation of J (the
accumulators enter no other row, so the dynamics keep the method's order and its
L-stability; the accumulators' own error is under the step-size control like any
other component). Only the rows of F and G are differentiated (by `jax.jacfwd`: 2n + m
tangents and ∂/∂t), or given by a structural `jacobian`; the rates R are left out of it.
"""

from __future__ import annotations

import abc
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl

from .lanewise import matvec
from .state import blocks, jacobian_blocks, split_quadrature


def gauss_jordan_inverse(m):
    """m⁻¹ by Gauss–Jordan elimination without pivoting, unrolled over the (static) size.

    No pivoting, so no data-dependent gathers in the batched loop. On the crest's reduced
    W (α I plus stiffness, damping and small external-torque terms, in twist coordinates)
    every pivot is ≥ α for steps from 1e-8 to 1e-1 s, with residuals ≤ 3e-13: an
    observation, not a guarantee. A zero pivot makes the inverse non-finite, the step's
    error NaN, and diffrax rejects the step; the smaller step that follows raises α and
    with it the diagonal. Under `jax.vmap` on the CPU it is faster than `jnp.linalg.inv`
    (LAPACK per matrix), and each stage solve is then a matrix–vector product instead of
    two triangular solves."""
    n = m.shape[0]
    a = jnp.concatenate([m, jnp.eye(n, dtype=m.dtype)], axis=1)
    for k in range(n):
        pivot_row = a[k] * (1.0 / a[k, k])  # a reciprocal written out: jaxclunk.solve.lanewise
        a = a - jnp.outer(a[:, k], pivot_row)
        a = a.at[k].set(pivot_row)
    return a[:, n:]


class AbstractStageMatrix(eqx.Module):
    """How a Rosenbrock solver builds and solves its stage systems W k = r, with
    W = α I − J, α = 1/(h γ) and J = ∂f/∂y at the step's start (one factorisation per
    step, one solve per stage)."""

    @abc.abstractmethod
    def factor(self, f, t, y, alpha, args=None):
        """(a factorisation of W, ∂f/∂t) at (t, y) for the field f(t, y)."""

    @abc.abstractmethod
    def solve(self, factor, rhs):
        """k = W⁻¹ rhs from the factorisation `factor`."""


class DenseStageMatrix(AbstractStageMatrix):
    """W = α I − J with J = jax.jacfwd of the whole field; dense LU."""

    def factor(self, f, t, y, alpha, args=None):
        """(LU of W, ∂f/∂t) at (t, y)."""
        jac, f_t = jax.jacfwd(lambda y_, t_: f(t_, y_), argnums=(0, 1))(y, t)
        w = alpha * jnp.eye(y.shape[0], dtype=y.dtype) - jac
        return jsl.lu_factor(w), f_t

    def solve(self, factor, rhs):
        return jsl.lu_solve(factor, rhs)


class SecondOrderStageMatrix(AbstractStageMatrix):
    """The reduction of the module docstring for y = [q (n_dofs), v (n_dofs),
    e (n_first_order), a (n_quadrature)]. `jacobian(t, y_d, args)`, if given, returns the
    rows [F; G] of J over y_d = [q, v, e] and their ∂/∂t (e.g. the model's structural
    Jacobian, `jaxclunk.solve.dynamics.vector_field_jacobian`); otherwise they come from
    `jax.jacfwd` of the field."""

    n_dofs: int = eqx.field(static=True)
    n_first_order: int = eqx.field(static=True)
    n_quadrature: int = eqx.field(static=True)
    jacobian: Callable | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        for name in ("n_dofs", "n_first_order", "n_quadrature"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"stage matrix: {name} must be a non-negative integer, got {value!r}")
        if self.n_dofs < 1:
            raise ValueError(f"stage matrix: n_dofs must be at least 1, got {self.n_dofs}")

    @property
    def size(self) -> int:
        return 2 * self.n_dofs + self.n_first_order + self.n_quadrature

    def _check(self, y):
        if y.shape != (self.size,):
            raise ValueError(
                f"stage matrix: state of shape {y.shape} does not match 2·{self.n_dofs} + "
                f"{self.n_first_order} + {self.n_quadrature} = {self.size}"
            )

    def factor(self, f, t, y, alpha, args=None):
        """(inverse of the reduced matrix with its blocks, ∂f/∂t) at (t, y)."""
        self._check(y)
        n, m = self.n_dofs, self.n_first_order
        y_d, y_a = split_quadrature(y, n, m)
        nd = y_d.shape[0]

        def dynamics(yd, t_):  # rows v, e
            return f(t_, jnp.concatenate([yd, y_a]))[n:nd]

        if self.jacobian is None:
            jac, ft_d = jax.jacfwd(dynamics, argnums=(0, 1))(y_d, t)
        else:
            jac, ft_d = self.jacobian(t, y_d, args)
            if jac.shape != (n + m, nd) or ft_d.shape != (n + m,):
                raise ValueError(
                    f"stage matrix: jacobian must return shapes ({n + m}, {nd}) and ({n + m},) "
                    f"(rows v, e over [q, v, e]), got {jac.shape} and {ft_d.shape}"
                )
        F_q, F_v, F_e = jacobian_blocks(jac[:n], n)
        G_q, G_v, G_e = jacobian_blocks(jac[n:], n)
        eye_n = jnp.eye(n, dtype=y.dtype)
        eye_m = jnp.eye(m, dtype=y.dtype)
        inv_alpha = 1.0 / alpha  # multiplied, not divided by: jaxclunk.solve.lanewise
        top = jnp.concatenate([alpha * eye_n - F_v - F_q * inv_alpha, -F_e * inv_alpha], axis=1)
        bottom = jnp.concatenate([-G_q - alpha * G_v, alpha * eye_m - G_e], axis=1)
        s = jnp.concatenate([top, bottom], axis=0)
        f_t = jnp.concatenate([jnp.zeros(n, y.dtype), ft_d, jnp.zeros(self.n_quadrature, y.dtype)])
        return (gauss_jordan_inverse(s), F_v, G_v, alpha, inv_alpha), f_t

    def solve(self, factor, rhs):
        inv, F_v, G_v, alpha, inv_alpha = factor
        n, m = self.n_dofs, self.n_first_order
        r_q, r_v, r_e, r_a = blocks(rhs, n, m)
        reduced = jnp.concatenate([r_q + (r_v - matvec(F_v, r_q)) * inv_alpha, r_e - matvec(G_v, r_q)])
        z = matvec(inv, reduced)
        k_q, k_e = z[:n], z[n:]
        return jnp.concatenate([k_q, alpha * k_q - r_q, k_e, r_a * inv_alpha])
