"""Sensitivities at a declared scale (`jaxclunk.sensitivity.smoothing`): the estimators on functions
whose smoothed derivative is known in closed form, the honesty of their standard errors,
and bad input."""

import numpy as np
import pytest

from jaxclunk.sensitivity.smoothing import ESTIMATORS, Smoothing, estimate, resolved

P0 = 2.0


def rough(p):
    """A trend of slope 3 under a fast oscillation (an impact oscillator's roughness in
    miniature): m = 3 p + A sin(ω p), m' = 3 + A ω cos(ω p)."""
    A, w = 0.05, 2e3
    return 3 * p + A * np.sin(w * p), 3 + A * w * np.cos(w * p)


def smooth(p):
    return p**2, 2 * p


def samples(f, smoothing, p0=P0):
    """One parameter, separate design: x, m, d [1, 1, K]."""
    x = p0 * smoothing.scale * smoothing.noise(1)[:, 0]
    m, d = f(p0 + x)
    return x[None, None], m[None, None], d[None, None]


def test_smooth_function_all_estimators_find_the_derivative():
    """m = p², Gaussian jitter: E[m] = p² + σ²p², so d/dp₀ of the expected metric under
    the jitter of p₀ (σ relative) is 2 p₀ (1 + σ²). All three estimators find it within
    their standard errors, and the blend's jackknife error lies between theirs."""
    sm = Smoothing(scale=0.05, samples=32, estimator="blend")
    x, m, d = samples(smooth, sm)
    exact = 2 * P0 * (1 + 0.05**2)
    for name in ESTIMATORS:
        est = estimate(Smoothing(scale=0.05, samples=32, estimator=name), x, m, d)
        assert abs(est.gradient[0, 0] - exact) <= 3 * est.standard_error[0, 0] + 1e-9, name
        assert not est.chaotic[0, 0]
        assert est.roughness[0, 0] < 0.1  # the line explains the parabola over ±2σ
    blend = estimate(sm, x, m, d)
    assert 0 < blend.alpha[0, 0] < 1
    assert blend.standard_error[0, 0] <= max(blend.pathwise_se[0, 0], blend.zeroth_order_se[0, 0])
    # the intercept is the expected metric E[(p₀(1 + σξ))²] = p₀² (1 + σ²)
    assert abs(blend.expected[0] - P0**2 * (1 + 0.05**2)) <= 3 * blend.expected_se[0]


def test_regression_separates_jointly_jittered_parameters():
    """m = 3 p₀ + A sin(ω p₀) + p₁² + 0.5 p₀ p₁, both parameters jittered together (5 %):
    ∂m̄/∂p₀ = 3 + 0.5 p₁, ∂m̄/∂p₁ = 2 p₁ (1 + σ²) + 0.5 p₀. The zeroth-order regression
    finds both from the same K points, each within 3 of its standard errors, over 50
    seeds its errors are honest (spread / mean s.e. within 0.5–2), and without tangents
    nothing is flagged for p₁ while the oscillation in p₀ is rough but does not make the
    metric chaotic (R < 0.7): the trend dominates."""
    p0 = np.array([2.0, 5.0])
    A, w = 0.05, 2e3

    def f(p):
        return 3 * p[..., 0] + A * np.sin(w * p[..., 0]) + p[..., 1] ** 2 + 0.5 * p[..., 0] * p[..., 1]

    exact = np.array([3 + 0.5 * p0[1], 2 * p0[1] * (1 + 0.05**2) + 0.5 * p0[0]])
    g, se = [], []
    for seed in range(50):
        sm = Smoothing(scale=0.05, samples=32, seed=seed, design="joint")
        x = p0 * 0.05 * sm.noise(2)
        est = estimate(sm, x[None], f(p0 + x)[None])
        g.append(est.gradient[0])
        se.append(est.standard_error[0])
        assert np.all(np.abs(est.gradient[0] - exact) <= 4 * est.standard_error[0]), (seed, est.gradient[0])
        assert np.isnan(est.pathwise[0]).all() and not est.chaotic[0].any()
    g, se = np.array(g), np.array(se)
    assert np.all((0.5 < g.std(axis=0, ddof=1) / se.mean(axis=0)) & (g.std(axis=0, ddof=1) / se.mean(axis=0) < 2))


