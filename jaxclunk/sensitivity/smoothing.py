"""Sensitivities at a declared scale: the derivative of the expected metric under jitter.

After the brake release the meshes rattle: each bounce is a free flight of a few µm whose
length depends on the bounce before, an impact oscillator, and the clunk totals are a
chaotic function of the parameters (a change of turbine drag by a fraction of a per cent
can move them by a factor of several on the crest; the exact reference is as rough as the
smoothed model). A pointwise derivative of such a metric measures that roughness (on the
crest it can exceed the trend of a scan by orders of magnitude), not how the metric moves
when the design moves by an amount that matters.

So a sensitivity is declared at a scale. By default that is each parameter's tolerance band
(`jaxclunk.scenario.tolerances`: the range it really varies in, half-width hᵢ in its own
unit), jittered uniformly (or by a normal truncated to the band); at a relative scale σᵢ
(`Smoothing(scale=σ)`) the half-width is σᵢ |p₀ᵢ| and the jitter normal. The smoothed
metric is the expectation over the jitter, u the unit draws,

    joint (default at the bands):        m̄(p₀)  = E_u[ m(p₀ + h ∘ u) ],
    separate (default at a scale):       m̄ᵢ(p₀) = E_u[ m(p₀ + hᵢ u eᵢ) ],

and the sensitivity is gᵢ = ∂m̄/∂p₀ᵢ, the trend of m̄ across the band; its effect
Eᵢ = 2 hᵢ gᵢ [the metric's unit] is the change of the expected metric from one end of the
band to the other, by which `Sensitivity.ranked` orders the parameters. The
separate design jitters each parameter alone (K points of its own, n (K + 1) solves for n
parameters, the point itself once per parameter): its gᵢ is the trend of a 1-D scan,
whatever the other parameters do. The joint design jitters them together (K points shared
by all, K + 1 solves): n times fewer solves for the same K, but a parameter with a strongly
nonlinear effect then adds its share to every other parameter's residual (on the full crest
at 1 %, the brake release time, jittered by 45 ms, swamps the slope of the final drive's
first re-engagement velocity against the transmission lash, sign included), and gᵢ is that
of the joint expectation. Each of the K points has
its value m_k and, for the estimators that use it, its pointwise derivative (one
forward-mode tangent per lane, separate; n, joint):

- zeroth order (regression; the default): the least-squares fit m_k ≈ a + Σᵢ ĝᵢ x_k,i
  over the K points (x the offsets p − p₀; one slope per fit in the separate design). For
  a Gaussian jitter E[ξᵢ m]/(σᵢ p₀ᵢ) = gᵢ (Stein's identity), whatever the roughness; for a
  uniform one the slope is the least-squares trend over the band; in the
  joint design the regression on all n offsets removes each other parameter's linear share
  from the residual. Standard errors: the leverage-corrected sandwich (HC2, MacKinnon &
  White 1985) √[(XᵀX)⁻¹ Xᵀ diag(r_k²/(1−h_k)) X (XᵀX)⁻¹]ᵢᵢ, unbiased for noise of equal
  variance and robust where the residuals are curvature rather than noise (HC3's 1/(1−h)²
  overstates the error: the spread of the estimate over seeds comes out well below it).
  Needs K ≥ 4, and K ≥ n + 3 jointly. Its lanes carry no tangents, so each costs a fraction
  of a one-tangent lane, and they run as a sweep (`jaxclunk.sweeps.engine.sweep`, on every
  device).
- pathwise (first order): ĝ_PW = mean_k d_k, standard error s(d)/√K. Unbiased where m is
  differentiable and its derivative integrable; dominated by the roughness otherwise.
- blend: ĝ = α ĝ_PW + (1 − α) ĝ_ZO with α = v_ZO / (v_PW + v_ZO) the inverse-variance
  weight per parameter, and α = 0 where the two disagree by more than `z_reject`
  combined standard errors: the pathwise derivative is then biased (the chaos, or a jump
  it does not see) and left out. This is the α-order estimator of Suh et al., "Do
  differentiable simulators give better policy gradients?" (ICML 2022). Its standard
  error is the delete-one jackknife over the K samples, weight choice included.

The fit also gives the expected metric m̄ (its intercept, with its error) and the
metric's `roughness` at that scale, R = the residual standard deviation over the
standard deviation of the m_k: ≈ 0 where the metric is smooth over the jitter (the line
explains it), ≈ 1 where it is chaotic. The pointwise derivative is flagged `chaotic` where
R > 0.7 (the scans of `studies/roughness.py` class a metric chaotic from R ≥ 0.7), and,
with tangents, where the pathwise samples' spread exceeds 3 |ĝ| + 3 SE (the derivative
changes sign within the jitter) or the blend rejected the pathwise estimate. `resolved`
marks the sensitivities that differ from 0 jointly over the parameters of a point (Holm's
test): among many parameters some exceed 2 SE by chance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..metrics.names import CHAOTIC_ROUGHNESS
from ..scenario.tolerances import band_half_widths
from ..sweeps.ensemble import JITTER_DISTRIBUTIONS, jitter_noise

ESTIMATORS = ("zeroth_order", "blend", "pathwise")


DESIGNS = ("separate", "joint")


#: K of the separate design unless given: per parameter.
SEPARATE_SAMPLES = 16


#: The least K of the joint design unless given: the samples are shared by every
#: parameter, and `default_samples` raises it to 4 per parameter for long lists.
MIN_JOINT_SAMPLES = 64


def default_samples(design: str, n_params: int, at_bands: bool = False) -> int:
    """K when `Smoothing.samples` is None: 16 per parameter for the separate design;
    for the joint one max(64, 4 n) shared points at a relative scale (at least 3 residual
    degrees of freedom per parameter in its regression), max(64, 64 n) at the bands."""
    if design == "separate":
        return SEPARATE_SAMPLES
    if at_bands:
        return max(MIN_BAND_SAMPLES, BAND_SAMPLES_PER_PARAMETER * int(n_params))
    return max(MIN_JOINT_SAMPLES, 4 * int(n_params))


#: Per parameter, the shared samples of the joint design at the tolerance bands unless given:
#: K = max(`MIN_BAND_SAMPLES`, `BAND_SAMPLES_PER_PARAMETER` n). The clunk totals are chaotic
#: over the bands; at this K the effects of the parameters that matter stand out of the
#: noise (docs/methods/sensitivities.md has the measurement).
BAND_SAMPLES_PER_PARAMETER = 64
MIN_BAND_SAMPLES = 64


@dataclasses.dataclass(frozen=True)
class Smoothing:
    """A declared smoothing.

    `scale` None (the default): each parameter jittered over its tolerance band
    (`jaxclunk.scenario.tolerances`; `bands` {parameter: half-width h [its unit]} overrides
    or adds bands), with the `distribution` "uniform" on [p − h, p + h] or "normal" (σ =
    h/2, truncated to the band so every value is a valid one). A number, or {parameter: σ}
    with `default` for the others: a relative normal jitter p σ ξ, ξ ~ N(0, 1), as in
    the module docstring.

    `design` ("separate": each parameter jittered alone, K points of its own; "joint": all
    together, K points shared; None: joint at the bands, separate at a relative scale),
    `samples` K (None: `default_samples`; ≥ 2 for the pathwise estimator, ≥ 4 for the
    others, and ≥ n + 3 in the joint design), `estimator` one of `ESTIMATORS`, `seed` of
    the samples, and `z_reject`, the disagreement (in combined standard errors) past
    which the blend drops the pathwise estimate.

    Defaults: the tolerance bands, uniform, joint, K = max(64, 64 n), the zeroth-order
    estimator: a ranking of the crest's 54 banded parameters is 3457 plain solves of one batch."""

    scale: float | dict | None = None
    samples: int | None = None
    estimator: str = "zeroth_order"
    seed: int = 0
    default: float = 0.01
    z_reject: float = 3.0
    design: str | None = None
    distribution: str = "uniform"
    bands: dict | None = None

    def __post_init__(self):
        scales = [] if self.scale is None else self.scale.values() if isinstance(self.scale, dict) else [self.scale]
        for s in [*scales, self.default]:
            if isinstance(s, bool) or not isinstance(s, (int, float, np.floating)) or not (math.isfinite(s) and s > 0):
                raise ValueError(f"smoothing: scale must be None (the tolerance bands) or a positive finite "
                                 f"relative jitter, got {s!r}")
        if self.bands is not None:
            if self.scale is not None:
                raise ValueError("smoothing: bands apply at the tolerance bands (scale=None), not with a relative scale")
            for name, h in dict(self.bands).items():
                if isinstance(h, bool) or not isinstance(h, (int, float, np.floating)) or not (math.isfinite(h) and h > 0):
                    raise ValueError(f"smoothing: the band half-width of {name!r} must be a positive finite number "
                                     f"in its own unit, got {h!r}")
        if self.distribution not in JITTER_DISTRIBUTIONS:
            raise ValueError(f"smoothing: unknown distribution {self.distribution!r}; distributions: "
                             f"{', '.join(JITTER_DISTRIBUTIONS)}")
        if self.distribution != "uniform" and self.scale is not None:
            raise ValueError("smoothing: a relative scale is a normal jitter; the distribution applies to the bands")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"smoothing: unknown estimator {self.estimator!r}; estimators: {', '.join(ESTIMATORS)}")
        if self.design is None:
            object.__setattr__(self, "design", "joint" if self.scale is None else "separate")
        if self.design not in DESIGNS:
            raise ValueError(f"smoothing: unknown design {self.design!r}; designs: {', '.join(DESIGNS)}")
        if self.samples is not None:
            least = 2 if self.estimator == "pathwise" else 4
            if (isinstance(self.samples, bool) or not isinstance(self.samples, (int, np.integer))
                    or self.samples < least):
                raise ValueError(f"smoothing: samples must be None or an integer of at least {least} for the "
                                 f"{self.estimator} estimator, got {self.samples!r}")
        if not (isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool)):
            raise ValueError(f"smoothing: seed must be an integer, got {self.seed!r}")
        if not (isinstance(self.z_reject, (int, float)) and self.z_reject > 0):
            raise ValueError(f"smoothing: z_reject must be positive, got {self.z_reject!r}")

    @property
    def at_bands(self) -> bool:
        """Whether the jitter is over the tolerance bands (else a relative scale)."""
        return self.scale is None

    def half_widths(self, names, points) -> np.ndarray:
        """[n_points, n] the half-width of each parameter's jitter at each point [its unit]:
        its band (`bands`, else the scenario's tolerance table, a relative band taken at
        the point's value), or σ |p| at a relative scale."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if not self.at_bands:
            return np.array([self.scale_of(n) for n in names]) * np.abs(points)
        return band_half_widths(names, points, self.bands)

    @property
    def tangents(self) -> bool:
        """Whether the estimator needs the pointwise derivatives of every lane."""
        return self.estimator != "zeroth_order"

    def scale_of(self, name: str) -> float:
        """σ of parameter `name`."""
        if isinstance(self.scale, dict):
            return float(self.scale.get(name, self.default))
        return float(self.scale)

    def samples_for(self, n_params: int) -> int:
        """K for n parameters, checked: the joint design's regression on all n of them
        needs K ≥ n + 3 (n slopes, an intercept and two residual degrees of freedom)."""
        k = default_samples(self.design, n_params, self.at_bands) if self.samples is None else int(self.samples)
        if self.design == "joint" and self.estimator != "pathwise" and k < n_params + 3:
            raise ValueError(f"smoothing: samples must be at least n + 3 = {n_params + 3} for {n_params} "
                             f"parameters in the joint design with the {self.estimator} estimator (a regression "
                             f"on all of them), got {k}; use more samples, the separate design or the pathwise "
                             f"estimator")
        return k

    def dof(self, n_params: int) -> int:
        """Degrees of freedom of the standard errors: K − 1 (pathwise mean), K − 2 (a
        slope and an intercept per fit, separate), K − n − 1 (joint regression)."""
        k = self.samples_for(n_params)
        if self.estimator == "pathwise":
            return k - 1
        return k - 2 if self.design == "separate" else k - int(n_params) - 1

    def lanes(self, n_params: int) -> int:
        """The solves per point: n (K + 1) separate, K + 1 joint (the point itself included)."""
        k = self.samples_for(n_params) + 1
        return k * int(n_params) if self.design == "separate" else k

    def noise(self, n_params: int) -> np.ndarray:
        """The unit samples u, offsets in units of the half-width (`half_widths`): [K, n]
        for the joint design, [K, 1] for the separate one (the same K values for every
        parameter). At a relative scale u ~ N(0, 1); at the bands uniform on [−1, 1], or
        N(0, 1/4) truncated to [−1, 1] (`jitter_noise`)."""
        cols = int(n_params) if self.design == "joint" else 1
        shape = (self.samples_for(n_params), cols)
        if not self.at_bands:
            return np.random.default_rng(self.seed).standard_normal(shape)
        return jitter_noise(self.distribution, shape, self.seed)

    def to_json(self, n_params: int | None = None) -> dict:
        scale = ("tolerance bands" if self.scale is None else self.scale if isinstance(self.scale, dict)
                 else float(self.scale))
        samples = self.samples if n_params is None else self.samples_for(n_params)
        out = {"scale": scale, "samples": None if samples is None else int(samples), "estimator": self.estimator,
               "seed": int(self.seed), "design": self.design}
        if self.at_bands:
            out.update(distribution=self.distribution, bands=None if self.bands is None else dict(self.bands))
        return out



@dataclasses.dataclass(frozen=True)
class Estimate:
    """Estimates per point: [..., n_params] the reported `gradient` and its
    `standard_error`, the `pathwise` and `zeroth_order` estimates with theirs (NaN for
    the pathwise ones without tangents), the blend weight `alpha` of the pathwise one,
    `chaotic` flags of the pointwise derivative and the metric's `roughness` R at the
    scale (module docstring; per parameter in the separate design, the one R of all of
    them in the joint one); [...] the `expected` metric m̄ with its `expected_se`."""

    gradient: np.ndarray
    standard_error: np.ndarray
    pathwise: np.ndarray
    pathwise_se: np.ndarray
    zeroth_order: np.ndarray
    zeroth_order_se: np.ndarray
    alpha: np.ndarray
    chaotic: np.ndarray
    expected: np.ndarray
    expected_se: np.ndarray
    roughness: np.ndarray


#: Family-wise error rate of `resolved`.
FAMILY_ALPHA = 0.05


def resolved(gradient, standard_error, dof=None, alpha: float = FAMILY_ALPHA) -> np.ndarray:
    """Which sensitivities are resolved from 0 jointly over the last axis (the n
    parameters of a point): Holm's step-down test (Holm 1979) of the two-sided p-values
    of zᵢ = |gᵢ| / SEᵢ, from Student's t with `dof` degrees of freedom (the residual ones
    of the fit: with K = 16 samples the normal tail would call a z of 3.4 significant at
    1e-3 where t₁₄ gives 4e-3), or the normal where `dof` is None, at family-wise error
    rate `alpha`. Among many parameters some exceed 2 SE by chance (57 parameters: about
    three); a ranking of those is noise. A non-zero gradient with a standard error of 0
    (no scatter about the line) is resolved; a NaN gradient or error (a failed lane) never is."""
    from scipy.stats import norm, t

    g, se = np.asarray(gradient, dtype=float), np.asarray(standard_error, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(se > 0, np.abs(g) / se, np.where(g != 0, np.inf, 0.0))
    z = np.where(np.isnan(g) | np.isnan(se), np.nan, z)  # a failed estimate is never resolved
    z0 = np.nan_to_num(z, nan=0.0, posinf=np.inf)
    p = 2 * (norm.sf(z0) if dof is None else t.sf(z0, dof))
    n = p.shape[-1]
    order = np.argsort(p, axis=-1)
    sorted_p = np.take_along_axis(p, order, axis=-1)
    passes = np.cumprod(sorted_p <= alpha / (n - np.arange(n)), axis=-1).astype(bool)  # stop at the first failure
    out = np.zeros_like(passes)
    np.put_along_axis(out, order, passes, axis=-1)
    return out & ~np.isnan(z)  # z = ∞ (no scatter about a non-zero slope) is resolved


def _regression(x, m):
    """Least squares m ≈ a + x·g over the sample axis: x [..., K, n], m [..., K] →
    (g [..., n], its HC2 standard errors [..., n], a [...], its HC2 standard error [...],
    R [...] the residual over the total standard deviation)."""
    design = np.concatenate([np.ones_like(x[..., :1]), x], axis=-1)  # [..., K, n + 1]
    gram = np.swapaxes(design, -1, -2) @ design
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.linalg.inv(gram)
        coef = (inv @ (np.swapaxes(design, -1, -2) @ m[..., None]))[..., 0]
        resid = m - (design @ coef[..., None])[..., 0]
        leverage = np.einsum("...ki,...ij,...kj->...k", design, inv, design)
        w = resid**2 / np.maximum(1 - leverage, 1e-12)
        meat = np.swapaxes(design, -1, -2) @ (design * w[..., None])
        se = np.sqrt(np.maximum(np.diagonal(inv @ meat @ inv, axis1=-2, axis2=-1), 0))
        spread = m.std(axis=-1)
        roughness = np.where(spread > 0, resid.std(axis=-1) / spread, 0.0)
    return coef[..., 1:], se[..., 1:], coef[..., 0], se[..., 0], roughness


def _mean(d):
    """Mean over the sample axis of d [..., K, n] and its standard error."""
    return d.mean(axis=-2), d.std(axis=-2, ddof=1) / np.sqrt(d.shape[-2])


def _combine(estimator, z_reject, g_pw, se_pw, g_zo, se_zo):
    if estimator == "pathwise":
        return g_pw, np.ones_like(g_pw)
    if estimator == "zeroth_order":
        return g_zo, np.zeros_like(g_zo)
    v_pw, v_zo = se_pw**2, se_zo**2
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.where(v_pw + v_zo > 0, v_zo / (v_pw + v_zo), 0.5)
        agree = np.abs(g_pw - g_zo) <= z_reject * np.sqrt(v_pw + v_zo)
    alpha = np.where(agree | (v_pw + v_zo == 0), alpha, 0.0)
    return alpha * g_pw + (1 - alpha) * g_zo, alpha


def estimate(smoothing: Smoothing, x, values, derivatives=None) -> Estimate:
    """The estimates of the module docstring. Joint design: `x` [..., K, n] the parameter
    offsets p − p₀ of the K points, `values` [..., K] the metric m_k there and, for the
    pathwise and blend estimators, `derivatives` [..., K, n] its gradient. Separate
    design: `x`, `values` and `derivatives` [..., n, K], parameter i's own K points, its
    offsets and its derivative ∂m/∂pᵢ. NaN where a sample is not finite."""
    x, m = np.asarray(x, dtype=float), np.asarray(values, dtype=float)
    d = None if derivatives is None else np.asarray(derivatives, dtype=float)
    if smoothing.tangents and d is None:
        raise ValueError(f"smoothing: the {smoothing.estimator} estimator needs the derivatives at the samples")
    if smoothing.design == "joint":
        if x.ndim < 2 or m.shape != x.shape[:-1] or (d is not None and d.shape != x.shape):
            raise ValueError(f"smoothing: the joint design takes x and derivatives [..., K, n] and values "
                             f"[..., K], got {x.shape}, {m.shape} and {None if d is None else d.shape}")
        est = _estimate(smoothing, x, m, d)
        return dataclasses.replace(est, roughness=np.broadcast_to(est.roughness[..., None], est.gradient.shape).copy())
    if x.ndim < 2 or m.shape != x.shape or (d is not None and d.shape != x.shape):
        raise ValueError(f"smoothing: the separate design takes x, values and derivatives [..., n, K], got "
                         f"{x.shape}, {m.shape} and {None if d is None else d.shape}")
    est = _estimate(smoothing, x[..., None], m, None if d is None else d[..., None])  # n one-parameter fits
    one = {f.name: getattr(est, f.name)[..., 0] for f in dataclasses.fields(Estimate)
           if f.name not in ("expected", "expected_se", "roughness")}
    # the expected metric: each parameter's fit has its own; their mean (they share their ξ, so
    # its error is their mean error, not √n smaller)
    return Estimate(**one, expected=est.expected.mean(axis=-1), expected_se=est.expected_se.mean(axis=-1),
                    roughness=est.roughness)


def _estimate(smoothing: Smoothing, x, m, d) -> Estimate:
    """The joint-design estimates: x, d [..., K, n], m [..., K]; roughness [...]."""
    g_zo, se_zo, expected, expected_se, roughness = _regression(x, m)
    if d is None:
        g_pw = se_pw = np.full_like(g_zo, np.nan)
        spread = None
    else:
        g_pw, se_pw = _mean(d)
        spread = d.std(axis=-2, ddof=1)
    g, alpha = _combine(smoothing.estimator, smoothing.z_reject, g_pw, se_pw, g_zo, se_zo)
    if smoothing.estimator == "pathwise":
        se = se_pw
    elif smoothing.estimator == "zeroth_order":
        se = se_zo
    else:  # delete-one jackknife of the whole blend, weight choice included
        k = x.shape[-2]
        leave_out = np.array([np.delete(np.arange(k), i) for i in range(k)])  # [K, K − 1]
        xs, ms, ds = x[..., leave_out, :], m[..., leave_out], d[..., leave_out, :]
        loo, _ = _combine("blend", smoothing.z_reject, *_mean(ds), *_regression(xs, ms)[:2])
        se = np.sqrt((k - 1) / k * np.sum((loo - loo.mean(axis=-2, keepdims=True)) ** 2, axis=-2))
    chaotic = np.broadcast_to((roughness > CHAOTIC_ROUGHNESS)[..., None], g.shape)
    if spread is not None:
        chaotic = chaotic | (spread > 3 * np.abs(g) + 3 * se) | ((smoothing.estimator == "blend") & (alpha == 0))
    return Estimate(g, se, g_pw, se_pw, g_zo, se_zo, alpha, np.array(chaotic), expected, expected_se, roughness)
