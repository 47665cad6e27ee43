"""The backlash contact laws of docs/model.md §4, checked pointwise against closed forms.

The smoothed law is evaluated on grids of (x, ẋ) covering both flanks, the clearance
and the no-pull (clipped) region, at the transmission mesh's parameters
(k = 5e8 N/m, c = 1000 N s/m, δ = 2 mm) unless said otherwise.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.model import contact
from jaxclunk.model.contact import GAP, NEG_CLIPPED, NEG_CONTACT, POS_CLIPPED, POS_CONTACT

K = 5e8  # N/m
C = 1000.0  # N s/m
LASH = 2e-3  # m
HALF = 0.5 * LASH
LN2 = np.log(2.0)

smoothed = jax.jit(jax.vmap(contact.smoothed_lash_force, in_axes=(0, 0, None, None, None, None)))
exact = jax.jit(jax.vmap(contact.exact_lash_force_stateless, in_axes=(0, 0, None, None, None)))
flank = jax.jit(contact.smoothed_flank_force)
dF = jax.jit(jax.grad(contact.smoothed_lash_force, argnums=(0, 1)))
F_scalar = jax.jit(contact.smoothed_lash_force)


def np_softplus(z):
    return np.logaddexp(0.0, z)


def x_grid(eps, span=60.0, n=1201):
    """Physical grid over ±(δ/2 + 50 µm) plus a fine grid ±`span` ε around each flank."""
    coarse = np.linspace(-HALF - 50e-6, HALF + 50e-6, 4001)
    fine = HALF + eps * np.linspace(-span, span, n)
    return np.unique(np.concatenate([coarse, fine, -fine, [0.0, HALF, -HALF]]))


def mesh(xs, vs):
    X, V = np.meshgrid(xs, vs, indexing="ij")
    return X.ravel(), V.ravel()


VELOCITIES = np.array([-100.0, -10.0, -1.0, -0.1, -1e-3, 0.0, 1e-3, 0.1, 1.0, 10.0, 100.0])


def phi(z):
    """The smoothed law's flank force at rest per k ε, read off the implementation."""
    return np.asarray(flank(jnp.asarray(z, dtype=float), 0.0, 1.0, 1.0))


@pytest.mark.parametrize("eps", [1e-6, 1e-7, 1e-8])
def test_undamped_law_is_within_0p12_k_eps_of_the_softplus_dead_zone(eps):
    """c = 0: the spec's dead zone k ε [sp(ξ) − sp(η)] passes through the never-pull
    softplus clip, F₊ = k ε σ(ξ) sp(sp(ξ)/σ(ξ)) ≥ k ε sp(ξ) (sp(u) ≥ u), so the law sits
    above the pure dead zone by at most 0.1182 k ε (at ξ ≈ 0.51) and by nothing deep in
    contact: both tend to the exact law at the same O(k ε) rate."""
    x, v = mesh(x_grid(eps), VELOCITIES)
    F = np.asarray(smoothed(jnp.asarray(x), jnp.asarray(v), K, 0.0, LASH, eps))
    xi, eta = (x - HALF) / eps, (-x - HALF) / eps
    dead_zone = K * eps * (np_softplus(xi) - np_softplus(eta))
    excess = np.sign(x) * (F - dead_zone) / (K * eps)
    assert excess.min() > -1e-9
    assert 0.11 < excess.max() < 0.1183
    deep = np.abs(xi) > 40
    deep &= np.abs(eta) > 40
    np.testing.assert_allclose(F[deep], dead_zone[deep], rtol=1e-12, atol=1e-9 * K * eps)


@pytest.mark.parametrize("eps", [1e-6, 1e-7, 1e-8])
def test_undamped_law_is_a_scaled_dead_zone(eps):
    """c = 0: F = k ε [φ(ξ) − φ(η)] for one fixed profile φ, independent of ẋ, with
    φ(z) → z deep in contact and φ(z) = O(e^z) in the gap: the law is k ε times a
    function of x/ε alone (what makes its error exactly linear in ε)."""
    x, v = mesh(x_grid(eps), VELOCITIES)
    F = np.asarray(smoothed(jnp.asarray(x), jnp.asarray(v), K, 0.0, LASH, eps))
    xi, eta = (x - HALF) / eps, (-x - HALF) / eps
    np.testing.assert_allclose(F, K * eps * (phi(xi) - phi(eta)), rtol=1e-12, atol=1e-300)
    z = np.array([-700.0, -40.0, -10.0, 0.0, 10.0, 40.0, 700.0])
    p = phi(z)
    assert np.all(p > 0) and np.all(np.diff(p) > 0)
    np.testing.assert_allclose(p[-2:], z[-2:], rtol=1e-15)
    assert np.all(p[:3] <= 1.32 * np.exp(z[:3]))  # sp(1) e^z: O(e^z) deep in the gap


