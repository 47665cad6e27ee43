"""Gradients of the clunk surrogates: against central finite differences of the same
smoothed metric, reverse = forward mode, stable when the tolerances are halved, batched
= one by one, against finite differences of the exact reference, and bad requests.

All on the short crest (`short_hill_crest`: tip-out and tap at 0.3 s, release at 0.78 s),
cut at 0.85 s: the full run's sequence of release, separations and first clunk bursts.
"""

import json

import numpy as np
import pytest

import jaxclunk
import jaxclunk.cli as cli
from jaxclunk.sweeps.variants import Variants
from jaxclunk.sweeps.engine import sweep
from jaxclunk.sensitivity.design import optimise
from jaxclunk.sensitivity.sobol import converged, indices_from_evaluations, saltelli_rows, sobol_indices, subsample
from jaxclunk.metrics.measure import measure
from jaxclunk.scenario.parameters import get_parameter, set_parameter, set_parameters
from jaxclunk.scenario.crest import short_hill_crest
from jaxclunk.metrics.simulation import simulate
from jaxclunk.sensitivity.derivatives import GRADIENT_EPSILON, GRADIENT_OPTIONS, gradient, gradients
from jaxclunk.metrics.names import metric_names
from jaxclunk.sensitivity.maps import sensitivity_map
from jaxclunk.sensitivity.smoothing import Smoothing
from jaxclunk.metrics.surrogates import Surrogates
from jaxclunk.solve.options import SolverOptions, result_name
from models import small_driveline

#: Finite-difference checks. The gradient is that of the discrete solve with its step
#: sequence held fixed; a finite difference re-adapts the steps, which adds noise of the
#: order of the tolerances to the metric. At the gradient defaults (`GRADIENT_OPTIONS`,
#: 1e-3 x the value defaults) that noise is about 1e-3 of the metric's change, so the
#: checks run there, to 1e-3 (at 1e-2 x it is about 1 %). Where the noise is larger, the spread of the difference quotient between
#: two step sizes shows it (measured, final-drive impact energy vs lash: ratio 1.0055 at
#: h = 1 %, 1.064 at h = 0.1 %).
#: (parameter, two relative FD steps): the four kinds the acceptance names.
PARAMS = (
    ("lash_transmission", (1e-2, 1e-3)),
    ("turbine_drag", (1e-3, 1e-4)),
    ("brake_release_time", (1e-6, 1e-5)),
    ("element.left_driveshaft.stiffness", (1e-3, 1e-4)),
)
METRICS = ("transmission.impact_energy", "transmission.time_in_clearance", "final_drive.time_in_clearance",
           "final_drive.impact_energy", "transmission.peak_impact_velocity", "vehicle.jerk_lp")
#: Pairs left out of the finite-difference check, with the reason. The L^8 jerk is
#: dominated by the sharpest jerk peaks (at impacts and at the brake knots, where the
#: brake torque's rate jumps): its difference quotients in lash and brake timing do not
#: converge (vs lash: -3.27 at h = 1 %, -1.57 at h = 0.1 %; the gradient gives -3.40).
FLAT_OR_ILL_CONDITIONED = {("vehicle.jerk_lp", "lash_transmission"), ("vehicle.jerk_lp", "brake_release_time")}
#: Pairs whose pointwise derivative on this crest moves by more than the 1e-3 criterion
#: when the solve is perturbed at rounding level. Measured 2026-12-15: with the jerk of
#: the previous code multiplied by (1 + 1e-13), the forward-mode gradients of
#: final_drive.impact_energy / turbine_drag and of both time-in-clearance metrics /
#: brake_release_time moved by 0.5-3 %; writing the jerk out instead of by nested jvp
#: (the same value to ~1e-15, tests/test_field_derivatives.py) moved the three pairs below by 0.2 %,
#: 0.4 % and 0.8 % from their FD: the clunk bursts after the release are chaotic, so a
#: pointwise derivative here carries roughness (issue 11 replaces these checks with
#: sensitivities at a declared scale). Such a pair is checked at 1e-2 plus the FD's own
#: spread, which a wrong gradient (20-50 % off, see below) still fails.
CHAOS_SENSITIVE = {
    ("transmission.impact_energy", "brake_release_time"),
    ("final_drive.time_in_clearance", "element.left_driveshaft.stiffness"),
    ("vehicle.jerk_lp", "turbine_drag"),
}


