"""The hill-crest transient (docs/model.md §6–7): acceptance of the clunk behaviour, smoothed vs
exact law, convergence in ε and in the solver tolerances.

Cost control: every event-driven solve here uses the same number of dense samples and
array-valued (not Python-float) scenario parameters, so all of them share one compiled
segment per law; expensive solves are module-scoped fixtures. The "short" manoeuvre is
the spec's with the tip-out and the brake moved 3.7 s earlier (tip-out and tap at 0.3 s,
release at 0.78 s, horizon 1.3 s): the same events after a shorter quasi-static start.
"""

import numpy as np
import pytest

import jaxclunk  # noqa: F401
from jaxclunk.model.contact import GAP, POS_CLIPPED, POS_CONTACT
from jaxclunk.solve.crossings import crossing_solve
from jaxclunk.metrics.exact import clunk_metrics
from jaxclunk.solve.reference import event_driven_solve
from jaxclunk.scenario.parameters import get_parameter, set_parameters
from jaxclunk.scenario.crest import hill_crest
from jaxclunk.metrics.simulation import simulate
from jaxclunk.solve.options import SolverOptions

MESHES = ("transmission", "final_drive")
RELEASE = 4.48  # s, start of the brake release (docs/model.md §6)
N_SAMPLES = 5000  # dense samples per event-driven solve, whatever its horizon
DEFAULT_EPS = float(get_parameter(hill_crest(), "epsilon"))
SHORT = {"throttle_tip_out_time": 0.3, "brake_tap_time": 0.3, "brake_release_time": 0.78}
FULL = {"throttle_tip_out_time": 4.0, "brake_tap_time": 4.0, "brake_release_time": RELEASE}


def scenario(*, drag=2.0, eps=DEFAULT_EPS, short=False):
    """The crest at `drag` and `eps`, full or short; built as every other test builds a
    crest (`hill_crest(t1=...)`: strongly typed float64 leaves), so its solves share their
    compiled programs with the other files' (a weakly typed `jnp.asarray(5.0)` horizon is
    another program: 15 s of XLA for `simulate` alone)."""
    return set_parameters(hill_crest(t1=1.3 if short else 5.0),
                          {"turbine_drag": drag, "epsilon": eps, **(SHORT if short else FULL)})


def solve(s, law, options=None):
    sol = event_driven_solve(s, law, options=options, sample_dt=float(s.t1 - s.t0) / N_SAMPLES)
    assert sol.ok, sol.result
    return sol, clunk_metrics(s, sol)


@pytest.fixture(scope="module")
def high_drag():
    return solve(scenario(drag=2.0), "exact")


@pytest.fixture(scope="module")
def low_drag():
    return solve(scenario(drag=0.5), "exact")


@pytest.fixture(scope="module")
def high_drag_smoothed():
    return solve(scenario(drag=2.0), "smoothed")


@pytest.fixture(scope="module")
def short_exact():
    return solve(scenario(short=True), "exact")


EPS_SWEEP = (1e-6, 1e-7, 1e-8)  # m


@pytest.fixture(scope="module")
def short_smoothed():
    return {eps: solve(scenario(short=True, eps=eps), "smoothed") for eps in sorted({*EPS_SWEEP, DEFAULT_EPS})}


# --- acceptance: docs/model.md §6 expected behaviour, exact law, D = 2 ----------------------------------
def test_scenario_defaults():
    s = scenario()
    assert float(s.t1) == 5.0 and DEFAULT_EPS <= 1e-7
    times, values = s.brake.knots()
    np.testing.assert_allclose(np.asarray(times), [0, 4.0, 4.1, 4.48, 4.5, 4.55, 4.65])
    np.testing.assert_allclose(np.asarray(values), [0, 0, 1500, 1500, 0, 0, 800])


def test_no_separation_before_brake_release(high_drag):
    """High drag: both meshes stay on the drive flank through the tip-out and the brake
    tap; nothing changes contact before the release."""
    sol, _ = high_drag
    np.testing.assert_array_equal(sol.modes[0], [POS_CONTACT, POS_CONTACT])
    assert all(tr.t >= RELEASE for tr in sol.transitions)
    assert np.all(sol.modes[sol.ts < RELEASE] == POS_CONTACT)


