"""Rosenbrock solvers (jaxclunk.solve.rosenbrock) and their stage matrices (jaxclunk.solve.stage_matrix):
orders on closed-form problems, the stiff standard problems, the second-order reduction
against the dense solve, and a failing member of a batch reported, not crashing it."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.solve.rosenbrock import RODAS4, RODAS5P, Rodas4, Rodas5P
from jaxclunk.solve.options import FirstStepPIDController, SolverOptions, code_of, result_code
from jaxclunk.solve.stage_matrix import DenseStageMatrix, SecondOrderStageMatrix

SOLVERS = [(Rodas5P, 5), (Rodas4, 4)]
#: fixed step counts in the asymptotic range of each method on the oscillator below
STEPS = {Rodas5P: (10, 20, 40, 80), Rodas4: (40, 80, 160, 320)}


def _fixed(solver, f, y0, t1, n, args=None, ts=None):
    saveat = diffrax.SaveAt(t1=True) if ts is None else diffrax.SaveAt(ts=ts)
    sol = diffrax.diffeqsolve(diffrax.ODETerm(f), solver, 0.0, t1, t1 / n, jnp.asarray(y0), args=args,
                              saveat=saveat, stepsize_controller=diffrax.ConstantStepSize(), max_steps=None)
    return sol.ys


def _observed_orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize("cls, order", SOLVERS)
def test_tableau_consistency(cls, order):
    tab = cls.tableau
    assert tab.order == order and tab.embedded_order == order - 1
    assert cls().error_order(None) == order  # diffrax's convention: p̂ + 1, as Kvaerno5's 5
    # stiffly accurate: y1 is the last stage point plus its increment
    np.testing.assert_allclose(tab.b, np.r_[tab.a[-1, :-1], 1.0])
    # transformed form a = α Γ⁻¹: the second stage point is at α₂₁ = a₂₁ γ = c₂
    assert abs(tab.a[1, 0] * tab.gamma - tab.c[1]) < 1e-15
    # stages from the first with c_i = 1 on have no ∂f/∂t term (d_i = 0)
    assert np.all(tab.d[tab.c == 1] == 0)


@pytest.mark.parametrize("cls, order", SOLVERS)
def test_order_damped_oscillator_closed_form(cls, order):
    """x'' + 2ζω x' + ω² x = 0, x(0) = 1, x'(0) = 0 against
    x(t) = e^{−ζωt} (cos ω_d t + ζω/ω_d sin ω_d t); dense output checked at interior times."""
    w, z = 3.0, 0.1
    wd = w * np.sqrt(1 - z**2)

    def f(t, y, args):
        return jnp.array([y[1], -(w**2) * y[0] - 2 * z * w * y[1]])

    def exact(t):
        return np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))

    ts = jnp.array([0.73, 2.0])
    errors, dense_errors = [], []
    for n in STEPS[cls]:
        ys = _fixed(cls(), f, [1.0, 0.0], 2.0, n, ts=ts)
        errors.append(abs(float(ys[-1, 0]) - exact(2.0)))
        dense_errors.append(abs(float(ys[0, 0]) - exact(0.73)))
    orders = _observed_orders(errors)
    assert np.all(orders > order - 0.3), (errors, orders)
    # the dense output converges too (4th/3rd-order interpolants); its error depends on
    # where the point falls in its step, so the order is taken over the whole range
    resolved = [e for e in dense_errors if e > 1e-11]  # above round-off
    mean_order = np.log2(resolved[0] / resolved[-1]) / (len(resolved) - 1)
    assert len(resolved) >= 3 and mean_order > 3.0, dense_errors


@pytest.mark.parametrize("cls, order", SOLVERS)
def test_prothero_robinson_stiff_nonautonomous(cls, order):
    """y' = −λ (y − cos t) − sin t, y = cos t for y(0) = 1: stiff (λ = 1e6) and
    non-autonomous, so ∂f/∂t enters every stage. An L-stable, stiffly accurate method
    stays at the smooth solution with steps 1e5 times 1/λ."""

    def f(t, y, args):
        return -1e6 * (y - jnp.cos(t)) - jnp.sin(t)

    errors = [abs(float(_fixed(cls(), f, jnp.array([1.0]), 1.0, n)[-1, 0]) - np.cos(1.0)) for n in (5, 10, 20)]
    assert max(errors) < 1e-6, errors


@pytest.mark.parametrize("cls, order", SOLVERS)
def test_robertson(cls, order):
    """Robertson's chemical kinetics (Hairer & Wanner II, IV.1), the classic stiff test:
    reference values at t = 40 from Hairer & Wanner."""

    def f(t, y, args):
        y1, y2, y3 = y
        return jnp.array([-0.04 * y1 + 1e4 * y2 * y3, 0.04 * y1 - 1e4 * y2 * y3 - 3e7 * y2**2, 3e7 * y2**2])

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(f), cls(), 0.0, 40.0, 1e-6, jnp.array([1.0, 0.0, 0.0]),
        stepsize_controller=diffrax.PIDController(rtol=1e-8, atol=1e-12), max_steps=10_000,
    )
    assert int(code_of(sol.result)) == result_code("successful")
    ref = np.array([0.7158270687193, 0.9185534764529e-05, 0.2841637457458])
    np.testing.assert_allclose(np.asarray(sol.ys[-1]), ref, rtol=1e-6)
    assert int(sol.stats["num_steps"]) < 400  # a stiff solver: an explicit one needs ~1e6


def test_van_der_pol_mu_1000():
    """Van der Pol at μ = 1000 (stiff relaxation oscillation), y(0) = (2, 0), over one
    relaxation period's first half: Rodas5P converges to a tight Kvaerno5 reference as
    the tolerance falls, in a few hundred steps."""
    mu = 1000.0

    def f(t, y, args):
        return jnp.array([y[1], mu * ((1 - y[0] ** 2) * y[1]) - y[0]])

    def solve(solver, rtol):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(f), solver, 0.0, 800.0, 1e-6, jnp.array([2.0, 0.0]),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol), max_steps=100_000,
        )
        assert int(code_of(sol.result)) == result_code("successful")
        return np.asarray(sol.ys[-1]), int(sol.stats["num_steps"])

    ref, _ = solve(diffrax.Kvaerno5(), 1e-11)
    errors, steps = [], []
    for rtol in (1e-5, 1e-7, 1e-9):
        y, n = solve(Rodas5P(), rtol)
        errors.append(abs(y[0] - ref[0]))
        steps.append(n)
    assert errors[0] < 1e-3 and errors[2] < 1e-6, errors
    assert errors[2] < errors[0] / 100, errors
    assert steps[0] < 1000, steps


# --- stage matrices ----------------------------------------------------------------------
def _chain(t, y, args):
    """A 3-DOF spring chain with a nonlinear spring, a first-order state e driven by v₀
    and quadrature states a = (∫ v₂² dt, ∫ e dt): y = [q (3), v (3), e, a (2)]."""
    q, v, e = y[:3], y[3:6], y[6]
    k = jnp.array([4.0e4, 2.5e4])
    x = q[1:] - q[:-1]
    F = k * x + 1e5 * x**3 + 3.0 * (v[1:] - v[:-1])
    tau = jnp.zeros(3).at[0].set(20.0 * jnp.sin(40 * t) - 0.5 * e)
    acc = (tau + jnp.concatenate([F, jnp.zeros(1)]) - jnp.concatenate([jnp.zeros(1), F])) / jnp.array([0.2, 0.05, 1.0])
    e_dot = (v[0] - e) / 0.3
    return jnp.concatenate([v, acc, jnp.array([e_dot, v[2] ** 2, e])])


def test_second_order_solve_matches_full_matrix():
    """The reduced solve gives the k of W k = r for the full W = αI − J, J = jax.jacfwd
    with the quadrature rows zeroed (the structure the reduction assumes)."""
    sm = SecondOrderStageMatrix(3, 1, 2)
    y = jnp.asarray(np.random.default_rng(1).standard_normal(9) * 1e-3)
    t, alpha = 0.1, 3.0e3
    f = lambda t_, y_: _chain(t_, y_, None)
    factor, f_t = sm.factor(f, t, y, alpha)
    J = jax.jacfwd(lambda y_: f(t, y_))(y).at[7:].set(0.0)
    r = jnp.asarray(np.random.default_rng(2).standard_normal(9))
    k = sm.solve(factor, r)
    np.testing.assert_allclose(np.asarray((alpha * jnp.eye(9) - J) @ k), np.asarray(r), rtol=1e-10, atol=1e-10)
    f_t_full = np.asarray(jax.jacfwd(lambda t_: f(t_, y))(t))
    # ∂f/∂t: the v and e rows (q̇ = v has none; quadrature rows are left out)
    np.testing.assert_allclose(np.asarray(f_t), np.r_[np.zeros(3), f_t_full[3:7], np.zeros(2)], atol=1e-12)


def test_second_order_rodas5p_dynamics_equal_dense_and_quadrature_converges():
    """With the reduction the dynamic states follow the dense-LU solve step for step (the
    same W on their rows); the quadrature states (approximated rows) still converge to
    the dense solve's as h → 0."""
    y0 = jnp.array([0.0, 1e-3, 2e-3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    dense, reduced = [], []
    for n in (200, 400, 800):
        dense.append(np.asarray(_fixed(Rodas5P(stage_matrix=DenseStageMatrix()), _chain, y0, 0.5, n)[-1]))
        reduced.append(np.asarray(_fixed(Rodas5P(stage_matrix=SecondOrderStageMatrix(3, 1, 2)), _chain, y0, 0.5, n)[-1]))
    for d, r in zip(dense, reduced):
        np.testing.assert_allclose(r[:7], d[:7], rtol=1e-9, atol=1e-12)
    diffs = [np.max(np.abs(r[7:] - d[7:]) / np.abs(d[7:])) for d, r in zip(dense, reduced)]
    assert diffs[-1] < 1e-6 and diffs[-1] < diffs[0] / 8, diffs


def test_stage_matrix_validates():
    with pytest.raises(ValueError, match="n_dofs"):
        SecondOrderStageMatrix(0, 1, 1)
    wrong = SecondOrderStageMatrix(3, 1, 2, jacobian=lambda t, yd, args: (jnp.zeros((7, 7)), jnp.zeros(4)))
    with pytest.raises(ValueError, match=r"jacobian must return shapes \(4, 7\)"):
        wrong.factor(lambda t, y: y, 0.0, jnp.zeros(9), 1.0)
    with pytest.raises(ValueError, match="n_quadrature"):
        SecondOrderStageMatrix(2, 1, -1)
    with pytest.raises(ValueError, match="does not match"):
        SecondOrderStageMatrix(3, 1, 2).factor(lambda t, y: y, 0.0, jnp.zeros(5), 1.0)


def test_unknown_solver_lists_valid_ones():
    with pytest.raises(ValueError, match="rodas5p"):
        SolverOptions(solver="rodas6")


def test_failing_member_reported_rest_complete():
    """A lane whose field turns NaN (sqrt of a negative number after t = a) cannot take a
    step: diffrax rejects the non-finite step, the step size collapses and that lane
    stops with a failure code, while the other lanes of the vmapped batch complete."""

    def f(t, y, a):
        return -y + jnp.sqrt(a - t)

    def solve(a):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(f), Rodas5P(), 0.0, 1.0, 1e-3, jnp.array([1.0]), args=a,
            stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-8), max_steps=500, throw=False,
        )
        return sol.ys[-1, 0], code_of(sol.result)

    y1, result = jax.jit(jax.vmap(solve))(jnp.array([2.0, 0.5, 3.0]))
    ok = result == result_code("successful")
    assert list(np.asarray(ok)) == [True, False, True]
    assert np.all(np.isfinite(np.asarray(y1)[[0, 2]]))
    # the survivors are right: y' = −y + sqrt(a − t), checked against Kvaerno5
    ref = diffrax.diffeqsolve(diffrax.ODETerm(f), diffrax.Kvaerno5(), 0.0, 1.0, 1e-3, jnp.array([1.0]), args=2.0,
                              stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-12)).ys[-1, 0]
    assert abs(float(y1[0]) - float(ref)) < 1e-5


