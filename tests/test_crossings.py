"""Contact changes located after one smoothed solve (jaxclunk.solve.crossings): the crossing
finder on closed-form curves, double crossings within one step included; the cache of
exported programs (jaxclunk._jax.exported); `measure`'s method and surrogate arguments.

The agreement with the event-driven loop on the short crest is in test_transient.py,
beside that loop's fixtures."""

import contextlib
import io
import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk._jax import exported as _exported
from jaxclunk.solve.crossings import PIECES, flank_crossings
from jaxclunk.solve.reference import bucket_size
from jaxclunk.metrics.measure import measure
from jaxclunk.scenario.crest import hill_crest

A = 1.2e-3  # m, amplitude
HALF = 1.0e-3  # m, half the clearance
OMEGA = 2 * np.pi * 1.4e3  # rad/s, a mesh frequency
T_GRAZE = np.arccos(HALF / A) / OMEGA  # s: A cos(ω t) = δ/2 at t = ±T_GRAZE


def crossings(x_of, t0, t1):
    times, onset = jax.jit(lambda a, b: flank_crossings(x_of, a, b, HALF))(t0, t1)
    times, onset = np.asarray(times), np.asarray(onset)
    found = np.isfinite(times)
    order = np.argsort(times[found])
    flank = np.nonzero(found)[1]
    return times[found][order], onset[found][order], flank[order]


def test_graze_within_one_step_gives_both_crossings():
    """x = A cos(ωt) over a step around its maximum, both ends in the gap: onset on the
    positive flank at −arccos(δ/(2A))/ω, separation at +arccos(δ/(2A))/ω — two crossings
    the step's end states do not show."""
    t, onset, flank = crossings(lambda t: A * jnp.cos(OMEGA * t), -0.1e-3, 0.13e-3)
    assert A * np.cos(OMEGA * -0.1e-3) < HALF and A * np.cos(OMEGA * 0.13e-3) < HALF
    np.testing.assert_allclose(t, [-T_GRAZE, T_GRAZE], rtol=0, atol=1e-15)
    assert list(onset) == [True, False] and list(flank) == [0, 0]


def test_graze_into_the_negative_flank():
    """x = −A cos(ω(t − 1 ms)): both ends in the gap, onset on the negative flank and
    separation from it within the step."""
    t, onset, flank = crossings(lambda t: -A * jnp.cos(OMEGA * (t - 1e-3)), 1e-3 - 0.1e-3, 1e-3 + 0.13e-3)
    np.testing.assert_allclose(t, [1e-3 - T_GRAZE, 1e-3 + T_GRAZE], rtol=0, atol=1e-15)
    assert list(onset) == [True, False] and list(flank) == [1, 1]


def test_dip_out_of_contact_within_one_step():
    """Both ends in positive contact, x = δ/2 − d + A (1 − cos ωt) dips into the gap
    around t = 0: separation at −arccos(1 − d/A)/ω, onset at +arccos(1 − d/A)/ω."""
    d = 0.2e-3
    t_c = np.arccos(1 - d / A) / OMEGA
    t, onset, flank = crossings(lambda t: HALF - d + A * (1 - jnp.cos(OMEGA * t)), -0.1e-3, 0.12e-3)
    np.testing.assert_allclose(t, [-t_c, t_c], rtol=0, atol=1e-15)
    assert list(onset) == [False, True] and list(flank) == [0, 0]


def test_four_grazes_in_one_step():
    """x = A cos(ωt) over two periods in one step (each quarter step holds one extremum):
    eight crossings, into and out of the positive flank around t = 0 and one period P
    later, and of the negative flank around P/2 and 3P/2, each at ±arccos(δ/(2A))/ω."""
    period = 2 * np.pi / OMEGA
    t, onset, flank = crossings(lambda t: A * jnp.cos(OMEGA * t), -period / 4, 7 * period / 4)
    centres = np.repeat(np.arange(4) * period / 2, 2)
    np.testing.assert_allclose(t, centres + np.tile([-T_GRAZE, T_GRAZE], 4), rtol=0, atol=1e-15)
    assert list(onset) == [True, False] * 4 and list(flank) == [0, 0, 1, 1, 0, 0, 1, 1]