@pytest.mark.parametrize("mesh", MESHES)
def test_first_separation_shortly_after_release(high_drag, mesh):
    sol, m = high_drag
    t_sep = m["meshes"][mesh]["first_separation"]
    assert 4.48 < t_sep < 4.52
    # the drive flank lets go: contact → clipped (the force reaches zero) → gap
    first = [tr for tr in sol.transitions if tr.mesh == mesh][:2]
    assert [(tr.before, tr.after) for tr in first] == [(POS_CONTACT, POS_CLIPPED), (POS_CLIPPED, GAP)]
    assert first[1].t == t_sep


@pytest.mark.parametrize("mesh", MESHES)
def test_several_clunk_events_within_a_quarter_second(high_drag, mesh):
    _, m = high_drag
    events = m["meshes"][mesh]["events"]
    assert sum(e["t"] < 4.75 for e in events) >= 2
    # impacts are single-sided bursts: every event starts after the first separation
    assert all(e["t"] > m["meshes"][mesh]["first_separation"] for e in events)


@pytest.mark.parametrize("mesh", MESHES)
def test_low_drag_gives_more_clunk(high_drag, low_drag, mesh):
    """D = 0.5 damps shuffle less: the gears separate from the tip-out and clunk before
    the brake release, where at D = 2 nothing has separated yet. Compared by what happens
    before the release: the totals over the rattle are chaotic single solves (clunk
    events at D = 0.5, native and AVX2 arithmetic: transmission 22 and 33, final drive 7
    and 6; at D = 2: 7 and 4 in both), a count that moved by half with the last bits.
    Before the release, measured on both paths: transmission 7 and 8 events, final drive
    2 and 2 (the first at 4.302 s, 3.4 cm/s), against none at D = 2."""
    def before_release(solved):
        return [e for e in solved[1]["meshes"][mesh]["events"] if e["t"] < RELEASE]

    assert low_drag[1]["meshes"][mesh]["first_separation"] < RELEASE
    assert len(before_release(low_drag)) >= 1 and before_release(high_drag) == []


def test_group_bursts_reengagement_and_energy():
    """Hand-made onsets: two bursts (gap 5 ms); per burst its first onset's velocity and
    energy and the sum of ½ m v² over its onsets, with m = 2 kg."""
    from jaxclunk.metrics.exact import group_bursts

    onsets = [{"t": 1.000, "velocity": 0.1}, {"t": 1.001, "velocity": 0.3}, {"t": 1.004, "velocity": 0.2},
              {"t": 1.010, "velocity": 0.05}]
    ev = group_bursts(onsets, 5e-3, effective_mass=2.0)
    assert [e["n_onsets"] for e in ev] == [3, 1]
    assert ev[0]["first_velocity"] == 0.1 and ev[0]["velocity"] == 0.3
    assert ev[0]["first_energy"] == pytest.approx(0.01)
    assert ev[0]["energy"] == pytest.approx(0.01 + 0.09 + 0.04)
    assert ev[1]["energy"] == pytest.approx(0.0025) and ev[1]["t"] == 1.010
    assert "energy" not in group_bursts(onsets)[0]  # no effective mass, no energies


@pytest.mark.parametrize("mesh", MESHES)
def test_first_reengagement_is_the_first_onset_after_separation(high_drag, mesh):
    """The first re-engagement is the first onset of the manoeuvre, after the first
    separation and before the rattle; its energy is ½ m_eff v² and the burst energies
    add up to the total impact energy."""
    sol, m = high_drag
    mm = m["meshes"][mesh]
    first = next(tr for tr in sol.transitions if tr.mesh == mesh and tr.is_onset)
    assert mm["first_reengagement_time"] == first.t > mm["first_separation"]
    assert mm["first_reengagement_velocity"] == abs(first.velocity) > 0
    energies = [e["energy"] for e in mm["events"]]
    assert sum(energies) == pytest.approx(mm["impact_energy"], rel=1e-12)
    m_eff = mm["first_reengagement_energy"] / (0.5 * mm["first_reengagement_velocity"] ** 2)
    assert mm["events"][0]["first_energy"] == mm["first_reengagement_energy"]
    assert all(e["first_energy"] == pytest.approx(0.5 * m_eff * e["first_velocity"] ** 2) for e in mm["events"])
    # published numbers of the issue (exact reference, D = 2): final drive 0.222 m/s at 4.523 s
    if mesh == "final_drive":
        assert mm["first_reengagement_velocity"] == pytest.approx(0.222, abs=2e-3)
        assert mm["first_reengagement_time"] == pytest.approx(4.5231, abs=5e-4)


@pytest.fixture(scope="module")
def full_crest_surrogates():
    """The smoothed solve with the online surrogates (package defaults: Rodas5P) at D = 2 and 0.5."""
    return {drag: simulate(scenario(drag=drag)) for drag in (2.0, 0.5)}