def test_controller_rejects_an_infinite_candidate_and_keeps_a_finite_step():
    """A candidate with an inf component (an accumulator's rate overflowed in a stage) is
    rejected with the PID's smallest factor, 0.2: diffrax's own controller divided inf by
    inf there and returned a NaN step, after which the lane never advanced (issue 10)."""
    ctrl = FirstStepPIDController(rtol=1e-6, atol=1e-8, pcoeff=0.3, icoeff=0.4)
    y0 = jnp.array([1.0, 2.0])
    state = (jnp.asarray(1.0), jnp.asarray(1.0), jnp.asarray(False))
    for bad in (jnp.inf, jnp.nan):
        y1 = jnp.array([1.0, bad])
        keep, t0, t1, _, _, result = ctrl.adapt_step_size(0.5, 0.6, y0, y1, None, y1 - y0, 6, state)
        assert not bool(keep)
        assert float(t0) == 0.5
        assert abs(float(t1 - t0) - 0.2 * 0.1) < 1e-15
        assert int(code_of(result)) == result_code("successful")
    plain = diffrax.PIDController(rtol=1e-6, atol=1e-8, pcoeff=0.3, icoeff=0.4)
    _, t0, t1, *_ = plain.adapt_step_size(0.5, 0.6, y0, jnp.array([1.0, jnp.inf]), None,
                                           jnp.array([0.0, jnp.inf]), 6, state)
    assert np.isnan(float(t1 - t0))  # the failure this controller guards against


