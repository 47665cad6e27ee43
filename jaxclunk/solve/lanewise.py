"""Sums and products with one fixed order of summation, whatever the batch around them.

A batch of variants is `jax.vmap` of one variant's solve: every lane runs the same
arithmetic on its own numbers, and a variant should get the same bits alone, at any
position of a chunk of any size, and on any number of devices. XLA's CPU kernels keep
that promise for elementwise operations (`exp`, `log1p`, `+`, `*`, …: the same
instructions on every lane), but not for contractions. A product with a constant
matrix, `M @ x`, is one matrix–vector kernel for one lane and a matrix–matrix kernel for
a batch, and the two add up the products in different orders; a reduction `sum(a, axis)`
is vectorised across the lanes of a batch, with remainder lanes summed by other code.
The last bits then depend on the batch, and the rattle of the crest (a chaotic phase)
amplifies them to differences of tens of per cent in its totals.

The functions here write each contraction out as elementwise operations over its
(static, small) contracted axis, in index order,

    total(x) = (…((x₀ + x₁) + x₂) + …) + x_{n−1},     matvec(A, x)_i = Σ_j A_ij x_j  (j = 0, 1, …),

so a lane's result is a function of that lane's numbers alone; XLA fuses the unrolled
chain into one loop over the batch (at a driveline model's tens of degrees of freedom a
crest chunk runs as fast as with the contraction kernels).
Two more rules keep a lane's bits its own. XLA rewrites a division by a value broadcast
from fewer elements, x / broadcast(w), as x · broadcast(1/w), in some programs and not in
others: inside a solve a division by a scalar or a parameter is written as a product with
the reciprocal, x · (1/w), and a sweep gives every lane its own copy of every parameter
(`jaxclunk.sweeps.lanes.with_lane_axis`). And XLA's `atan` rounds otherwise in vectorised and in
scalar code (`exp`, `log1p`, `sin`, `cos`, `sqrt`, `pow`, `logistic` do not): the road
angle's sine and cosine are algebraic (`jaxclunk.scenario.excitations.Hill.sin_cos`). `audit` finds
what breaks these rules in a traced program. The functions are meant for the arithmetic
inside a solve; linear analysis, which is never batched lane by lane inside a loop,
keeps `jnp.linalg`.
"""

from __future__ import annotations

from pathlib import Path

import math

import jax
import jax.numpy as jnp


def total(x, axis: int = -1):
    """Σ_i x_i along `axis` [unit of x], added in index order (module docstring)."""
    x = jnp.moveaxis(jnp.asarray(x), axis, -1)
    n = x.shape[-1]
    if n == 0:
        return jnp.zeros(x.shape[:-1], dtype=x.dtype)
    out = x[..., 0]
    for i in range(1, n):
        out = out + x[..., i]
    return out


def dot(a, b):
    """Σ_i a_i b_i over the last axis of `a` and `b`, in index order."""
    a, b = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(b))
    return total(a * b)


def matvec(a, x):
    """A x = Σ_j A[..., j] x_j for `a` of shape (..., n) and `x` of shape (n,), in index
    order of j: one multiply-add per column, each elementwise over the rows."""
    a, x = jnp.asarray(a), jnp.asarray(x)
    if x.ndim != 1 or a.shape[-1] != x.shape[0]:
        raise ValueError(f"matvec: shapes {a.shape} and {x.shape} do not contract")
    if x.shape[0] == 0:
        return jnp.zeros(a.shape[:-1], dtype=jnp.result_type(a, x))
    out = a[..., 0] * x[0]
    for j in range(1, x.shape[0]):
        out = out + a[..., j] * x[j]
    return out


def vecmat(x, a):
    """xᵀ A = Σ_i x_i A[i, ...] for `x` of shape (n,) and `a` of shape (n, ...), in index order."""
    a, x = jnp.asarray(a), jnp.asarray(x)
    if x.ndim != 1 or a.shape[0] != x.shape[0]:
        raise ValueError(f"vecmat: shapes {x.shape} and {a.shape} do not contract")
    if x.shape[0] == 0:
        return jnp.zeros(a.shape[1:], dtype=jnp.result_type(a, x))
    out = x[0] * a[0]
    for i in range(1, x.shape[0]):
        out = out + x[i] * a[i]
    return out


def matmul(a, b):
    """A B = Σ_k A[:, k] ⊗ B[k, :] for 2-D `a` (m, n) and `b` (n, p), in index order of k."""
    a, b = jnp.asarray(a), jnp.asarray(b)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[0]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not contract")
    if a.shape[1] == 0:
        return jnp.zeros((a.shape[0], b.shape[1]), dtype=jnp.result_type(a, b))
    out = a[:, 0, None] * b[0, None, :]
    for k in range(1, a.shape[1]):
        out = out + a[:, k, None] * b[k, None, :]
    return out