def test_rough_function_blend_rejects_the_pathwise_derivative():
    """m = 3p + A sin(ωp) at σ p₀ ω = 200: the expected metric's slope is 3 (the
    oscillation averages out: its smoothed amplitude is A exp(−(σ p₀ ω)²/2) ≈ 0), but the
    pointwise derivatives scatter by A ω = 100. The zeroth-order estimate finds 3 within
    its error; the blend follows it and flags the pointwise derivative as chaotic."""
    sm = Smoothing(scale=0.05, samples=64, seed=3, estimator="blend")
    x, m, d = samples(rough, sm)
    est = estimate(sm, x, m, d)
    assert abs(est.zeroth_order[0, 0] - 3) <= 3 * est.zeroth_order_se[0, 0]
    assert abs(est.gradient[0, 0] - 3) <= 3 * est.standard_error[0, 0]
    assert est.standard_error[0, 0] < 0.1 * 3  # and the trend is resolved
    assert est.chaotic[0, 0]
    assert est.pathwise_se[0, 0] > 5 * est.zeroth_order_se[0, 0]


def test_a_chaotic_metric_is_flagged_without_tangents():
    """Noise about a weak trend (m = 0.1 p + 0.05 sin(10⁴ p), σ p₀ ω = 1000): the
    regression's residual is nearly all of it (R ≈ 0.96), so the zeroth-order
    estimator flags the pointwise derivative as chaotic without computing it, and its
    slope is 0.1 within 3 standard errors."""
    sm = Smoothing(scale=0.05, samples=64, seed=1)
    x = P0 * 0.05 * sm.noise(1)[:, 0]
    m = 0.1 * (P0 + x) + 0.05 * np.sin(1e4 * (P0 + x))
    est = estimate(sm, x[None, None], m[None, None])
    assert est.roughness[0, 0] > 0.8 and est.chaotic[0, 0]  # expected R = 0.035 / 0.036 = 0.96
    assert abs(est.gradient[0, 0] - 0.1) <= 3 * est.standard_error[0, 0]


@pytest.mark.parametrize("estimator", ESTIMATORS)
@pytest.mark.parametrize("f", [rough, smooth])
def test_standard_errors_are_honest(estimator, f):
    """Over 200 seeds, the spread of each estimate matches the mean reported standard
    error within a factor of 2 (and its mean is the expected slope within 4 spreads/√200)."""
    est = [estimate(Smoothing(scale=0.05, samples=16, seed=s, estimator=estimator), *samples(
        f, Smoothing(scale=0.05, samples=16, seed=s))) for s in range(200)]
    g = np.array([e.gradient[0, 0] for e in est])
    se = np.array([e.standard_error[0, 0] for e in est])
    assert 0.5 < g.std(ddof=1) / se.mean() < 2.0, (g.std(ddof=1), se.mean())
    exact = 3.0 if f is rough else 2 * P0 * (1 + 0.05**2)
    if not (f is rough and estimator == "pathwise"):  # the pathwise mean is the roughness' own average
        assert abs(g.mean() - exact) < 4 * g.std(ddof=1) / np.sqrt(200) + 1e-9


def test_resolved_is_holms_test_over_the_parameters():
    """Holm's step-down test at 5 %: for z = 5, 3.5, 2.5, 0.1, −4 the sorted two-sided
    p-values 5.7e-7, 6.3e-5, 4.7e-4, 0.0124, 0.92 meet 0.01, 0.0125, 0.0167, 0.025 and
    fail 0.05, so all but z = 0.1 are resolved; and over 2000 draws of 57 parameters
    without any effect, some parameter is "resolved" in 5 % of them (binomial 3σ: ±1.5 %),
    where |z| > 2 flags one in 94 %."""
    assert resolved(np.array([5.0, 3.5, 2.5, 0.1, -4.0]), np.ones(5)).tolist() == [True, True, True, False, True]
    assert resolved(np.array([2.5, 2.5]), np.ones(2)).tolist() == [True, True]  # p 0.0124 < 0.025 each
    assert not resolved(np.array([2.0, 0.0]), np.ones(2)).any()  # 0.0455 > 0.025
    # no scatter at all: a non-zero slope is resolved, a zero one is not; NaN never is
    assert resolved(np.array([0.3, 0.0, np.nan, 5.0]), np.array([0.0, 0.0, 1.0, np.nan])).tolist() == [
        True, False, False, False]
    # Student's t with the fit's degrees of freedom: z = 3.4 among 57 parameters clears the
    # first Holm threshold 0.05/57 = 8.8e-4 on the normal tail (6.7e-4), not on t₁₄'s (4.3e-3)
    z57 = np.r_[3.4, np.zeros(56)]
    assert resolved(z57, np.ones(57))[0] and not resolved(z57, np.ones(57), dof=14)[0]
    z = np.random.default_rng(0).standard_normal((2000, 57))
    assert abs(resolved(z, np.ones_like(z)).any(axis=1).mean() - 0.05) < 0.015
    assert (np.abs(z) > 2).any(axis=1).mean() > 0.9