def test_crossing_the_whole_clearance_in_one_step():
    """x falling at v through the clearance within one step: separation from the
    positive flank at x = δ/2, onset on the negative one at x = −δ/2."""
    v = 0.3  # m/s
    t, onset, flank = crossings(lambda t: -v * t, -2 * HALF / v, 3 * HALF / v)
    np.testing.assert_allclose(t, [-HALF / v, HALF / v], rtol=0, atol=1e-18)
    assert list(onset) == [False, True] and list(flank) == [0, 1]


def test_near_graze_and_quiet_step_have_no_crossing():
    assert crossings(lambda t: 0.999 * HALF * jnp.cos(OMEGA * t), -0.1e-3, 0.1e-3)[0].size == 0
    assert crossings(lambda t: 2 * HALF + 0 * t, 0.0, 1e-3)[0].size == 0


def test_end_states_decide_the_ends():
    """A crossing at the very end of a step is the step's when the saved end state says
    so (and the next step's otherwise): `contact_end` overrides the interpolant there."""
    x_of = lambda t: HALF * (1 + t)  # noqa: E731  reaches δ/2 at t = 0
    fn = jax.jit(lambda c: flank_crossings(x_of, -1.0, 0.0, HALF, contact_end=c)[0])
    assert np.isfinite(np.asarray(fn(jnp.array([True, False])))).sum() == 1
    assert np.isfinite(np.asarray(fn(jnp.array([False, False])))).sum() == 0


def test_flank_crossings_vmaps_over_steps():
    steps = jnp.array([[-0.1e-3, 0.13e-3], [0.1e-3, 0.15e-3]])
    times, _ = jax.vmap(lambda s: flank_crossings(lambda t: A * jnp.cos(OMEGA * t), s[0], s[1], HALF))(steps)
    assert times.shape == (2, 2 * PIECES, 2)
    found = np.sort(np.asarray(times)[np.isfinite(np.asarray(times))])
    np.testing.assert_allclose(found, [-T_GRAZE, T_GRAZE], rtol=0, atol=1e-15)



def test_a_retaken_step_is_the_step_diffeqsolve_took():
    """`_as_in_diffeqsolve` gives an implicit solver's root finder the controller's rtol,
    atol and norm, as diffeqsolve does, and keeps a tolerance the root finder was given.
    Kvaerno5 steps re-taken with it from the saved starts of the accepted steps of a stiff,
    nonlinear solve end on the saved ends within 1e-3 of the error tolerance (measured
    8.6e-5: the batched re-take rounds differently)."""
    import diffrax
    import optimistix as optx

    from jaxclunk.solve.crossings import _as_in_diffeqsolve

    def f(t, y, args):
        return jnp.array([-1e4 * y[0] ** 3 + jnp.sin(t), 1e2 * (jnp.cos(y[0]) - y[1]) ** 3 - y[1]])

    term, solver = diffrax.ODETerm(f), diffrax.Kvaerno5()
    ctrl = diffrax.PIDController(rtol=1e-5, atol=1e-7)
    sol = diffrax.diffeqsolve(term, solver, 0.0, 1.0, 1e-4, jnp.array([1.0, 0.0]), stepsize_controller=ctrl,
                              saveat=diffrax.SaveAt(t0=True, steps=True))
    n = int(sol.stats["num_accepted_steps"])
    ts, ys = np.asarray(sol.ts)[: n + 1], np.asarray(sol.ys)[: n + 1]
    assert n >= 50

    ready = _as_in_diffeqsolve(solver, ctrl)
    assert (ready.root_finder.rtol, ready.root_finder.atol, ready.root_finder.norm) == (ctrl.rtol, ctrl.atol, ctrl.norm)

    def one(t0, t1, y0):
        return ready.step(term, t0, t1, y0, None, ready.init(term, t0, t1, y0, None), False)[0]

    retaken = np.asarray(jax.jit(jax.vmap(one))(ts[:-1], ts[1:], ys[:-1]))
    assert np.max(np.abs(retaken - ys[1:]) / (ctrl.atol + ctrl.rtol * np.abs(ys[1:]))) < 1e-3
    given = diffrax.Kvaerno5(root_finder=optx.Newton(rtol=1e-3, atol=1e-4))
    kept = _as_in_diffeqsolve(given, ctrl).root_finder
    assert (kept.rtol, kept.atol, kept.norm) == (1e-3, 1e-4, optx.max_norm)
    assert _as_in_diffeqsolve(diffrax.Tsit5(), ctrl) == diffrax.Tsit5()