def test_lane_whose_field_overflows_stops_early_the_rest_complete():
    """z' = inf after t = a: no step can get past it. The lane ends with
    dt_min_reached once its step no longer advances t, in a few hundred steps, not at
    max_steps (with diffrax's controller the first infinite candidate made the step NaN
    and the lane ran to max_steps). The other lanes complete with z = ∫ cos = sin(1)."""

    def f(t, y, a):
        wall = t > a
        return jnp.stack([-10.0 * (y[0] - jnp.cos(t)), jnp.where(wall, jnp.inf, jnp.cos(t))])

    def solve(a):
        ctrl = FirstStepPIDController(rtol=1e-8, atol=1e-10, pcoeff=0.3, icoeff=0.4, first_step=1e-2)
        sol = diffrax.diffeqsolve(diffrax.ODETerm(f), Rodas5P(), 0.0, 1.0, None, jnp.array([1.0, 0.0]), args=a,
                                  stepsize_controller=ctrl, max_steps=5000, throw=False)
        return sol.ys[-1], code_of(sol.result), sol.stats["num_steps"]

    y1, result, steps = jax.jit(jax.vmap(solve))(jnp.array([2.0, 0.5, 3.0]))
    assert list(np.asarray(result)) == [result_code("successful"), result_code("dt_min_reached"),
                                        result_code("successful")]
    assert int(steps[1]) < 1000
    np.testing.assert_allclose(np.asarray(y1)[[0, 2], 1], np.sin(1.0), rtol=1e-6)