@pytest.fixture(scope="module")
def scenario():
    """The short crest cut at 0.85 s: the release (0.78–0.80 s), the first separations and
    the first clunk bursts; t1 is an array leaf, so this is the short crest's program. At
    the gradients' smoothing width, so the finite differences (sweeps of this scenario as
    it is) solve the model the gradients differentiate."""
    return short_hill_crest(t1=0.85, epsilon=GRADIENT_EPSILON)


NAMES = tuple(p for p, _ in PARAMS)


@pytest.fixture(scope="module")
def level():
    return GRADIENT_OPTIONS, 1e-3  # solver options, relative criterion


#: The surrogates of the pointwise-gradient checks: without the first re-engagement's
#: accumulators, with which the pointwise derivatives of the other metrics moved by up to
#: 4 % (final-drive impact energy vs drag; still 1.2 % with their tolerances at 1e3, so
#: mostly through the steps their error control adds at every bounce): the derivative
#: of the discrete solve at GRADIENT_OPTIONS is converged for a step sequence, not beyond
#: ~1e-2 across sequences. The smoothed sensitivities are the default for that reason;
#: tests/test_smoothing.py checks the first re-engagement's own derivative. And with the
#: onset band of the earlier default, 5 µm (20 µm deep in the gap), which the steps resolve:
#: at the default 0.1 µm band (0.4 µm deep, where the bounces are counted as the exact law
#: counts them) it is crossed within a step, and the transmission's impact energy vs drag
#: came out −0.594 ± 0.003 against central differences of −0.583 (1.8 %).
#: Dense samples of an exact solve here: as many as tests/test_transient.py takes (5000 per
#: horizon), so that both run one compiled segment (the metrics come from the located events,
#: not from the samples).
EXACT_SAMPLES = 5000

POINTWISE = Surrogates(width=5e-6, first_reengagement=False)


@pytest.fixture(scope="module")
def tight(scenario):
    """Forward-mode gradients of every metric at the gradient defaults."""
    return gradient(scenario, metric_names(scenario, POINTWISE), NAMES, smoothing=None, surrogates=POINTWISE)


#: Rounding-level perturbations of the design, relative changes of turbine drag: to an
#: engineer the same design, to the solve another step sequence.
ROUNDING = (1e-11, 1e-10, 3e-10, 1e-9, 3e-9)


@pytest.fixture(scope="module")
def rounding(scenario, tight):
    """(mean, standard error) over the design and its `ROUNDING` perturbations of every
    metric's pointwise gradient. On this crest (which ends inside the first clunk bursts)
    the pointwise derivative moves at rounding level: measured 2026-12-15 over these six
    points, its range was 0.03-1 % of the mean for most pairs, 2-10 % for the final
    drive's metrics and everything vs brake release time, 48 % for the jerk vs brake release
    time (left out below). Which value a single point draws depends on the last bits of the
    arithmetic (a rewrite of the contact law with the same values to 2e-14 moved the
    final-drive impact energy's derivative vs drag from 0.5 % to 5.5 % off its finite
    difference), so the checks compare the mean, within its standard error."""
    runs = [tight]
    for d in ROUNDING:
        sc = set_parameter(scenario, "turbine_drag", float(get_parameter(scenario, "turbine_drag")) * (1 + d))
        runs.append(gradient(sc, metric_names(scenario, POINTWISE), NAMES, smoothing=None, surrogates=POINTWISE))
    out = {}
    for m in METRICS:
        assert all(r[m].ok.all() for r in runs)
        g = np.array([r[m].gradient[0] for r in runs])
        out[m] = (g.mean(axis=0), g.std(axis=0, ddof=1) / np.sqrt(len(runs)))
    return out