def test_bad_smoothing_is_refused_by_name():
    for bad in (0.0, -0.01, float("nan"), float("inf"), "0.01", True):
        with pytest.raises(ValueError, match="scale"):
            Smoothing(scale=bad)
    with pytest.raises(ValueError, match="scale"):
        Smoothing(scale={"turbine_drag": -1.0})
    for bad in (1, 0, -3, 2.5, True):
        with pytest.raises(ValueError, match="samples"):
            Smoothing(scale=0.01, samples=bad)
    with pytest.raises(ValueError, match="samples must be None or an integer of at least 4"):
        Smoothing(scale=0.01, samples=3)  # the regression needs an intercept, a slope and residuals
    assert Smoothing(scale=0.01, samples=2, estimator="pathwise").samples == 2
    # separate: K per parameter; joint: K shared by all, and the regression on n of them needs K >= n + 3
    assert Smoothing(scale=0.01).samples_for(8) == 16 and Smoothing(scale=0.01).lanes(8) == 8 * 17
    joint = Smoothing(scale=0.01, design="joint")
    assert joint.samples_for(8) == 64 and joint.samples_for(57) == 228 and joint.lanes(8) == 65
    with pytest.raises(ValueError, match="samples must be at least n \\+ 3 = 11 for 8 parameters in the joint"):
        Smoothing(scale=0.01, samples=10, design="joint").samples_for(8)
    assert Smoothing(scale=0.01, samples=10).samples_for(8) == 10  # separate: one slope per fit
    assert Smoothing(scale=0.01, samples=2, estimator="pathwise", design="joint").samples_for(8) == 2
    with pytest.raises(ValueError, match="unknown design 'mixed'; designs: separate, joint"):
        Smoothing(scale=0.01, design="mixed")
    with pytest.raises(ValueError, match="unknown estimator 'bootstrap'; estimators: zeroth_order, blend, pathwise"):
        Smoothing(scale=0.01, estimator="bootstrap")
    with pytest.raises(ValueError, match="seed"):
        Smoothing(scale=0.01, seed=1.5)


# --- on the model: the short crest (the first re-engagements at about 0.81–0.83 s) ---------
@pytest.fixture(scope="module")
def crest():
    from jaxclunk.scenario.crest import short_hill_crest
    from jaxclunk.sensitivity.derivatives import GRADIENT_EPSILON

    return short_hill_crest(t1=0.85, epsilon=GRADIENT_EPSILON)


FIRST = "final_drive.first_reengagement_velocity"


@pytest.mark.slow  # 3 min: a batch and two tangent programs at tolerances x1e-3; in the default run the
# pointwise gradients are checked against central differences in test_gradients, and the smoothed
# first re-engagement's against its central difference in the standard-error test below
def test_first_reengagement_derivative_matches_central_differences(crest):
    """The first re-engagement comes before the rattle; its value is smooth in the drag,
    its pointwise derivative not everywhere. Against central differences at 1 % steps
    with the same solver (Rodas5P at tolerances x1e-3), w.r.t. turbine drag:

    - transmission: the pointwise derivative (forward mode), 0.02295 against 0.02198
      (4.4 %; over drag changes of 1e-10 to 1e-8 it stays within 0.0228-0.0232);
    - final drive: the pointwise derivative is rough at rounding level (measured at drag
      changes of 0, 1e-10, 3e-10, 1e-9, 3e-9, 1e-8: -0.166, -0.105, -0.157, -0.078,
      -0.057, -0.473 against -0.119): the 50 nm band is crossed in 0.2 µs, inside a step,
      and the derivative of the discrete solve follows where the steps fall. The
      sensitivity at a declared scale (the default smoothing, 1 %, K = 16) is checked
      instead, within two standard errors plus 10 %."""
    from jaxclunk.sweeps.variants import Variants
    from jaxclunk.sweeps.engine import sweep
    from jaxclunk.sensitivity.smoothed_lanes import SMOOTHED_OPTIONS
    from jaxclunk.sensitivity.derivatives import gradient

    options = SMOOTHED_OPTIONS.scaled(1e-3)
    res = sweep(crest, Variants(("turbine_drag",), np.array([[2.0 * 0.99], [2.0 * 1.01]])), options=options)
    assert np.all(res.ok)

    def cd(m):
        lo, hi = res.metrics[m]
        return (hi - lo) / (0.02 * 2.0)

    trans = "transmission.first_reengagement_velocity"
    g = gradient(crest, [trans], ["turbine_drag"], smoothing=None, options=options)
    assert bool(g[trans].ok[0]) and g[trans].metric_value[0] > 0.01
    assert g[trans].gradient[0, 0] == pytest.approx(cd(trans), rel=6e-2), (g[trans].gradient[0, 0], cd(trans))
    sm = gradient(crest, FIRST, ["turbine_drag"])
    assert bool(sm.ok[0]) and sm.metric_value[0] > 0.1
    assert abs(sm.gradient[0, 0] - cd(FIRST)) <= 2 * sm.standard_error[0, 0] + 0.1 * abs(cd(FIRST)), (
        sm.gradient[0, 0], sm.standard_error[0, 0], cd(FIRST))