def test_undamped_sup_error_is_linear_in_eps():
    """c = 0: sup_x |F_ε − F_exact| = k ε φ(0), attained on the flank, for every ε:
    exactly linear in ε over two decades, with ln 2 ≤ φ(0) ≤ 1 (ln 2 for the pure
    softplus dead zone)."""
    errors = {}
    for eps in (1e-6, 1e-7, 1e-8):
        x, v = mesh(x_grid(eps), np.array([0.0]))
        F = np.asarray(smoothed(jnp.asarray(x), jnp.asarray(v), K, 0.0, LASH, eps))
        Fe = np.asarray(exact(jnp.asarray(x), jnp.asarray(v), K, 0.0, LASH))
        err = np.abs(F - Fe)
        errors[eps] = err.max()
        assert abs(x[np.argmax(err)]) == pytest.approx(HALF, abs=1e-15)
        assert err.max() == pytest.approx(K * eps * float(phi(0.0)), rel=1e-9)
    assert LN2 <= float(phi(0.0)) <= 1.0
    assert errors[1e-6] / errors[1e-7] == pytest.approx(10.0, rel=1e-9)
    assert errors[1e-6] / errors[1e-8] == pytest.approx(100.0, rel=1e-9)


@pytest.mark.parametrize("c", [145.7, C])
def test_error_away_from_kinks_below_exponential_bound(c):
    """With damping, at distance ≥ d from every kink of the exact law (the flanks
    |x| = δ/2 and the clip surface k g + c ẋ = 0), |F_ε − F_exact| ≤ e^{−d/ε} (2 k ε + c |ẋ|)
    (k ε for the dead zone, k ε for the smoothed clip): the error falls at least
    linearly in ε (here much faster), over two decades."""
    d = 1e-6  # m
    xs = np.concatenate([np.linspace(-HALF - 20e-6, HALF + 20e-6, 8001), [0.0]])
    vs = np.concatenate([-np.logspace(-4, 1, 26), [0.0], np.logspace(-4, 1, 26)])
    x, v = mesh(xs, vs)
    g = np.where(x > HALF, x - HALF, np.where(x < -HALF, x + HALF, 0.0))
    clip_distance = np.where(np.abs(x) > HALF, np.abs(g + c * v / K), np.inf)
    away = (np.abs(np.abs(x) - HALF) >= d) & (clip_distance >= d)
    x, v = x[away], v[away]
    Fe = np.asarray(exact(jnp.asarray(x), jnp.asarray(v), K, c, LASH))
    max_err = []
    for eps in (1e-6, 1e-7, 1e-8):
        F = np.asarray(smoothed(jnp.asarray(x), jnp.asarray(v), K, c, LASH, eps))
        err = np.abs(F - Fe)
        bound = np.exp(-d / eps) * (2 * K * eps + c * np.abs(v)) + 1e-14 * np.abs(Fe)
        assert np.all(err <= bound), float(np.max(err / bound))
        max_err.append(err.max())
    assert max_err[0] > 1.0  # the check is not vacuous: ε = 1 µm is visibly smooth
    assert max_err[1] <= 0.1 * max_err[0]
    assert max_err[2] <= 0.1 * max_err[1]


def test_onset_takes_half_the_damping_jump():
    """On the flank, closing fast (c ẋ ≫ k ε), the exact law jumps from 0 to c ẋ; the
    smoothed law sits at the midpoint plus the dead-zone offset: k ε ln 2 + c ẋ / 2."""
    eps, v = 1e-7, 1.0
    F = float(contact.smoothed_lash_force(HALF, v, K, C, LASH, eps))
    assert F == pytest.approx(K * eps * LN2 + 0.5 * C * v, rel=1e-3)
    F_neg = float(contact.smoothed_lash_force(-HALF, -v, K, C, LASH, eps))
    assert F_neg == pytest.approx(-F, rel=1e-15)