@pytest.fixture(scope="module")
def central_differences(scenario, level):
    """(m(p + h) − m(p − h)) / 2h for every parameter, both step sizes and every metric:
    the 16 perturbed scenarios solved as one batch at the level's tolerances."""
    p0 = np.array([float(get_parameter(scenario, n)) for n in NAMES])
    rows, keys = [], []
    for i, (name, steps) in enumerate(PARAMS):
        for rel in steps:
            for sign in (1.0, -1.0):
                row = p0.copy()
                row[i] += sign * rel * p0[i]
                rows.append(row)
            keys.append((name, rel * p0[i]))
    res = sweep(scenario, Variants(NAMES, np.array(rows)), options=level[0], surrogates=POINTWISE)
    assert res.ok.all(), res.failures()
    out = {}
    for k, (name, h) in enumerate(keys):
        fd = {m: (res.metrics[m][2 * k] - res.metrics[m][2 * k + 1]) / (2 * h) for m in res.metrics}
        out.setdefault(name, []).append(fd)
    return out


#: The pointwise derivative against central differences of every metric to 1e-3: slow (2.5
#: min, two programs and six tangent solves of the crest). The default run checks the same
#: derivative on the crest against the exact reference's differences (below), and the
#: smoothed sensitivities, the default, against theirs (tests/test_smoothing.py).
@pytest.mark.slow
@pytest.mark.parametrize("metric", METRICS)
def test_gradient_matches_central_differences(tight, rounding, central_differences, level, metric):
    """|mean ∂m/∂p − FD| ≤ 1e-3 |FD| + 2 |FD(h₁) − FD(h₂)| + 2 s.e.: 1e-3 relative, widened
    by the finite difference's own uncertainty, estimated by changing its step, and by the
    standard error of the mean pointwise derivative over rounding-level perturbations
    (`rounding`). A wrong gradient fails this: the first time-in-clearance surrogate
    (an ε-wide indicator the steps did not resolve) was off by 20–50 % with difference
    quotients steady to 1 % in h."""
    sens = tight[metric]
    assert sens.ok.all() and np.isfinite(sens.metric_value[0]) and sens.metric_value[0] > 0
    mean, se = rounding[metric]
    checked = 0
    for i, name in enumerate(NAMES):
        if (metric, name) in FLAT_OR_ILL_CONDITIONED:
            continue
        fd1, fd2 = (fd[metric] for fd in central_differences[name])
        rel = 1e-2 if (metric, name) in CHAOS_SENSITIVE else level[1]
        assert abs(mean[i] - fd1) <= rel * abs(fd1) + 2 * abs(fd1 - fd2) + 2 * se[i], (
            metric, name, mean[i], se[i], fd1, fd2)
        checked += 1
    assert checked >= 2


@pytest.mark.slow  # with the test above: its fixtures
def test_impact_energy_gradient_without_widening(rounding, central_differences, level):
    """The headline metric against the relative criterion (×1.5) and the rounding-level
    standard error alone, without the finite difference's spread: the transmission's
    impact energy vs lash, drag, brake release time and driveshaft stiffness (brake
    release time at 1e-2, see `CHAOS_SENSITIVE`)."""
    mean, se = rounding["transmission.impact_energy"]
    for i, name in enumerate(NAMES):
        fd = central_differences[name][0]["transmission.impact_energy"]
        rel = 1e-2 if ("transmission.impact_energy", name) in CHAOS_SENSITIVE else 1.5 * level[1]
        assert abs(mean[i] - fd) <= rel * abs(fd) + 2 * se[i], (name, mean[i], se[i], fd)


@pytest.mark.slow  # 4–5 min: a second tangent solve at half the gradient tolerances
def test_gradients_are_stable_when_the_tolerances_are_halved(scenario, tight):
    """The issue's warning: a max-type metric's gradient flipped sign at rtol 1e-6, and so
    do these surrogates' at the value defaults (see `GRADIENT_OPTIONS`). At the gradient
    defaults the sensitivities p ∂m/∂p move by < 5 % of the largest when every tolerance
    is halved, and none of the significant ones (> 10 % of the largest) changes sign."""
    p = np.array([float(get_parameter(scenario, n)) for n in NAMES])
    halved = gradient(scenario, metric_names(scenario, POINTWISE), NAMES, options=GRADIENT_OPTIONS.scaled(0.5),
                      smoothing=None, surrogates=POINTWISE)
    for metric in METRICS:
        ga, gb = tight[metric].gradient[0] * p, halved[metric].gradient[0] * p
        keep = [i for i, n in enumerate(NAMES) if (metric, n) not in FLAT_OR_ILL_CONDITIONED]
        ga, gb = ga[keep], gb[keep]
        big = np.abs(ga) > 0.1 * np.abs(ga).max()
        assert np.all(np.sign(ga[big]) == np.sign(gb[big])), (metric, ga, gb)
        assert np.max(np.abs(ga - gb)) <= 0.05 * np.abs(ga).max(), (metric, ga, gb)