@pytest.mark.parametrize("n", [1, 63, 64, 65, 100, 13062, 400_000])
def test_bucket(n):
    size = bucket_size(n)
    assert size >= n and size >= 64
    assert n < 64 or size <= 1.25 * n + 1


# --- measure's arguments -------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"law": "smooth"}, "law must be"),
        ({"law": "smoothed", "method": "dense"}, "method must be one of"),
        ({"law": "exact", "method": "crossings"}, "exact law needs method='events'"),
        ({"law": "smoothed", "method": "events", "surrogates": object()}, "surrogates are accumulated"),
        ({"law": "smoothed", "surrogates": object()}, "surrogates must be a Surrogates"),
        ({"law": "exact", "options": "kvaerno5"}, "options must be a SolverOptions"),
    ],
)
def test_measure_rejects_bad_arguments(kwargs, needle):
    law = kwargs.pop("law")
    with pytest.raises(ValueError, match=needle):
        measure(hill_crest(t1=0.01), law, **kwargs)


def test_crossing_solve_rejects_bad_sample_dt():
    from jaxclunk.solve.crossings import crossing_solve

    with pytest.raises(ValueError, match="sample_dt"):
        crossing_solve(hill_crest(t1=0.01), sample_dt=-1.0)
    with pytest.raises(ValueError, match="options"):
        crossing_solve(hill_crest(t1=0.01), options="rodas5p")


# --- the cache of exported programs ----------------------------------------------------------
@eqx.filter_jit
def _toy(x, scale, power):
    return (scale * x**power, jnp.sum(x))


def test_exported_program_is_written_then_loaded(monkeypatch, tmp_path):
    """First call: traced, exported and written; a later "process" (the in-memory table
    cleared) loads the file without tracing; other static values are another program;
    under a transformation the function runs as it is."""
    monkeypatch.setenv("JAXCLUNK_CACHE_DIR", str(tmp_path / "jax"))
    monkeypatch.setattr(_exported, "_loaded", {})
    toy = _exported.cached_program(_toy)
    x = jnp.arange(4.0)
    out = toy(x, jnp.asarray(2.0), 3)
    np.testing.assert_allclose(out[0], 2 * np.arange(4.0) ** 3)
    assert float(out[1]) == 6.0
    files = list((tmp_path / "jax-exported").glob("*.jaxexport"))
    assert len(files) == 1

    _exported._loaded.clear()
    monkeypatch.setattr(jax.export, "export", lambda *a, **k: pytest.fail("traced again"))
    again = toy(x + 1, jnp.asarray(0.5), 3)  # same shapes and static values: the same program
    np.testing.assert_allclose(again[0], 0.5 * (np.arange(4.0) + 1) ** 3)
    monkeypatch.undo()
    monkeypatch.setenv("JAXCLUNK_CACHE_DIR", str(tmp_path / "jax"))

    toy(x, jnp.asarray(2.0), 2)  # another static power: another program
    assert len(list((tmp_path / "jax-exported").glob("*.jaxexport"))) == 2
    traced = jax.jit(lambda v: toy(v, jnp.asarray(2.0), 2)[0])(x)
    np.testing.assert_allclose(traced, 2 * np.arange(4.0) ** 2)