@pytest.mark.parametrize("mesh", MESHES)
@pytest.mark.parametrize("drag", [2.0, 0.5])
def test_first_reengagement_surrogate_matches_exact(high_drag, low_drag, full_crest_surrogates, mesh, drag):
    """The differentiable first re-engagement (surrogates.py) against the exact
    reference on the full crest: velocity within 5 %, time within 0.5 ms. Measured:
    D = 2 transmission 0.02124 / 0.02129 m/s, final drive 0.2220 / 0.2220; D = 0.5
    0.00339 / 0.00350 (at 3.5 mm/s the band's 0.3 µm before the flank shows) and 0.03361 /
    0.03364 m/s."""
    exact = (high_drag if drag == 2.0 else low_drag)[1]["meshes"][mesh]
    sim = full_crest_surrogates[drag]
    assert bool(sim.ok)
    v = float(sim.surrogates[f"{mesh}.first_reengagement_velocity"])
    t = float(sim.surrogates[f"{mesh}.first_reengagement_time"])
    assert v == pytest.approx(exact["first_reengagement_velocity"], rel=0.05)
    assert abs(t - exact["first_reengagement_time"]) < 5e-4
    e = float(sim.surrogates[f"{mesh}.first_reengagement_energy"])
    assert e == pytest.approx(exact["first_reengagement_energy"], rel=0.10)


# --- smoothed vs exact, default ε -----------------------------------------------------------
def _event_times(m, mesh):
    return np.array([e["t"] for e in m["meshes"][mesh]["events"]])


def _compare_events(exact, smoothed, mesh, tol_t=2e-3):
    te, ts = _event_times(exact, mesh), _event_times(smoothed, mesh)
    assert te.size == ts.size, (te, ts)
    assert np.max(np.abs(te - ts)) < tol_t, (te, ts)


def _compare_peak(exact, smoothed, mesh, rel=0.10):
    ve = exact["meshes"][mesh]["peak_impact_velocity"]
    vs = smoothed["meshes"][mesh]["peak_impact_velocity"]
    assert vs == pytest.approx(ve, rel=rel)


#: Events lighter than this fraction of the mesh's peak impact velocity are taps.
TAP_FRACTION = 0.25


@pytest.mark.parametrize("mesh", MESHES)
def test_smoothed_clunk_events_match_exact(high_drag, high_drag_smoothed, mesh):
    """Clunk events of the full manoeuvre at the default ε: the clunks themselves (events
    at ≥ 25 % of the peak impact velocity) one for one, within 2 ms and 10 % in velocity;
    the light taps of the settling rattle with at most one difference.

    Measured at ε = 1 nm (exact / smoothed): transmission clunks at 4.5239 s (0.190 /
    0.190 m/s) and 4.5507 s (0.2046 / 0.2046 m/s), 0.02 ms apart; final drive 4.5231 s
    (0.222 / 0.222) and 4.5471 s (0.206 / 0.217), 0.06 ms apart. Taps (0.3–5 cm/s, 4.51 s
    and 4.64–4.68 s): final drive the same 2 within 0.07 ms; transmission 5 exact against
    4 smoothed — the 1 cm/s tap at 4.6658 s is missing and the 3.8 cm/s tap at 4.6751 s
    comes 2.05 ms late. The explanation: 130 ms into the rattle the teeth drift across
    the clearance at cm/s, and where they arrive depends on the µm of the bounces before
    (at ε = 10 nm the taps differed as much, in other places). So for taps: every
    smoothed tap within 5 ms of an exact one, and at most one exact tap unmatched."""
    ev_e = high_drag[1]["meshes"][mesh]["events"]
    ev_s = high_drag_smoothed[1]["meshes"][mesh]["events"]
    peak = high_drag[1]["meshes"][mesh]["peak_impact_velocity"]
    hard_e = [e for e in ev_e if e["velocity"] >= TAP_FRACTION * peak]
    hard_s = [e for e in ev_s if e["velocity"] >= TAP_FRACTION * peak]
    assert len(hard_e) == len(hard_s) >= 2, (hard_e, hard_s)
    for a, b in zip(hard_e, hard_s):
        assert abs(a["t"] - b["t"]) < 2e-3, (a, b)
        assert b["velocity"] == pytest.approx(a["velocity"], rel=0.10), (a, b)
    taps_e = np.array([e["t"] for e in ev_e if e["velocity"] < TAP_FRACTION * peak])
    taps_s = np.array([e["t"] for e in ev_s if e["velocity"] < TAP_FRACTION * peak])
    assert abs(taps_e.size - taps_s.size) <= 1, (taps_e, taps_s)
    for t in taps_s:
        assert np.min(np.abs(taps_e - t)) < 5e-3, (t, taps_e)
    unmatched = [t for t in taps_e if np.min(np.abs(taps_s - t), initial=np.inf) >= 5e-3]
    assert len(unmatched) <= 1, (taps_e, taps_s)