@pytest.mark.parametrize("eps", [1e-6, 1e-7, 1e-8, 1e-10])
@pytest.mark.parametrize("c", [0.0, 145.7, C])
def test_never_pulls(eps, c):
    """The smoothed force has its flank's sign (F ≥ 0 for x ≥ 0, F ≤ 0 for x ≤ 0),
    including the clipped region where the flanks separate fast (large negative ẋ), and
    is odd: F(−x, −ẋ) = −F(x, ẋ)."""
    x, v = mesh(x_grid(eps), VELOCITIES)
    F = np.asarray(smoothed(jnp.asarray(x), jnp.asarray(v), K, c, LASH, eps))
    assert np.all(F[x >= 0] >= 0.0)
    assert np.all(F[x <= 0] <= 0.0)
    F_mirror = np.asarray(smoothed(jnp.asarray(-x), jnp.asarray(-v), K, c, LASH, eps))
    np.testing.assert_array_equal(F_mirror, -F)
    # in contact with a trial force k g + c ẋ that pulls by more than 20 k ε: F ≈ 0
    g = x - HALF
    clipped = (g > 0) & (K * g + c * v < -20 * K * eps)
    assert np.all(F[clipped] <= 1e-8 * K * eps)


def test_flank_force_nonnegative_at_extremes():
    z = jnp.array([-1e6, -800.0, -40.0, -1.0, 0.0, 1.0, 40.0, 800.0, 1e6])
    rate = jnp.array([-1e9, -1e3, -1.0, 0.0, 1.0, 1e3, 1e9])
    Z, R = jnp.meshgrid(z, rate, indexing="ij")
    F = np.asarray(flank(Z, R, K, 1e-7))
    assert np.all(np.isfinite(F)) and np.all(F >= 0.0)


EXTREME_X = np.array([-1.0, -HALF - 1e-3, -HALF - 1e-9, -HALF, -HALF + 1e-9, -1e-4, 0.0, 1e-4,
                      HALF - 1e-9, HALF, HALF + 1e-9, HALF + 1e-3, 1.0])
EXTREME_V = np.array([-1e3, -1.0, 0.0, 1.0, 1e3])


@pytest.mark.parametrize("eps", [1e-3, 1e-7, 1e-10])
def test_finite_values_and_gradients_everywhere(eps):
    """Deep in the gap, deep in contact, on the flanks, at ε = 1e-10 m: finite force and
    finite derivatives with respect to every argument."""
    x, v = mesh(EXTREME_X, EXTREME_V)
    F = np.asarray(smoothed(jnp.asarray(x), jnp.asarray(v), K, C, LASH, eps))
    assert np.all(np.isfinite(F))
    grad = jax.jit(jax.vmap(jax.grad(contact.smoothed_lash_force, argnums=(0, 1, 2, 3, 4, 5)),
                            in_axes=(0, 0, None, None, None, None)))
    for g in grad(jnp.asarray(x), jnp.asarray(v), K, C, LASH, eps):
        assert np.all(np.isfinite(np.asarray(g)))


def test_gradient_limits_and_finite_differences():
    """dF/dx → k and dF/dẋ → c in contact, → 0 in the gap and when clipped; the
    autodiff gradient matches central differences at the flank."""
    eps = 1e-7
    # deep in contact, pushing (x − δ/2 = 5 µm, ẋ = 1 mm/s)
    gx, gv = dF(HALF + 5e-6, 1e-3, K, C, LASH, eps)
    assert float(gx) == pytest.approx(K, rel=1e-12)
    assert float(gv) == pytest.approx(C, rel=1e-12)
    # deep in the gap
    gx, gv = dF(0.0, 1.0, K, C, LASH, eps)
    assert float(gx) == 0.0 and float(gv) == 0.0
    # clipped: 1 µm deflection, separating at 10 m/s (trial force −9500 N)
    gx, gv = dF(HALF + 1e-6, -10.0, K, C, LASH, eps)
    assert abs(float(gx)) < 1e-6 * K and abs(float(gv)) < 1e-6 * C
    # at the flank: autodiff vs central differences
    for x0, v0 in [(HALF, 0.01), (HALF + 2 * eps, -0.05), (-HALF - eps, 0.02)]:
        gx, gv = dF(x0, v0, K, C, LASH, eps)
        hx, hv = 1e-4 * eps, 1e-6 * abs(v0)
        fx = (F_scalar(x0 + hx, v0, K, C, LASH, eps) - F_scalar(x0 - hx, v0, K, C, LASH, eps)) / (2 * hx)
        fv = (F_scalar(x0, v0 + hv, K, C, LASH, eps) - F_scalar(x0, v0 - hv, K, C, LASH, eps)) / (2 * hv)
        assert float(gx) == pytest.approx(float(fx), rel=1e-5)
        assert float(gv) == pytest.approx(float(fv), rel=1e-5)