def test_short_crest_rodas5p_at_default_tolerances_matches_converged_kvaerno5():
    """The crest model through its release and first clunk bursts (short crest to 0.85 s):
    Rodas5P with the structural stage matrix at the default tolerances against Kvaerno5
    at tolerances x0.01, at the design and five drag changes of 1e-11 to 3e-9 (which move
    only the rounding).

    - Pre-rattle metrics (first re-engagement of both meshes, jerk moment): every point
      within 2.5e-3 (the solver error the defaults promise; measured within 1.1e-3, where
      Kvaerno5 at the defaults is up to 1.9 % off on the totals).
    - Rattle totals (`metric_class` "chaotic"): one solve is a draw from their chaotic
      spread (transmission impact energy -4.6e-3 ... +7.0e-3 off under SSE4.2, -2.5e-3 ...
      +4.2e-3 natively), so only the mean error over the six points is checked, within
      three standard errors of the difference of that mean and the one reference solve,
      se = s * sqrt(1/6 + 1) with s the six points' standard deviation.

    With the 5 µm onset band: the default 0.1 µm band also counts the micro-bounces."""
    from jaxclunk.scenario.parameters import set_parameter
    from jaxclunk.scenario.crest import short_hill_crest
    from jaxclunk.metrics.simulation import simulate
    from jaxclunk.metrics.surrogates import Surrogates
    from jaxclunk.metrics.names import metric_class

    s = short_hill_crest(t1=0.85)
    wide = Surrogates(width=5e-6)
    ref = simulate(s, options=SolverOptions(solver="kvaerno5").scaled(0.01), surrogates=wide)
    assert bool(ref.ok)
    errors, steps = [], []
    for d in (0.0, 1e-11, 1e-10, 3e-10, 1e-9, 3e-9):
        got = simulate(set_parameter(s, "turbine_drag", 2.0 * (1 + d)), options=SolverOptions(solver="rodas5p"),
                       surrogates=wide)
        assert bool(got.ok)
        errors.append({k: float(v) / float(ref.surrogates[k]) - 1.0 for k, v in got.surrogates.items()})
        steps.append(int(got.n_steps))
    for name in errors[0]:
        e = np.array([row[name] for row in errors])
        if metric_class(name, s) == "chaotic":
            se = e.std(ddof=1) * np.sqrt(1 / e.size + 1)
            assert abs(e.mean()) <= 3 * se + 1e-6, (name, e)  # 1e-6: a total that does not move
        else:
            assert np.abs(e).max() <= 2.5e-3, (name, e)
    assert max(steps) < int(ref.n_steps)