@pytest.mark.slow  # 2 min: its own compiled batch program (the sweeps' lane independence is
# checked in the default run by tests/test_batch.py)
def test_batched_gradients_equal_one_by_one(scenario, tight):
    """Lanes of a vmapped gradient batch do not interact: the same two points in the other
    order give the same numbers to 1e-10 (the same compiled program), and the batched
    value at the default point equals the one-point call's (another program: its last
    bits differ, which the rattle amplifies to the solver tolerance, hence 1e-4)."""
    k = float(get_parameter(scenario, NAMES[3]))
    p0 = [float(get_parameter(scenario, n)) for n in NAMES]
    values = np.array([p0, [1.6e-3, 1.0, 0.80, 1.2 * k]])
    ab = gradients(scenario, metric_names(scenario, POINTWISE), NAMES, values, smoothing=None, surrogates=POINTWISE)
    ba = gradients(scenario, metric_names(scenario, POINTWISE), NAMES, values[::-1], smoothing=None,
                   surrogates=POINTWISE)
    for m in METRICS:
        assert ab[m].ok.all() and ba[m].ok.all()
        np.testing.assert_allclose(ab[m].metric_value, ba[m].metric_value[::-1], rtol=1e-10, atol=1e-300)
        np.testing.assert_allclose(ab[m].gradient, ba[m].gradient[::-1], rtol=1e-10,
                                   atol=1e-10 * np.abs(ab[m].gradient).max())
        np.testing.assert_allclose(ab[m].metric_value[0], tight[m].metric_value[0], rtol=1e-4)


def test_smoothed_gradient_agrees_with_exact_reference_differences(scenario):
    """Final-drive time in clearance vs the brake release time: smooth in the exact
    model too (no impact appears or vanishes for a ±1 ms shift of the release)."""
    name, metric, h = "brake_release_time", "final_drive.time_in_clearance", 1e-3
    p = float(get_parameter(scenario, name))
    exact = []
    for v in (p - h, p + h):
        _, m = measure(set_parameter(scenario, name, v), "exact", sample_dt=float(scenario.t1) / EXACT_SAMPLES)
        assert m["solver"]["result"] == "successful"
        exact.append(m["meshes"]["final_drive"]["time_in_clearance"])
    fd_exact = (exact[1] - exact[0]) / (2 * h)
    g = gradient(scenario, metric, [name], smoothing=None, surrogates=POINTWISE).gradient[0, 0]  # one tangent
    assert np.sign(g) == np.sign(fd_exact) and abs(g - fd_exact) <= 0.2 * abs(fd_exact), (g, fd_exact)