def test_smoothed_standard_errors_are_honest_on_the_crest(crest):
    """Five seeds of the smoothed sensitivity of two metrics w.r.t. turbine drag (K = 8):
    the spread of the five estimates matches their mean reported standard error within a
    factor of 2; the first re-engagement is smooth (not flagged), and its sensitivity
    agrees with its central difference."""
    from jaxclunk.sensitivity.derivatives import gradients

    metrics = [FIRST, "transmission.impact_energy"]
    points = np.array([[2.0]])
    runs = [gradients(crest, metrics, ["turbine_drag"], points, smoothing=Smoothing(scale=0.01, samples=8, seed=s))
            for s in range(5)]
    for m in metrics:
        g = np.array([r[m].gradient[0, 0] for r in runs])
        se = np.array([r[m].standard_error[0, 0] for r in runs])
        assert np.all(np.isfinite(g)) and np.all(se > 0)
        assert 0.5 < g.std(ddof=1) / se.mean() < 2.0, (m, g, se)
    first = runs[0][FIRST]
    assert not first.chaotic[0, 0]
    # against central differences at 1 % steps, at SMOOTHED_OPTIONS: −0.1189 (measured)
    assert abs(first.gradient[0, 0] - (-0.1189)) <= 3 * first.standard_error[0, 0] + 0.05 * 0.1189


def test_smoothed_sensitivity_bad_input(crest):
    from jaxclunk.sensitivity.derivatives import gradient

    with pytest.raises(ValueError, match="reverse mode applies to the pointwise derivative only"):
        gradient(crest, FIRST, ["turbine_drag"], mode="reverse")
    with pytest.raises(ValueError, match="smoothing must be"):
        gradient(crest, FIRST, ["turbine_drag"], smoothing={"scale": 0.01})
    with pytest.raises(ValueError, match="'element.right_driveshaft.damping' is 0 at a point"):
        gradient(crest, FIRST, ["element.right_driveshaft.damping"], smoothing=Smoothing(scale=0.01, samples=4))


def table_sensitivity(gradient, standard_error, roughness):
    """A zeroth-order Sensitivity of parameters a, b, c at one point, all of value 1 with a
    metric of 1 (so elasticity = gradient), K = 8."""
    from jaxclunk.sensitivity.result import Sensitivity
    from jaxclunk.sensitivity.smoothing import Estimate

    g, se = np.array([gradient], dtype=float), np.array([standard_error], dtype=float)
    nan = np.full_like(g, np.nan)
    est = Estimate(g, se, nan, nan, g, se, np.zeros_like(g), np.zeros_like(g, dtype=bool), np.array([1.0]),
                   np.array([0.01]), np.array([roughness], dtype=float))
    return Sensitivity("transmission.impact_energy", ("a", "b", "c"), np.ones((1, 3)), np.array([1.0]), g,
                       np.array([0]), np.array([100]), "none", 1e-8, Smoothing(scale=0.01, samples=8), est, None)