@pytest.mark.parametrize("mesh", MESHES)
def test_smoothed_peak_impact_velocity_matches_exact(high_drag, high_drag_smoothed, mesh):
    """Peak impact velocity per mesh within 10 % (default ε, reference tolerances).

    Measured at ε = 1 nm: transmission 0.2046 smoothed vs 0.2046 m/s exact, final drive
    0.2220 vs 0.2220 (at ε = 10 nm the transmission was 0.183, −10.6 %: one extra 3 cm/s
    bounce in the first burst sent the second clunk in at 0.155 instead of 0.205 m/s).
    The peak needs the reference tolerances: at `SolverOptions()` the exact law gives
    0.249 m/s (0.238 at ×0.5, 0.205 at ×0.1, 0.204 at ×0.01)."""
    _compare_peak(high_drag[1], high_drag_smoothed[1], mesh)


@pytest.mark.parametrize("mesh", MESHES)
def test_smoothed_first_separation_matches_exact(high_drag, high_drag_smoothed, mesh):
    t_e = high_drag[1]["meshes"][mesh]["first_separation"]
    t_s = high_drag_smoothed[1]["meshes"][mesh]["first_separation"]
    assert abs(t_s - t_e) < 1e-4


@pytest.mark.parametrize("mesh", MESHES)
def test_short_manoeuvre_smoothed_matches_exact(short_exact, short_smoothed, mesh):
    """The short manoeuvre (first bursts only): event times within 2 ms, peak impact
    velocity within 10 %, at the default ε."""
    _compare_events(short_exact[1], short_smoothed[DEFAULT_EPS][1], mesh)
    _compare_peak(short_exact[1], short_smoothed[DEFAULT_EPS][1], mesh)


# --- one solve with crossings located afterwards (jaxclunk.solve.crossings) vs the event loop ---------
@pytest.fixture(scope="module")
def short_crossings():
    """The short manoeuvre, smoothed, default ε, in one solve at the event loop's options
    (`REFERENCE_OPTIONS`) and samples."""
    s = scenario(short=True)
    sol = crossing_solve(s, sample_dt=float(s.t1 - s.t0) / N_SAMPLES)
    assert sol.ok, sol.result
    return sol, clunk_metrics(s, sol)


def test_crossings_match_event_driven_transitions(short_smoothed, short_crossings):
    """The one solve locates the contact changes the event loop stops at, before the rattle
    makes them a chaotic function of the arithmetic: per mesh the first separation and the
    first re-engagement, one for one, same modes. They differ only by the solver's error
    (the two step sequences): measured 5.2e-10 s at the separations, 4.7e-9 s and 2.6e-8 s
    at the re-engagements; ẋ within 3.8e-6 relative at the separations (a slow 1 mm/s)
    and 3.2e-7 at the re-engagements; bounds 4-6x those. From the second
    bounce on the bursts diverge (ẋ 4e-4 apart at the fourth transition of the
    transmission, growing), so later transitions are compared by neither time nor count:
    both see the rattle (58 transitions each, measured; at least 10 asserted)."""
    events, crossings = short_smoothed[DEFAULT_EPS][0], short_crossings[0]
    assert crossings.info["mode_inconsistencies"] == 0
    assert crossings.info["interpolant_mismatch"] < 1e-2  # re-taken steps end where the solve's did
    assert len(events.transitions) >= 10 and len(crossings.transitions) >= 10
    for mesh in MESHES:
        ev = [tr for tr in events.transitions if tr.mesh == mesh][:2]
        cr = [tr for tr in crossings.transitions if tr.mesh == mesh][:2]
        assert [(tr.before, tr.after) for tr in cr] == [(tr.before, tr.after) for tr in ev]
        assert ev[0].is_separation and not ev[1].is_separation
        assert abs(cr[0].t - ev[0].t) < 2e-9, mesh
        assert abs(cr[1].t - ev[1].t) < 1e-7, mesh
        for a, b, bound in zip(cr, ev, (2e-5, 2e-6)):
            assert abs(a.velocity - b.velocity) < bound * abs(b.velocity), mesh