@pytest.mark.slow
def test_reverse_mode_equals_forward_mode():
    """Backpropagation (diffrax's checkpointed adjoint) and forward mode give the same
    derivative of the same discrete solve. On a 3-inertia pair (engine shaft and one
    lash mesh: tip-out and brake make the gears cross the lash), which compiles in a
    fraction of the preset's time."""
    s = small_driveline()
    names = ["element.transmission_mesh.lash", "element.input_shaft.stiffness", "road_load"]
    # a driveline of its own: its lash element goes by its element name (no preset's label)
    metrics = ["vehicle.jerk_lp", "transmission_mesh.impact_energy", "transmission_mesh.time_in_clearance"]
    opts = SolverOptions(solver="kvaerno3")
    fwd = gradient(s, metrics, names, options=opts, smoothing=None)
    rev = gradient(s, metrics, names, mode="reverse", options=opts, smoothing=None)
    for m in metrics:
        assert fwd[m].ok.all() and rev[m].ok.all()
        np.testing.assert_allclose(rev[m].metric_value, fwd[m].metric_value, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(rev[m].gradient, fwd[m].gradient, rtol=1e-7,
                                   atol=1e-9 * max(np.abs(fwd[m].gradient).max(), 1e-300))
    jerk = fwd["vehicle.jerk_lp"]
    assert jerk.metric_value[0] > 0 and np.abs(jerk.gradient).max() > 0


def test_the_jerk_moment_does_not_depend_on_its_scale():
    """The small model's throttle and brake ramps start at t = 0.02 s (30 → 0 and
    0 → 100 N m in 10 ms), and its wheel jerk (Lᵖ mean ≈ 3900 m/s³) is 400x the preset's
    jerk scale j_s = 10 m/s³. With the jerk moment (|j|/j_s)⁸ under the step-size
    control its rate jumped by about 1e22 per second at that corner and no step across
    it passed (dt_min_reached); left out of the control (`Surrogates.atol`), the solve
    takes the same steps at j_s = 10 and 1e4 m/s³ with Rodas5P, whose stages take the
    accumulators' Jacobian rows as 0 (the Lᵖ mean equal to 1e-12: only the scaling's
    rounding). Kvaerno3 solves its implicit stages for the whole state with one LU, in
    which the moment's row (∝ j_s⁻⁸) is pivoted with the rest: at rounding level that
    changed one rejected step of ~620 (measured 2.7e-9 relative; bound 1e-7). Two
    independent discretisations, Rodas5P and Kvaerno3, agree on it to 1e-3 (measured
    3922.49 and 3922.21 m/s³, 7e-5: their steps straddle the corner; before a change of
    rounding, 4.9e-4)."""
    s = small_driveline()
    jerk = {}
    for name in ("rodas5p", "kvaerno3"):
        for scale in (10.0, 1e4):
            sim = simulate(s, options=SolverOptions(solver=name), surrogates=Surrogates(jerk_scale=scale))
            assert bool(sim.ok), (name, scale, result_name(sim.result))
            jerk[name, scale] = float(sim.surrogates["vehicle.jerk_lp"])
        assert jerk[name, 10.0] == pytest.approx(jerk[name, 1e4], rel=1e-12 if name == "rodas5p" else 1e-7)
    assert jerk["rodas5p", 10.0] == pytest.approx(jerk["kvaerno3", 10.0], rel=1e-3)
    assert 3000 < jerk["rodas5p", 10.0] < 5000


# --- CLI -----------------------------------------------------------------------------------
SHORT = ["--t1", "0.85", "--set", "throttle_tip_out_time=0.3", "--set", "brake_tap_time=0.3",
         "--set", "brake_release_time=0.78"]


#: The CLI check's parameters and samples: the joint design's 33 + 1 = 34 lanes, the design
#: study's batch below (two parameters at 16 samples each, separate), so the two run one
#: compiled program (20 s of XLA less).
CLI_NAMES, CLI_SAMPLES = ("turbine_drag", "brake_release_time"), 33


def test_cli_sensitivity_json_matches_the_api(capsys, scenario):
    """`jaxclunk sensitivity --json` at the short crest, at its default tolerance bands: the
    keys the issue names, with the smoothing's standard errors, every gradient and
    elasticity equal to the API's at the same smoothing to 1e-9 (the same program: equal
    but for the JSON's rounding), and the ranking by effect, 2 h dm/dp with h each
    parameter's band (20 % of D = 2, 30 ms), in order of |effect| among the resolved."""
    argv = ["sensitivity", "--metric", "final_drive.time_in_clearance", *SHORT, "--json",
            "--samples", str(CLI_SAMPLES)]
    for name in CLI_NAMES:
        argv += ["--param", name]
    code = cli.main(argv)
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(out) >= {"metric", "value", "gradients", "elasticities", "standard_errors", "smoothing"}
    assert out["smoothing"] == {"scale": "tolerance bands", "samples": CLI_SAMPLES, "estimator": "zeroth_order",
                                "seed": 0, "design": "joint", "distribution": "uniform", "bands": None}
    assert out["half_widths"] == pytest.approx({"turbine_drag": 0.4, "brake_release_time": 0.03}, rel=1e-12)
    rows = out["ranking"]
    assert sorted(r["name"] for r in rows) == sorted(CLI_NAMES)
    for r in rows:
        assert set(r) == {"name", "effect", "standard_error", "resolved", "separation"}
        h = out["half_widths"][r["name"]]
        assert r["effect"] == pytest.approx(2 * h * out["gradients"][r["name"]], rel=1e-12)
        assert r["standard_error"] == pytest.approx(2 * h * out["standard_errors"][r["name"]], rel=1e-12)
    key = [(not r["resolved"], -abs(r["effect"])) for r in rows]
    assert key == sorted(key) and rows[-1]["separation"] is None
    gap = (abs(rows[0]["effect"]) - abs(rows[1]["effect"])) / np.hypot(rows[0]["standard_error"],
                                                                         rows[1]["standard_error"])
    assert rows[0]["separation"] == pytest.approx(gap, rel=1e-12)
    assert list(out["gradients"]) == list(CLI_NAMES) == list(out["standard_errors"]) == list(out["elasticities"])
    assert out["mode"] == "none" and out["solver"]["result"] == "successful"  # a regression: no tangents
    assert "pointwise" not in out and all(0 <= r <= 1 for r in out["roughness"].values())
    assert out["epsilon"] == GRADIENT_EPSILON  # not the scenario default: see GRADIENT_EPSILON
    ref = gradient(scenario, "final_drive.time_in_clearance", CLI_NAMES, smoothing=Smoothing(samples=CLI_SAMPLES))
    assert abs(out["value"] - ref.metric_value[0]) < 1e-9 * ref.metric_value[0]
    for i, name in enumerate(CLI_NAMES):
        assert abs(out["gradients"][name] - ref.gradient[0, i]) < 1e-9 * np.abs(ref.gradient[0]).max(), name
        assert out["standard_errors"][name] == pytest.approx(ref.standard_error[0, i], rel=1e-9, abs=1e-300)
        e = ref.gradient[0, i] * float(get_parameter(scenario, name)) / ref.metric_value[0]
        assert abs(out["elasticities"][name] - e) < 1e-9 * max(1.0, abs(e))


@pytest.mark.slow  # 50 s: two more programs (the CLI's default surrogates, POINTWISE's) for a CLI flag
def test_cli_sensitivity_pointwise_json(capsys, scenario):
    """`--pointwise`: the raw derivative, without the smoothing's keys, and equal to the
    API's pointwise gradient within 1e-2 (the CLI solves the default surrogates, with the
    first re-engagement states, POINTWISE without: another step sequence)."""
    argv = ["sensitivity", "--metric", "final_drive.time_in_clearance", *SHORT, "--json", "--pointwise"]
    for name in NAMES:
        argv += ["--param", name]
    assert cli.main(argv) == 0
    raw = json.loads(capsys.readouterr().out)
    assert "standard_errors" not in raw and "smoothing" not in raw
    pointwise = gradient(scenario, metric_names(scenario, POINTWISE), NAMES, smoothing=None,
                         surrogates=POINTWISE)["final_drive.time_in_clearance"]
    assert raw["gradients"][NAMES[0]] == pytest.approx(pointwise.gradient[0, 0], rel=1e-2)


def test_cli_sensitivity_rejects_bad_requests(capsys):
    cases = [
        ["sensitivity", "--metric", "nonsense.metric"],
        ["sensitivity", "--param", "no_such_parameter"],
        ["sensitivity", "--param", "t1"],
        ["sensitivity", "--map", "lash_transmission=1e-4:2e-4:1", "--map", "turbine_drag=0.5:2:3"],
        ["sensitivity", "--map", "lash_transmission=1e-4:2e-4:3"],
        ["sensitivity", "--set", "lash_transmission=-1e-4"],
        ["sensitivity", "--top", "0"],
        ["sensitivity", "--map", "lash_transmission=1e-4:2e-4:3", "--map", "turbine_drag=0.5:2:3", "--json"],
        ["sensitivity", "--scale", "0"],
        ["sensitivity", "--scale", "-0.01"],
        ["sensitivity", "--samples", "1"],
        ["sensitivity", "--estimator", "bootstrap"],
        ["sensitivity", "--mode", "reverse"],
        ["sensitivity", "--design", "mixed"],
        ["sensitivity", "--design", "joint", "--samples", "10"],  # 54 banded parameters need K >= 57 jointly
        ["sensitivity", "--scale", "0.01", "--band", "turbine_drag=0.1"],  # bands apply without --scale
        ["sensitivity", "--band", "turbine_drag=-0.1"],
        ["sensitivity", "--band", "turbine_drag"],
        ["sensitivity", "--param", "epsilon"],  # a numerical width: no tolerance band
    ]
    for argv in cases:
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, (argv, err)


# --- API bad input -------------------------------------------------------------------------
def test_bad_gradient_requests_are_named(scenario):
    with pytest.raises(ValueError, match="unknown scenario parameter 'lash'"):
        gradient(scenario, "transmission.impact_energy", ["lash"])
    with pytest.raises(ValueError, match="'t1' is not differentiable"):
        gradient(scenario, "transmission.impact_energy", ["t1"])
    with pytest.raises(ValueError, match="unknown metric"):
        gradient(scenario, "transmission.peak_jerk", ["turbine_drag"])
    with pytest.raises(ValueError, match="mode"):
        gradient(scenario, "transmission.impact_energy", ["turbine_drag"], mode="sideways")
    for bad in (0.0, -1e-9, float("nan"), "1e-8"):
        with pytest.raises(ValueError, match="epsilon"):
            gradient(scenario, "transmission.impact_energy", ["turbine_drag"], epsilon=bad)
    with pytest.raises(ValueError, match="at least two points"):
        sensitivity_map(scenario, "transmission.impact_energy", {"lash_transmission": [1e-4], "turbine_drag": [1, 2]})
    with pytest.raises(ValueError, match="lash"):
        gradients(scenario, "transmission.impact_energy", ["lash_transmission"], [[-1e-4]])
    for bad in ("1e-6x", None, [1e-6, 1e-7]):
        with pytest.raises(ValueError, match="solver: rtol"):
            SolverOptions(rtol=bad)
    assert set(metric_names(scenario)) >= {"transmission.peak_impact_velocity", "final_drive.impact_energy",
                                           "transmission.time_in_clearance", "vehicle.jerk_lp"}


# --- global sensitivity ------------------------------------------------------------------
def test_sobol_estimator_on_the_ishigami_function():
    """Ishigami f = sin x₁ + 7 sin² x₂ + 0.1 x₃⁴ sin x₁ on [−π, π]³: S = (0.3139, 0.4424, 0),
    S_T = (0.5576, 0.4424, 0.2437) in closed form."""
    lo, hi = -np.pi * np.ones(3), np.pi * np.ones(3)
    n = 4096
    x = saltelli_rows(lo, hi, n, seed=1)
    f = np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])
    first, total = indices_from_evaluations(f, n, 3)
    np.testing.assert_allclose(first[0], [0.3139, 0.4424, 0.0], atol=0.02)
    np.testing.assert_allclose(total[0], [0.5576, 0.4424, 0.2437], atol=0.02)
    # bootstrap intervals (95 %, BCa over the base rows) cover the closed forms, and shrink with n
    k = 512
    _, _, first_ci, total_ci = indices_from_evaluations(subsample(f, n, 3, k), k, 3, confidence_level=0.95,
                                                        n_resamples=200)
    exact_first, exact_total = np.array([0.3139, 0.4424, 0.0]), np.array([0.5576, 0.4424, 0.2437])
    assert np.all(first_ci[0, 0] - 0.01 <= exact_first) and np.all(exact_first <= first_ci[1, 0] + 0.01)
    assert np.all(total_ci[0, 0] - 0.01 <= exact_total) and np.all(exact_total <= total_ci[1, 0] + 0.01)
    assert np.all(first_ci[1] - first_ci[0] < 0.3)
    # an index outside [0, 1], or S1 above ST, is no index: flagged
    assert list(converged([0.2, -0.1, 0.5, 0.3], [0.4, 0.2, 0.4, 1.2])) == [True, False, False, False]