def solve(a, b):
    """x with A x = b, for a small square `a` (n, n) and `b` (n,): Gauss–Jordan elimination
    with partial pivoting, unrolled over n, every row operation elementwise (the pivot row
    chosen by |a_ik|, swapped in by a gather). For the few linear systems inside a lane
    (the initial state's Newton steps); `jnp.linalg.solve` calls LAPACK, whose order of
    operations a batch does not fix."""
    a, b = jnp.asarray(a), jnp.asarray(b)
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n,):
        raise ValueError(f"solve: expected a square matrix and a matching vector, got {a.shape} and {b.shape}")
    m = jnp.concatenate([a, b[:, None]], axis=1)
    rows = jnp.arange(n)
    for k in range(n):
        p = k + jnp.argmax(jnp.abs(m[k:, k]))
        m = m[jnp.where(rows == k, p, jnp.where(rows == p, k, rows))]
        pivot_row = m[k] * (1.0 / m[k, k])
        m = (m - m[:, k, None] * pivot_row[None, :]).at[k].set(pivot_row)
    return m[:, n]


@jax.custom_jvp
def rms_norm(x):
    """√(Σ_i x_i² / n) over every element of the array `x` (0 for an empty one), summed in
    index order: the error norm of the step-size control (diffrax's default,
    `optimistix.rms_norm`, reduces with a dot). Its derivative is taken as 0 where the
    norm is 0 or infinite, as optimistix does."""
    x = jnp.ravel(jnp.asarray(x))
    if x.size == 0:
        return jnp.zeros((), dtype=x.dtype)
    return jnp.sqrt(total(x * x)) / math.sqrt(x.size)  # as lineax's rms_norm: two-norm / √n


@rms_norm.defjvp
def _rms_norm_jvp(primals, tangents):
    (x,), (tx,) = primals, tangents
    out = rms_norm(x)
    flat, tflat = jnp.ravel(x), jnp.ravel(tx)
    degenerate = (out == 0) | jnp.isinf(out)
    safe = jnp.where(degenerate, 1.0, out)
    t_out = dot(flat * (1.0 / (safe * max(flat.size, 1))), tflat)
    return out, jnp.where(degenerate, 0.0, t_out)


#: Primitives whose result a lane cannot rely on (module docstring): contractions and
#: float reductions, which XLA's CPU kernels sum in an order set by the batch, and `atan`,
#: whose vectorised and scalar code round differently.
UNORDERED = ("dot_general", "reduce_sum", "reduce_prod", "cumsum", "cumprod", "cumlogsumexp", "atan")


_ELEMENTWISE = {"add", "sub", "mul", "div", "neg", "sqrt", "rsqrt", "exp", "log", "abs", "max", "min", "pow",
                "integer_pow", "square", "convert_element_type", "copy", "expm1", "log1p", "sin", "cos", "select_n"}


def audit(fn, *args) -> list[str]:
    """Where the program of `fn(*args)` (traced, not run) does arithmetic a lane of a
    batch cannot reproduce alone: every primitive of `UNORDERED` on floats, and every
    division by a value broadcast from a lower rank, x / broadcast(w), which XLA rewrites
    as x · broadcast(1/w) in some programs and not in others. Returns one line per finding,
    "primitive at file:line" (empty: nothing found). Write w's reciprocal out instead,
    x · (1/w), and the contractions with the functions of this module."""
    closed = jax.make_jaxpr(fn)(*args)
    findings = []

    def where(eqn):
        frames = eqn.source_info.traceback.frames if eqn.source_info.traceback else []
        own = [f for f in frames if "jax/_src" not in f.file_name and Path(f.file_name) != Path(__file__)]
        return f"{own[0].file_name.rsplit('/', 1)[-1]}:{own[0].line_num}" if own else "?"

    def walk(jaxpr):
        low_rank = set()  # variables that are broadcasts of lower-rank values (or functions of those)
        for eqn in jaxpr.eqns:
            name = eqn.primitive.name
            floats = any(jnp.issubdtype(getattr(v.aval, "dtype", jnp.int32), jnp.floating) for v in eqn.invars
                         if hasattr(v, "aval"))
            if name in UNORDERED and floats:
                findings.append(f"{name} at {where(eqn)}")
            out = eqn.outvars[0].aval if eqn.outvars else None

            def spread(v):  # v enters this equation broadcast from fewer elements
                return not _is_literal(v) and (v in low_rank or v.aval.size < out.size)

            if name == "broadcast_in_dim" and eqn.invars[0].aval.size < out.size:
                low_rank.update(eqn.outvars)
            elif name in _ELEMENTWISE:
                variables = [v for v in eqn.invars if not _is_literal(v)]
                if variables and all(spread(v) for v in variables):
                    low_rank.update(eqn.outvars)
            if name == "div" and floats and spread(eqn.invars[1]) and not spread(eqn.invars[0]) \
                    and not _is_literal(eqn.invars[0]):
                findings.append(f"div by a broadcast at {where(eqn)}")
            for p in eqn.params.values():
                for sub in (p if isinstance(p, (list, tuple)) else (p,)):
                    inner = getattr(sub, "jaxpr", sub)
                    if hasattr(inner, "eqns"):
                        walk(inner)

    walk(closed.jaxpr)
    return findings


def _is_literal(v) -> bool:
    return type(v).__name__ == "Literal"