def test_simulate_rejects_unordered_save_times():
    """`ts` out of order or outside [t0, t1] is refused before anything is traced."""
    from jaxclunk.scenario.crest import short_hill_crest
    from jaxclunk.metrics.simulation import simulate

    s = short_hill_crest(t1=0.1)
    for ts in ([0.05, 0.02], [0.0, 0.2], [-0.1, 0.05], [0.01, float("nan")]):
        with pytest.raises(ValueError, match="non-decreasing times within"):
            simulate(s, ts=ts)


def test_result_codes_keep_their_meaning_under_jit_and_vmap():
    """`code_of` gives the integers jaxclunk reports (sweeps, NetCDF, the CLI), diffrax 0.7's
    numbering written out: a lane that runs out of steps is 1, one that completes 0, whether
    batched or alone; every item of `diffrax.RESULTS` has a code."""
    from jaxclunk.solve.options import RESULT_CODES, result_name

    assert len(diffrax.RESULTS) == len(RESULT_CODES)
    expected = {"successful": 0, "max_steps_reached": 1, "nonlinear_max_steps_reached": 7,
                "nonlinear_divergence": 8, "dt_min_reached": 10, "event_occurred": 11}
    for name, code in expected.items():
        assert int(code_of(getattr(diffrax.RESULTS, name))) == code == result_code(name)
        assert result_name(code) == name

    def solve(max_steps):  # y' = -y over [0, 1] with 0.1 steps: 10 steps needed
        sol = diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, a: -y), diffrax.Euler(), 0.0, 1.0, 0.1, 1.0,
                                  max_steps=max_steps, throw=False)
        return code_of(sol.result)

    assert int(jax.jit(solve, static_argnums=0)(5)) == 1 and int(solve(20)) == 0
    batched = jax.vmap(lambda y0: SolverOptions.code_of(diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: -y), diffrax.Euler(), 0.0, 1.0, 0.1, y0, max_steps=5, throw=False).result))
    np.testing.assert_array_equal(np.asarray(batched(jnp.array([1.0, 2.0]))), [1, 1])
    with pytest.raises(ValueError, match="result"):
        code_of(0)
    with pytest.raises(ValueError, match="name"):
        result_code("no_such_result")