def test_sobol_indices_of_the_crest_run_as_one_batch(scenario):
    bounds = {"lash_transmission": (1.5e-3, 2.5e-3), "turbine_drag": (0.5, 2.0)}
    res = sobol_indices(scenario, bounds, ["final_drive.time_in_clearance"], n=8, n_resamples=50)
    assert np.all(np.isfinite(res.first_order)) and np.all(np.isfinite(res.total))
    assert np.all(res.total >= -0.05) and np.all(res.total <= 1.5)
    assert res.first_order_interval.shape == (2, 1, 2) and np.all(res.total_interval[0] <= res.total_interval[1])
    assert list(res.convergence) == [8] and all(r["converged"] == (0 <= r["first_order"] <= r["total"] <= 1)
                                                for r in res.table())
    assert "unconverged" in res.text() or all(res.converged.ravel())
    # over the bands (the same lanes as above: one compiled program for both)
    bands = sobol_indices(scenario, ["lash_transmission", "turbine_drag"], ["final_drive.time_in_clearance"], n=8,
                          n_resamples=20)
    assert bands.bounds["turbine_drag"] == pytest.approx((1.6, 2.4))  # D = 2 ± its 20 % band
    assert bands.bounds["lash_transmission"] == pytest.approx((1.5e-3, 2.5e-3))  # 2 mm ± 25 %
    with pytest.raises(ValueError, match="at least two parameters"):
        sobol_indices(scenario, ["turbine_drag"], ["final_drive.time_in_clearance"], n=4)
    with pytest.raises(ValueError, match="power of 2"):
        sobol_indices(scenario, bounds, ["final_drive.time_in_clearance"], n=12)
    with pytest.raises(ValueError, match="not a valid value"):
        sobol_indices(scenario, {"lash_transmission": (-1e-4, 1e-4)}, ["final_drive.time_in_clearance"], n=8)
    with pytest.raises(ValueError, match="non-empty list"):
        sobol_indices(scenario, bounds, ["final_drive.peak_jerk"], n=8)
    with pytest.raises(ValueError, match="one metric name"):
        optimise(scenario, ["transmission.impact_energy"], bounds)


