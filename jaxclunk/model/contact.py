"""Contact laws of a lash element (the model, §4: docs/model.md#s4-backlash): the exact
piecewise law and its smoothing.

Deformation x [m] along the line of action, rate ẋ [m/s], total clearance δ [m],
stiffness k [N/m], damping c [N s/m]. The flanks touch when |x| > δ/2.

Exact law (per flank, never pulling):

    F = max(k (x − δ/2) + c ẋ, 0)    for x > δ/2   (positive, drive flank)
    F = min(k (x + δ/2) + c ẋ, 0)    for x < −δ/2  (negative, coast flank)
    F = 0                              otherwise.

Smoothed law at width ε [m]: with ξ = (x − δ/2)/ε, η = (−x − δ/2)/ε, σ the logistic
sigmoid and sp the softplus, the positive-flank force is

    F₊ = k ε σ(ξ) · sp( sp(ξ)/σ(ξ) + c ẋ / (k ε) ),

i.e. the raw force k ε sp(ξ) + c ẋ σ(ξ) (softplus dead zone, damping switched on by the
smoothed contact indicator σ(ξ)) passed through a softplus clip whose force scale
k ε σ(ξ) vanishes in the clearance, so the smoothed contact never pulls and carries no
force deep in the gap. The negative flank is the mirror image, F = F₊ − F₋. With c = 0
the dead zone of §4, k ε [sp(ξ) − sp(η)], passes through the clip too: the law lies above it
by at most 0.118 k ε (near the flank, ξ ≈ 0.5) and equals it deep in contact — a smooth
clip that never pulls cannot also be the identity on positive forces. As ε → 0 the law
tends to the exact one at O(k ε).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def softplus(z):
    return jnp.logaddexp(0.0, z)


def _sp_over_sigmoid(z):
    """sp(z)/σ(z), evaluated without 0/0 where both underflow (→ 1 as z → −∞)."""
    neg = z < 0
    u = jnp.exp(jnp.where(neg, z, 0.0))  # e^z for z < 0, safely 1 otherwise
    small = u < 1e-8
    u_safe = jnp.where(small, 1.0, u)
    ratio_neg = (1.0 + u) * jnp.where(small, 1.0 - 0.5 * u, jnp.log1p(u_safe) * (1.0 / u_safe))
    z_pos = jnp.where(neg, 1.0, z)
    ratio_pos = softplus(z_pos) * (1.0 + jnp.exp(-z_pos))
    return jnp.where(neg, ratio_neg, ratio_pos)


def smoothed_flank_force(z, rate, k, eps):
    """k ε σ(z) sp(sp(z)/σ(z) + rate), `rate` = ±c ẋ/(k ε): one smoothed flank [N]."""
    return k * eps * jax.nn.sigmoid(z) * softplus(_sp_over_sigmoid(z) + rate)


def smoothed_lash_force(x, xdot, k, c, lash, eps):
    """Smoothed backlash force F(x, ẋ) [N] (module docstring), element-wise over arrays.
    Both flanks are one stacked evaluation of `smoothed_flank_force`: one of each
    transcendental instead of two (each is a kernel of its own on the CPU)."""
    half = 0.5 * lash
    inv_eps = 1.0 / eps  # multiplied, not divided by: jaxclunk.solve.lanewise
    rate = c * xdot / (k * eps)
    z = jnp.stack(jnp.broadcast_arrays((x - half) * inv_eps, (-x - half) * inv_eps))
    r = jnp.stack(jnp.broadcast_arrays(rate, -rate))
    flanks = smoothed_flank_force(z, r, k, eps)
    return flanks[0] - flanks[1]


def contact_indicator(x, lash, eps):
    """Smoothed contact indicator s = σ(ξ) + σ(η) ∈ (0, 1): 1 in contact, 0 in the gap."""
    half = 0.5 * lash
    return jax.nn.sigmoid((x - half) / eps) + jax.nn.sigmoid((-x - half) / eps)


def contact_indicator_rate(x, xdot, lash, eps):
    """ds/dt = (σ'(ξ) − σ'(η)) ẋ / ε [1/s]; positive while the flanks close (onset)."""
    half = 0.5 * lash
    sp_ = jax.nn.sigmoid((x - half) / eps)
    sn = jax.nn.sigmoid((-x - half) / eps)
    return (sp_ * (1 - sp_) - sn * (1 - sn)) * xdot / eps


# --- exact law -----------------------------------------------------------------------
#: Contact modes of the exact law, per lash element.
GAP, POS_CONTACT, POS_CLIPPED, NEG_CONTACT, NEG_CLIPPED = 0, 1, 2, -1, -2


def exact_trial_force(x, xdot, k, c, lash):
    """k g(x) + c ẋ with the exact dead zone g: the force before the no-pull clip."""
    half = 0.5 * lash
    g = jnp.where(x > half, x - half, jnp.where(x < -half, x + half, 0.0))
    return k * g + c * xdot


def exact_lash_force(x, xdot, k, c, lash, mode):
    """Exact backlash force in a given contact `mode` [N].

    In POS_CONTACT the spring-dashpot pushes: F = k (x − δ/2) + c ẋ; in NEG_CONTACT
    F = k (x + δ/2) + c ẋ; in GAP and the clipped modes (|x| > δ/2 but the trial force
    would pull) F = 0. The event-driven reference switches `mode` at the roots of
    `exact_mode_guards`, so within a mode the force is smooth.
    """
    half = 0.5 * lash
    pos = k * (x - half) + c * xdot
    neg = k * (x + half) + c * xdot
    return jnp.where(mode == POS_CONTACT, pos, jnp.where(mode == NEG_CONTACT, neg, 0.0))


def exact_lash_force_stateless(x, xdot, k, c, lash):
    """The exact law written as a function of (x, ẋ) alone (§4), for checks."""
    half = 0.5 * lash
    pos = jnp.maximum(k * (x - half) + c * xdot, 0.0)
    neg = jnp.minimum(k * (x + half) + c * xdot, 0.0)
    return jnp.where(x > half, pos, jnp.where(x < -half, neg, 0.0))


def exact_mode_guards(x, xdot, k, c, lash, mode):
    """Two guard values [m] per lash element, positive while `mode` stays valid.

    Force guards are divided by k (a length: g + c ẋ / k), so every guard is a distance
    and an event root finder can use one absolute tolerance in metres.

    A guard crossing zero downward ends the mode:
    GAP:          (δ/2 − x → onset on the positive flank,  x + δ/2 → onset negative)
    POS_CONTACT:  (F → clip, +1 unused)
    POS_CLIPPED:  (x − δ/2 → back into the gap,  −F_trial → re-engage)
    and the mirror images for the negative flank.
    """
    half = 0.5 * lash
    f_pos = (x - half) + (c / k) * xdot
    f_neg = (x + half) + (c / k) * xdot
    one = jnp.ones_like(x)
    g1 = jnp.select(
        [mode == GAP, mode == POS_CONTACT, mode == POS_CLIPPED, mode == NEG_CONTACT],
        [half - x, f_pos, x - half, -f_neg],
        -x - half,  # NEG_CLIPPED
    )
    g2 = jnp.select(
        [mode == GAP, mode == POS_CONTACT, mode == POS_CLIPPED, mode == NEG_CONTACT],
        [x + half, one, -f_pos, one],
        f_neg,  # NEG_CLIPPED
    )
    return g1, g2


def next_mode(mode, guard: int, xdot):
    """The mode entered when guard `guard` (0 or 1) of `mode` crosses zero."""
    table = {
        (GAP, 0): POS_CONTACT,
        (GAP, 1): NEG_CONTACT,
        (POS_CONTACT, 0): POS_CLIPPED,
        (POS_CLIPPED, 0): GAP,
        (POS_CLIPPED, 1): POS_CONTACT,
        (NEG_CONTACT, 0): NEG_CLIPPED,
        (NEG_CLIPPED, 0): GAP,
        (NEG_CLIPPED, 1): NEG_CONTACT,
    }
    return table[(int(mode), int(guard))]


def initial_mode(x, xdot, k, c, lash) -> int:
    """The exact law's mode at a state (x, ẋ) (concrete values)."""
    half = 0.5 * float(lash)
    x, xdot = float(x), float(xdot)
    if x > half:
        return POS_CONTACT if k * (x - half) + c * xdot > 0 else POS_CLIPPED
    if x < -half:
        return NEG_CONTACT if k * (x + half) + c * xdot < 0 else NEG_CLIPPED
    return GAP