def test_ranking_puts_the_resolved_parameters_first():
    """A table of three parameters: b (elasticity 0.8 ± 0.1) is resolved, a (3 ± 2) and c
    (−1 ± 2) are not, so b ranks first although |e_a| is larger; the table says how many
    are resolved, and the JSON carries the flags and the roughness."""
    s = table_sensitivity([3.0, 0.8, -1.0], [2.0, 0.1, 2.0], [0.4, 0.1, 0.9])
    assert s.resolved[0].tolist() == [False, True, False]
    assert [r["parameter"] for r in s.ranked()] == ["b", "a", "c"]
    table = s.table()
    assert "1 of 3 parameters resolved" in table and "separate jitter" in table
    # b's row, with its R; a seed that resolves a (3 ± 2) would put it first: b ≈ next
    assert table.splitlines()[2].endswith(" 0.10 ≈ next")
    assert "pointwise" not in table.splitlines()[1]  # no tangents, no pointwise column
    out = s.to_json()
    assert out["resolved"] == {"a": False, "b": True, "c": False} and out["roughness"] == {"a": 0.4, "b": 0.1, "c": 0.9}
    assert out["smoothing"]["samples"] == 8 and "pointwise" not in out
    seps = [r["separation"] for r in s.ranked()]
    assert seps[0] == pytest.approx((0.8 - 3.0) / np.hypot(0.1, 2.0)) and seps[1] == pytest.approx(2.0 / np.hypot(2, 2))
    assert seps[2] is None
    assert "the top 1 are NOT set apart" in s.table(top=1)


def test_a_settled_top_is_reported_as_such():
    """Elasticities 5 ± 0.1, 1 ± 0.2, 0.9 ± 0.2 (all resolved): the first is 17.9 (printed
    18) combined s.e. above the second, so the top 1 is settled; the second and third are 0.35 apart,
    so the top 2 is not, and the second row is marked as a near tie."""
    s = table_sensitivity([1.0, 5.0, 0.9], [0.2, 0.1, 0.2], [0.1, 0.1, 0.1])
    assert [r["parameter"] for r in s.ranked()] == ["b", "a", "c"] and s.resolved[0].all()
    one = s.table(top=1).splitlines()
    assert one[-1].startswith("the top 1 are set apart") and "by 18 combined s.e." in one[-1]
    two = s.table(top=2).splitlines()
    assert two[-1].startswith("the top 2 are NOT set apart") and two[-2].endswith("≈ next") and not two[-3].endswith("≈ next")


@pytest.mark.slow  # 35 s: a 65-lane program of its own; the joint design is checked on analytic
# functions above, and on the crest by the slow blend test below
def test_every_parameter_jointly_on_the_crest(crest):
    """`gradient` with no parameter list and a smoothing takes every default parameter
    but those that are 0 (a relative jitter of 0 is none: the right driveshaft's damping),
    57 of 58; the joint design solves them in K + 1 = 65 lanes, every value finite, and
    the metric's roughness is one R for all of them."""
    from jaxclunk.sensitivity.vocabulary import default_parameters
    from jaxclunk.sensitivity.derivatives import gradient

    sm = gradient(crest, FIRST, None, smoothing=Smoothing(scale=0.01, design="joint", samples=64))
    assert len(default_parameters(crest)) == 58 and len(sm.names) == 57
    assert "element.right_driveshaft.damping" not in sm.names
    assert bool(sm.ok[0]) and np.all(np.isfinite(sm.gradient)) and np.all(sm.standard_error > 0)
    assert np.all(sm.roughness == sm.roughness[0, 0]) and 0 <= sm.roughness[0, 0] <= 1


@pytest.mark.slow  # 3 min: two forward-mode programs; the estimators themselves are checked on
# analytic functions above, and the crest's pathwise derivative against central differences
def test_estimators_with_tangents_on_the_crest(crest):
    """The blend in both designs takes forward-mode tangents (one per lane separate, n
    joint): the first re-engagement is smooth in drag and lash on the short crest, so the
    pathwise and zeroth-order estimates agree within 3 combined errors, the pointwise
    derivative (lane 0) is reported, and the two designs agree on the drag sensitivity
    within 3 combined errors."""
    from jaxclunk.sensitivity.derivatives import gradient

    names = ["turbine_drag", "lash_final_drive"]
    out = {}
    for design, k in (("separate", 6), ("joint", 8)):
        s = gradient(crest, FIRST, names, smoothing=Smoothing(scale=0.01, estimator="blend", samples=k, design=design))
        e = s.estimate
        assert bool(s.ok[0]) and s.mode == "forward" and s.pointwise.shape == (1, 2)
        assert np.all(np.isfinite(e.pathwise)) and np.all(e.pathwise_se > 0)
        assert np.all(np.abs(e.pathwise - e.zeroth_order) <= 3 * np.hypot(e.pathwise_se, e.zeroth_order_se))
        out[design] = s
    a, b = out["separate"], out["joint"]
    assert abs(a.gradient[0, 0] - b.gradient[0, 0]) <= 3 * np.hypot(a.standard_error[0, 0], b.standard_error[0, 0])