# --- design study ------------------------------------------------------------------------
def test_design_study_lowers_clunk_and_the_exact_reference_confirms_it(scenario):
    """Minimise the transmission's impact energy over the brake release duration and the
    turbine drag (L-BFGS-B on the expected metric under a jitter of 5 % of each span). The
    optimum must lower the smoothed metric, and the exact reference re-simulated at the optimum must show less impact
    energy than at the start; the trade-off is a slower release."""
    metric = "transmission.impact_energy"
    bounds = {"brake_release_duration": (0.01, 0.15), "turbine_drag": (0.5, 3.0)}
    design = optimise(scenario, metric, bounds, max_iterations=4)
    assert design.optimum_value < 0.5 * design.start_value, design
    assert all(lo <= v <= hi for v, (lo, hi) in zip(design.optimum, design.bounds))
    exact = [measure(sc, "exact", sample_dt=float(sc.t1) / EXACT_SAMPLES)[1]["meshes"]["transmission"]
             ["impact_energy"] for sc in (scenario, design.scenario(scenario))]
    assert exact[0] > 0 and exact[1] < 0.5 * exact[0], exact
    assert design.optimum[0] > design.start[0]  # the cost: the brake torque falls more slowly
    with pytest.raises(ValueError, match="not a valid value"):
        optimise(scenario, metric, {"brake_release_duration": (-0.01, 0.1)})
    with pytest.raises(ValueError, match="LOW"):
        optimise(scenario, metric, {"turbine_drag": (2.0, 1.0)})
    for bad in (0.0, 0.7, True, "5 %"):
        with pytest.raises(ValueError, match="fraction of the span"):
            optimise(scenario, metric, bounds, smoothing=bad)
    with pytest.raises(ValueError, match=r"\['road_load'\] include 0"):
        optimise(scenario, metric, {"road_load": (0.0, 50.0)})
