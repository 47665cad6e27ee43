"""Sensitivities at a declared scale: the derivative of the expected metric under jitter.

After the brake release the meshes rattle: each bounce is a free flight of a few µm whose
length depends on the bounce before, an impact oscillator, and the clunk totals are a
chaotic function of the parameters (a 0.1 % change of turbine drag moves them by up to
3x on the crest; the exact reference is as rough as the smoothed model). A pointwise
derivative of such a metric measures that roughness (∂ peak velocity/∂D = −1536 where a
41-point scan gives a trend of −0.29 ± 0.08), not how the metric moves when the design
moves by an amount that matters.

So a sensitivity is declared at a scale. For parameter i at the point p₀ and a relative
scale σᵢ, the smoothed metric is the expectation over a jitter of that parameter alone,

    m̄ᵢ(p₀) = E_ξ[ m(p₀ + σᵢ p₀ᵢ ξ eᵢ) ],   ξ ~ N(0, 1),

and the sensitivity is gᵢ = ∂m̄ᵢ/∂p₀ᵢ: the trend a scan of pᵢ over about ±2σᵢ shows. It is
estimated from K samples ξ₁…ξ_K (the same for every parameter), all solved in one batch,
each with its value m_k and its pointwise derivative d_k = ∂m/∂pᵢ (one forward-mode
tangent per lane):

- pathwise (first order): ĝ_PW = mean_k d_k, standard error s(d)/√K. Unbiased where m is
  differentiable and its derivative integrable; dominated by the roughness otherwise.
- zeroth order (regression): the least-squares slope of m_k on xᵢ,k = p₀ᵢ σᵢ ξ_k,
  ĝ_ZO = Σ (x − x̄)(m − m̄) / Σ (x − x̄)², with the sandwich (HC1) standard error of the
  residuals (K ≥ 3). For a
  Gaussian jitter its expectation is E[ξ m]/(σᵢ p₀ᵢ) = gᵢ (Stein's identity) as K grows,
  whatever the roughness; its variance falls as 1/(K σ²).
- blend (default): ĝ = α ĝ_PW + (1 − α) ĝ_ZO with α = v_ZO / (v_PW + v_ZO) the
  inverse-variance weight, and α = 0 where the two disagree by more than `z_reject`
  combined standard errors: the pathwise derivative is then biased (the chaos, or a jump
  it does not see) and left out. This is the α-order estimator of Suh et al., "Do
  differentiable simulators give better policy gradients?" (ICML 2022). Its standard
  error is the delete-one jackknife over the K samples, weight choice included.

The pointwise derivative at p₀ stays available; it is flagged `chaotic` where the pathwise
samples' spread exceeds 3 |ĝ| + 3 SE (the derivative changes sign within the jitter) or
the pathwise estimate was rejected.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

ESTIMATORS = ("blend", "pathwise", "zeroth_order")


@dataclasses.dataclass(frozen=True)
class Smoothing:
    """A declared smoothing: relative jitter `scale` σ [-] (a number, or {parameter: σ}
    with `default` for the others), `samples` K ≥ 2 per parameter (≥ 3 for the zeroth-order
    and blend estimators), `estimator` one of `ESTIMATORS`, `seed` of the samples, and
    `z_reject`, the disagreement (in combined standard errors) past which the blend drops
    the pathwise estimate.

    Defaults: σ = 1 % and K = 16, so a sensitivity of 8 parameters is 8 x 17 lanes (16
    samples and the point itself) of one batched forward-mode solve."""

    scale: float | dict = 0.01
    samples: int = 16
    estimator: str = "blend"
    seed: int = 0
    default: float = 0.01
    z_reject: float = 3.0

    def __post_init__(self):
        scales = self.scale.values() if isinstance(self.scale, dict) else [self.scale]
        for s in [*scales, self.default]:
            if isinstance(s, bool) or not isinstance(s, (int, float, np.floating)) or not (math.isfinite(s) and s > 0):
                raise ValueError(f"smoothing: scale must be a positive finite relative jitter, got {s!r}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"smoothing: unknown estimator {self.estimator!r}; estimators: {', '.join(ESTIMATORS)}")
        least = 2 if self.estimator == "pathwise" else 3
        if isinstance(self.samples, bool) or not isinstance(self.samples, (int, np.integer)) or self.samples < least:
            raise ValueError(f"smoothing: samples must be an integer of at least {least} for the "
                             f"{self.estimator} estimator, got {self.samples!r}")
        if not (isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool)):
            raise ValueError(f"smoothing: seed must be an integer, got {self.seed!r}")
        if not (isinstance(self.z_reject, (int, float)) and self.z_reject > 0):
            raise ValueError(f"smoothing: z_reject must be positive, got {self.z_reject!r}")

    def scale_of(self, name: str) -> float:
        """σ of parameter `name`."""
        if isinstance(self.scale, dict):
            return float(self.scale.get(name, self.default))
        return float(self.scale)

    def noise(self) -> np.ndarray:
        """The K standard normal samples ξ_k (the same for every parameter)."""
        return np.random.default_rng(self.seed).standard_normal(int(self.samples))

    def to_json(self) -> dict:
        scale = self.scale if isinstance(self.scale, dict) else float(self.scale)
        return {"scale": scale, "samples": int(self.samples), "estimator": self.estimator, "seed": int(self.seed)}


@dataclasses.dataclass(frozen=True)
class Estimate:
    """Per-parameter estimates [n_params]: the reported `gradient` and its
    `standard_error`, the `pathwise` and `zeroth_order` estimates with theirs, the blend
    weight `alpha` of the pathwise one, `chaotic` flags of the pointwise derivative, and
    the `expected` metric m̄ᵢ (the mean over the samples) with its `expected_se`."""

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


def _slope(x, m):
    """Least-squares slopes over the last axis, with their heteroscedasticity-consistent
    (HC1 sandwich) standard errors √(K/(K−2) Σ x̃² r²) / Σ x̃²: the residuals of a chaotic
    metric are noise, those of a curved one are not, and the classical formula would
    understate the error there."""
    xc = x - x.mean(axis=-1, keepdims=True)
    mc = m - m.mean(axis=-1, keepdims=True)
    sxx = np.sum(xc**2, axis=-1)
    slope = np.sum(xc * mc, axis=-1) / sxx
    k = x.shape[-1]
    resid = mc - slope[..., None] * xc
    se = np.sqrt(k / max(k - 2, 1) * np.sum(xc**2 * resid**2, axis=-1)) / sxx
    return slope, se


def _mean(d):
    return d.mean(axis=-1), d.std(axis=-1, ddof=1) / np.sqrt(d.shape[-1])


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


def estimate(smoothing: Smoothing, x, values, derivatives) -> Estimate:
    """The estimates of the module docstring from K samples per parameter: `x`
    [n_params, K] the parameter offsets p − p₀, `values` m_k and `derivatives` ∂m/∂pᵢ at
    the samples (same shape). NaN where a sample is not finite."""
    x, m, d = (np.asarray(a, dtype=float) for a in (x, values, derivatives))
    g_pw, se_pw = _mean(d)
    g_zo, se_zo = _slope(x, m)
    g, alpha = _combine(smoothing.estimator, smoothing.z_reject, g_pw, se_pw, g_zo, se_zo)
    if smoothing.estimator == "pathwise":
        se = se_pw
    elif smoothing.estimator == "zeroth_order":
        se = se_zo
    else:  # delete-one jackknife of the whole blend, weight choice included
        k = x.shape[-1]
        leave_out = np.array([np.delete(np.arange(k), i) for i in range(k)])  # [K, K − 1]
        xs, ms, ds = (a[..., leave_out] for a in (x, m, d))
        loo, _ = _combine("blend", smoothing.z_reject, *_mean(ds), *_slope(xs, ms))
        se = np.sqrt((k - 1) / k * np.sum((loo - loo.mean(axis=-1, keepdims=True)) ** 2, axis=-1))
    spread = d.std(axis=-1, ddof=1)
    chaotic = (spread > 3 * np.abs(g) + 3 * se) | ((smoothing.estimator == "blend") & (alpha == 0))
    return Estimate(g, se, g_pw, se_pw, g_zo, se_zo, alpha, chaotic, *_mean(m))