def test_exported_programs_off_with_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXCLUNK_CACHE_DIR", "off")
    monkeypatch.setattr(_exported, "_loaded", {})
    assert _exported.program_directory() is None
    out = _exported.cached_program(_toy)(jnp.arange(3.0), jnp.asarray(1.0), 1)
    assert float(out[1]) == 3.0 and _exported._loaded == {}


# --- jaxclunk simulate --json -----------------------------------------------------------------
def _simulate_json(*argv):
    """`jaxclunk simulate --json --t1 0.05 ARGV`, parsed."""
    from jaxclunk.cli import main

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["simulate", "--json", "--t1", "0.05", *argv]) == 0
    return json.loads(buffer.getvalue())


@pytest.fixture(scope="module")
def half_tolerance_json():
    """The CLI's solve at --tolerance-scale 0.5, with surrogates: one solve for both tests below."""
    return _simulate_json("--tolerance-scale", "0.5")


def _states_its_solve(out, scale):
    s = out["solver"]
    assert (s["method"], s["solver"], s["n_segments"], s["result"]) == ("crossings", "rodas5p", 1, "successful")
    assert s["rtol"] == pytest.approx(1e-6 * scale, rel=1e-12)  # the scaling itself: exact but for rounding
    assert s["atol_angle"] == pytest.approx(1e-9 * scale, rel=1e-12)
    for mesh in out["meshes"].values():  # 50 ms into the crest both stay on the drive flank
        assert mesh["n_impacts"] == 0 and mesh["first_separation"] is None
        assert mesh["time_in_clearance"] == 0.0


def test_simulate_json_states_its_solve(half_tolerance_json):
    """One smoothed solve whose method, solver and tolerances are in metrics['solver'];
    --tolerance-scale scales `SolverOptions()`, by SIMULATE_TOLERANCE_SCALE by default
    (tolerances are values of the program: both runs are one compiled solve)."""
    from jaxclunk.cli.simulate import SIMULATE_TOLERANCE_SCALE

    assert "surrogates" in half_tolerance_json
    _states_its_solve(half_tolerance_json, 0.5)
    _states_its_solve(_simulate_json(), SIMULATE_TOLERANCE_SCALE)


@pytest.mark.slow  # 30 s: the solve without the accumulators is a program of its own
def test_simulate_json_without_surrogates():
    """--no-surrogates leaves their block out, and the solve is stated as with them."""
    from jaxclunk.cli.simulate import SIMULATE_TOLERANCE_SCALE

    out = _simulate_json("--no-surrogates")
    assert "surrogates" not in out
    _states_its_solve(out, SIMULATE_TOLERANCE_SCALE)


def test_simulate_json_surrogates_come_from_the_same_solve(half_tolerance_json):
    """The 'surrogates' block is `simulate`'s at the same options: the metrics' solve
    carries the accumulators (same steps, same values, to 1e-12: the JSON's rounding)."""
    from jaxclunk.metrics.simulation import simulate
    from jaxclunk.solve.options import SolverOptions

    out = half_tolerance_json
    sim = simulate(hill_crest(t1=0.05), options=SolverOptions().scaled(0.5))
    assert out["solver"]["n_steps"] == int(sim.n_steps)
    assert list(out["surrogates"]) == list(sim.surrogates)
    for name, value in sim.surrogates.items():
        if not np.isfinite(value):  # undefined (no re-engagement within the horizon): null in the JSON
            assert out["surrogates"][name] is None, name
            continue
        assert out["surrogates"][name] == pytest.approx(float(value), rel=1e-12, abs=1e-300), name
    assert out["surrogates"]["vehicle.jerk_lp"] > 0