@pytest.mark.parametrize("mesh", MESHES)
def test_crossings_match_event_driven_metrics(short_smoothed, short_crossings, mesh):
    """The docs/model.md §7 metrics of both before the rattle: first separation and first
    re-engagement time, velocity and energy (bounds as in the transitions' test; the energy
    goes with ẋ²). The totals over the rattle (counts, energy, peaks, time in clearance)
    are chaotic (their class on the crest, `jaxclunk.scenario.preset_names.CREST_METRIC_CLASSES`) and are not compared one solve
    against one solve: both only have to see it (measured 17 and 12 impacts)."""
    a, b = short_crossings[1], short_smoothed[DEFAULT_EPS][1]
    ma, mb = a["meshes"][mesh], b["meshes"][mesh]
    assert ma["first_separation"] == pytest.approx(mb["first_separation"], abs=2e-9)
    assert ma["first_reengagement_time"] == pytest.approx(mb["first_reengagement_time"], abs=1e-7)
    assert ma["first_reengagement_velocity"] == pytest.approx(mb["first_reengagement_velocity"], rel=2e-6)
    assert ma["first_reengagement_energy"] == pytest.approx(mb["first_reengagement_energy"], rel=4e-6)
    assert ma["n_impacts"] >= 3 and mb["n_impacts"] >= 3


# --- convergence in ε -------------------------------------------------------------------------
@pytest.mark.parametrize("mesh", MESHES)
def test_time_in_clearance_converges_in_eps(short_exact, short_smoothed, mesh):
    """|T_clear(ε) − T_clear(exact)| falls over two decades of ε (1e-6 → 1e-8 m), by at
    least 5× per decade (about linearly or faster)."""
    t_exact = short_exact[1]["meshes"][mesh]["time_in_clearance"]
    errors = [abs(short_smoothed[eps][1]["meshes"][mesh]["time_in_clearance"] - t_exact)
              for eps in EPS_SWEEP]
    assert errors[0] > 1e-4  # visible at ε = 1 µm, the static mesh deflection's scale
    assert errors[1] < errors[0] / 5
    assert errors[2] < errors[1] / 5


# --- convergence in the solver tolerances (smoothed, online surrogates) ------------------------
@pytest.fixture(scope="module")
def surrogates_by_tolerance():
    s = scenario(short=True)
    out = {}
    for factor in (1.0, 0.5, 0.01):
        sim = simulate(s, options=SolverOptions().scaled(factor))
        assert bool(sim.ok)
        out[factor] = {k: float(v) for k, v in sim.surrogates.items()}
    return out


def test_surrogates_converged_in_tolerance(surrogates_by_tolerance):
    """Halving rtol and every atol changes each pre-rattle surrogate (first re-engagement
    of both meshes, the jerk moment) by less than 2 % (tolerance: the 2 % the defaults
    promise; measured up to 0.2 %). The rattle totals (`metric_class` "chaotic") are one
    chaotic solve each: a tolerance change moves them by their spread (the transmission's
    onsets 16.27 -> 15.97 here, 15.81 under SSE4.2), so they are only required to be seen
    (finite, > 0); their statistics are checked in test_smoothing and test_same_answer."""
    from jaxclunk.metrics.names import metric_class
    from jaxclunk.scenario.crest import hill_crest

    base, half = surrogates_by_tolerance[1.0], surrogates_by_tolerance[0.5]
    assert set(base) == set(half) and len(base) == 2 * 7 + 1  # seven per mesh, and the vehicle's
    pre_rattle = [name for name in base if metric_class(name, hill_crest()) != "chaotic"]
    assert len(pre_rattle) == 2 * 3 + 1
    for name in base:
        assert np.isfinite(base[name]) and base[name] > 0, name
    for name in pre_rattle:
        assert half[name] == pytest.approx(base[name], rel=0.02), name


def test_jerk_moment_integrated_by_the_dynamics_steps(surrogates_by_tolerance):
    """The jerk moment is left out of the step-size control (`Surrogates.atol`): the
    steps the dynamics take integrate it, so its Lᵖ mean agrees with a solve at 100x
    tighter tolerances to 1e-4 (measured 5.9e-6: 106.57127 against 106.57065 m/s³)."""
    base, tight = surrogates_by_tolerance[1.0], surrogates_by_tolerance[0.01]
    assert tight["vehicle.jerk_lp"] == pytest.approx(base["vehicle.jerk_lp"], rel=1e-4)