# --- exact law ----------------------------------------------------------------------------
def test_exact_law_values():
    cases = [
        # x, ẋ, expected F
        (0.0, 1.0, 0.0),  # gap
        (HALF + 1e-6, 0.0, 500.0),  # drive flank, spring only
        (HALF + 1e-6, 0.2, 700.0),  # closing: spring + damper
        (HALF + 1e-6, -0.6, 0.0),  # separating fast: trial −100 N, clipped
        (-HALF - 2e-6, 0.0, -1000.0),  # coast flank
        (-HALF - 2e-6, 1.5, 0.0),  # coast flank, clipped (trial +500 N)
        (-HALF - 2e-6, -0.1, -1100.0),
    ]
    for x, v, F in cases:
        assert float(contact.exact_lash_force_stateless(x, v, K, C, LASH)) == pytest.approx(F, rel=1e-9, abs=1e-9)


def test_exact_modes_guards_and_forces_agree():
    """At random states: the mode of `initial_mode` has both guards positive, its
    mode-wise force equals the stateless exact law, and every guard crossing leads to a
    mode whose guards admit the state just beyond the crossing."""
    rng = np.random.default_rng(0)
    x = rng.choice([-HALF, HALF], 400) + rng.uniform(-5e-6, 5e-6, 400)
    x[:50] = rng.uniform(-HALF, HALF, 50)
    v = rng.normal(0.0, 1.0, 400)
    modes = np.array([contact.initial_mode(xi, vi, K, C, LASH) for xi, vi in zip(x, v)])
    assert set(modes) == {GAP, POS_CONTACT, POS_CLIPPED, NEG_CONTACT, NEG_CLIPPED}
    guards = jax.jit(jax.vmap(contact.exact_mode_guards, in_axes=(0, 0, None, None, None, 0)))
    g1, g2 = guards(jnp.asarray(x), jnp.asarray(v), K, C, LASH, jnp.asarray(modes))
    assert np.all(np.asarray(g1) > 0) and np.all(np.asarray(g2) > 0)
    force = jax.jit(jax.vmap(contact.exact_lash_force, in_axes=(0, 0, None, None, None, 0)))
    F = np.asarray(force(jnp.asarray(x), jnp.asarray(v), K, C, LASH, jnp.asarray(modes)))
    np.testing.assert_array_equal(F, np.asarray(exact(jnp.asarray(x), jnp.asarray(v), K, C, LASH)))
    # mode transitions
    assert contact.next_mode(GAP, 0, None) == POS_CONTACT
    assert contact.next_mode(GAP, 1, None) == NEG_CONTACT
    assert contact.next_mode(POS_CONTACT, 0, None) == POS_CLIPPED
    assert contact.next_mode(POS_CLIPPED, 0, None) == GAP
    assert contact.next_mode(POS_CLIPPED, 1, None) == POS_CONTACT
    assert contact.next_mode(NEG_CONTACT, 0, None) == NEG_CLIPPED
    assert contact.next_mode(NEG_CLIPPED, 0, None) == GAP
    assert contact.next_mode(NEG_CLIPPED, 1, None) == NEG_CONTACT


def test_contact_indicator_limits():
    eps = 1e-7
    s = contact.contact_indicator(jnp.array([0.0, HALF - 1e-5, HALF, HALF + 1e-5, -HALF - 1e-5]), LASH, eps)
    np.testing.assert_allclose(np.asarray(s), [0.0, 0.0, 0.5, 1.0, 1.0], atol=1e-30)
    # ds/dt > 0 while closing on either flank, < 0 while opening
    assert float(contact.contact_indicator_rate(HALF, 0.1, LASH, eps)) == pytest.approx(0.25 * 0.1 / eps)
    assert float(contact.contact_indicator_rate(-HALF, -0.1, LASH, eps)) == pytest.approx(0.25 * 0.1 / eps)
    assert float(contact.contact_indicator_rate(HALF, -0.1, LASH, eps)) < 0