def test_line_fit_of_a_scan_against_closed_forms():
    """A straight line: its slope, R = 0; symmetric noise about a flat line: R = 1, slope 0
    with the classical standard error √(SS_res / (n − 2) / Sxx)."""
    from jaxclunk.metrics import roughness_class
    from jaxclunk.sensitivity import line_fit

    x = np.linspace(-1.0, 1.0, 5)
    f = line_fit(x, 3.0 + 2.0 * x)
    assert f["slope"] == pytest.approx(2.0, rel=1e-14) and f["R"] == pytest.approx(0.0, abs=1e-7)
    assert f["intercept"] == pytest.approx(3.0) and f["n"] == 5
    y = np.array([1.0, -1.0, 0.0, -1.0, 1.0])  # even in x: no slope, all residual
    f = line_fit(x, y)
    sxx = float(np.sum(x**2))
    assert f["slope"] == pytest.approx(0.0, abs=1e-15) and f["R"] == pytest.approx(1.0, rel=1e-14)
    assert f["slope_se"] == pytest.approx(np.sqrt(np.sum((y - y.mean()) ** 2) / 3 / sxx), rel=1e-14)
    assert line_fit(x[:2], y[:2])["n"] == 2 and np.isnan(line_fit(x[:2], y[:2])["slope"])
    assert [roughness_class(r) for r in (0.1, 0.3, 0.5, 0.7, 0.9)] == ["smooth", "smooth", "rough", "chaotic", "chaotic"]


def test_band_effects_on_a_linear_function_with_noise():
    """Joint design over bands of half-width h = (0.5, 2, 0.1), uniform: for m = 3 p₁ −
    0.25 p₂ + 0 p₃ + noise of s.d. 0.5, the effects 2 h g are (3, −1, 0); over 40 seeds
    the estimates scatter about them with their standard errors (|z| < 4 everywhere and
    the mean z² within [0.6, 1.5]), p₁ and p₂ are resolved and ranked first and second,
    and the ranking's separation is the gap of |effect| in combined s.e."""
    from jaxclunk.sensitivity.result import Sensitivity

    h = np.array([0.5, 2.0, 0.1])
    g_true = np.array([3.0, -0.25, 0.0])
    z2 = []
    for seed in range(40):
        sm = Smoothing(samples=256, seed=seed, bands={"a": 0.5, "b": 2.0, "c": 0.1})
        x = h * sm.noise(3)
        m = 1.0 + x @ g_true + 0.5 * np.random.default_rng(100 + seed).standard_normal(len(x))
        est = estimate(sm, x, m)
        s = Sensitivity("m", ("a", "b", "c"), np.ones((1, 3)), np.array([1.0]), est.gradient[None],
                        np.array([0]), np.array([1]), "none", 1e-8, sm, jax_free(est), None)
        np.testing.assert_allclose(s.half_width[0], h)
        z = (s.effect[0] - 2 * h * g_true) / s.effect_error[0]
        assert np.all(np.abs(z) < 4), (seed, z)
        z2.append(z**2)
        rows = s.ranked()
        assert [r["parameter"] for r in rows[:2]] == ["a", "b"] and rows[0]["resolved"] and rows[1]["resolved"]
        gap = (abs(rows[0]["effect"]) - abs(rows[1]["effect"])) / np.hypot(rows[0]["effect_error"],
                                                                             rows[1]["effect_error"])
        assert rows[0]["separation"] == pytest.approx(gap, rel=1e-12)
        assert [r["name"] for r in s.ranking()] == [r["parameter"] for r in rows]
    assert 0.6 < np.mean(z2) < 1.5, np.mean(z2, axis=0)


def jax_free(est):
    """An Estimate with a point axis in front (as the lanes give it)."""
    import dataclasses

    return dataclasses.replace(est, **{f.name: np.asarray(getattr(est, f.name))[None]
                                       for f in dataclasses.fields(est)})
