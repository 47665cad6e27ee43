"""Energy balance: external work = ΔT + ΔV + dissipation (jaxclunk.metrics.energy)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.model import contact
from jaxclunk.metrics import energy
from jaxclunk.model.assembled import assemble
from jaxclunk.solve import absolute, external_torques, quasi_static_state, unflatten
from jaxclunk.model.elements import Inertia, Shaft
from jaxclunk.scenario.excitations import EngineMap, FiringHarmonics, Hill, PiecewiseLinear, ThrottleProfile, TurbineDrag
from jaxclunk.model.assembly import Model
from jaxclunk.scenario.scenario import Scenario
from jaxclunk.scenario.crest import hill_crest
from jaxclunk.scenario.parameters import set_parameters

TOLERANCE = 1e-3  # acceptance: |residual| below 1e-3 of the input work


def short_hill_crest():
    """The hill crest compressed into 1.3 s: tip-out at 0.3 s, brake tap 0.3–0.78 s,
    release and brake-and-hold, with the same separations and impacts."""
    s = hill_crest(t1=1.3)
    return set_parameters(
        s, {"throttle_tip_out_time": 0.3, "brake_tap_time": 0.3, "brake_release_time": 0.78}
    )


# --- pieces ---------------------------------------------------------------------------
def test_softplus_integral_closed_form():
    z = jnp.array([-50.0, -5.0, -0.3, 0.0, 0.7, 5.0, 60.0])
    f = energy.softplus_integral(z)
    sp = lambda u: np.logaddexp(0.0, u)  # noqa: E731
    ref = [quad(sp, -80.0, float(v), limit=200, epsabs=1e-14, epsrel=1e-13)[0] for v in z]
    np.testing.assert_allclose(np.asarray(f), ref, rtol=1e-11, atol=1e-14)
    assert float(energy.softplus_integral(0.0)) == pytest.approx(np.pi**2 / 12, rel=1e-14)
    np.testing.assert_allclose(jax.vmap(jax.grad(energy.softplus_integral))(z), sp(np.asarray(z)), rtol=1e-13)


@pytest.mark.parametrize("law", energy.LAWS)
def test_lash_potential_is_the_integral_of_the_force_at_rest(law):
    mesh = hill_crest().model.element("final_drive_mesh")
    eps = 1e-8
    half = 0.5 * float(mesh.lash)
    u = np.concatenate([np.linspace(-60, 60, 121), [400.0, -400.0]]) * eps
    x = jnp.asarray(np.concatenate([half + u, -half + u, [0.0]]))
    dV = jax.vmap(jax.grad(lambda v: energy.lash_potential(law, mesh, v, eps)))(x)
    F0 = jax.vmap(lambda v: energy.lash_elastic_force(law, mesh, v, eps))(x)
    scale = float(mesh.stiffness) * eps
    np.testing.assert_allclose(np.asarray(dV), np.asarray(F0), atol=1e-9 * scale, rtol=1e-10)
    V = jax.vmap(lambda v: energy.lash_potential(law, mesh, v, eps))(x)
    assert np.all(np.asarray(V) >= 0.0)
    assert float(V[-1]) < 1e-20  # zero in the middle of the clearance
    # deep in contact both laws store ½ k g² up to O(k ε²)
    g = 400 * eps
    V_deep = float(energy.lash_potential(law, mesh, half + g, eps))
    assert V_deep == pytest.approx(0.5 * float(mesh.stiffness) * g**2, abs=3 * float(mesh.stiffness) * eps**2)
    # and the smoothed potential agrees with a direct quadrature of its force
    if law == "smoothed":
        force = jax.jit(lambda v: energy.lash_elastic_force(law, mesh, v, eps))  # quad calls it ~10⁴ times
        for xv in (half - 3 * eps, half + 2 * eps, half + 30 * eps):
            ref = quad(lambda v: float(force(v)), half - 60 * eps, xv,
                       epsabs=0, epsrel=1e-11, limit=200)[0]
            assert float(energy.lash_potential(law, mesh, xv, eps)) == pytest.approx(ref, rel=1e-8)


@pytest.mark.parametrize("law", energy.LAWS)
def test_lash_dissipation_is_never_negative(law):
    """D = (F(x, ẋ) − F(x, 0)) ẋ ≥ 0: the exact law (including its clipped modes) and the
    smoothed law dissipate, they never feed energy in."""
    mesh = hill_crest().model.element("transmission_mesh")
    k, c, lash, eps = float(mesh.stiffness), float(mesh.damping), float(mesh.lash), 1e-8
    rng = np.random.default_rng(0)
    x = 0.5 * lash * np.sign(rng.normal(size=4000)) + rng.normal(size=4000) * 30 * eps
    xd = rng.normal(size=4000) * 0.05
    if law == "exact":
        F = contact.exact_lash_force_stateless(x, xd, k, c, lash)
    else:
        F = contact.smoothed_lash_force(x, xd, k, c, lash, eps)
    F0 = jax.vmap(lambda v: energy.lash_elastic_force(law, mesh, v, eps))(jnp.asarray(x))
    D = (np.asarray(F) - np.asarray(F0)) * xd
    assert D.min() >= -1e-12 * np.abs(np.asarray(F) * xd).max()


def test_source_powers_add_up_to_the_external_torques():
    s = hill_crest()
    m = s.model
    y0, _ = quasi_static_state(s)
    y = unflatten(m.n_dofs, y0)
    q, qd, pos, wbar = y.q, y.qd, y.position, y.mean_speed
    rng = np.random.default_rng(1)
    for t in (0.0, 4.05, 4.1, 4.3, 4.49, 4.6, 4.9):
        qq = q.at[0].add(rng.uniform(0, 7))  # harmonic phase
        qqd = qd * (1 + 0.01 * rng.normal(size=qd.shape))
        theta, omega = absolute(assemble(m), qq, qqd)
        p = pos + rng.uniform(-10, 60)
        wb = wbar * (1 + 0.01 * rng.normal())
        tau, _, _ = external_torques(s, jnp.asarray(t), theta, omega, p, wb)
        P = energy.source_powers(s, jnp.asarray(t), theta, omega, p, wb)
        assert float(jnp.sum(P)) == pytest.approx(float(tau @ omega), rel=1e-12, abs=1e-9)


def test_rejects_unknown_law_and_exact_without_events():
    s = short_hill_crest()
    with pytest.raises(ValueError, match="law"):
        energy.energy_balance(s, "linear")
    with pytest.raises(ValueError, match="event"):
        energy.energy_balance(s, "exact", events=False)


# --- analytic check: a free two-inertia shaft ---------------------------------------
def free_shaft_scenario(law="smoothed"):
    """Two inertias on a damped shaft, decelerated by a brake on one of them until
    t = 0.01 s, then released: no further external torque, so the strain energy of
    the braked twist must all be dissipated (ζ = 0.1 at 71 Hz: gone within 1 s)."""
    J1 = J2 = 0.1
    k = 1e4
    c = 2 * 0.1 * np.sqrt(k * J1 * J2 / (J1 + J2))
    model = Model([Inertia("a", J1), Inertia("b", J2)], [Shaft("shaft", "a", "b", k, c)], reference="b")
    return Scenario(
        model=model,
        engine=EngineMap([0.0, 100.0], [0.0, 10000.0], np.zeros((2, 2))),
        harmonics=FiringHarmonics(fraction=0.0, offset=0.0),
        throttle=ThrottleProfile(),
        brake=PiecewiseLinear([0.0, 0.01, 0.01], [100.0, 100.0, 0.0]),
        hill=Hill(height=0.0),
        turbine_drag=TurbineDrag(drag=0.0),
        rolling_radius=0.3,
        road_load=0.0,
        initial_speed=3.0,
        initial_position=0.0,
        t0=0.0,
        t1=1.0,
        epsilon=1e-8,
        engine_node="a",
        brake_nodes=("a",),
        wheel_node="b",
    ), (J1, J2, k, c)


def test_free_shaft_dissipates_its_initial_strain_energy():
    s, (J1, J2, k, c) = free_shaft_scenario()
    r = energy.energy_balance(s, "smoothed", atol_energy=1e-9)
    assert r["result"] == "successful"
    twist = 100.0 * J2 / ((J1 + J2) * k)  # braked quasi-static twist [rad]
    strain = 0.5 * k * twist**2  # 0.125 J
    assert r["potential_initial"] == pytest.approx(strain, rel=1e-12)
    assert r["potential_final"] < 1e-12 * strain
    assert r["dissipated"]["shaft"] == pytest.approx(strain, rel=1e-6)
    assert r["relative_residual"] < 1e-8


def test_series_on_a_grid():
    s, _ = free_shaft_scenario()
    r = energy.energy_balance(s, "smoothed", sample_dt=0.05, atol_energy=1e-9)
    ts, series = r["ts"], r["series"]
    assert ts[0] == 0.0 and ts[-1] == 1.0 and ts.shape == (21,)
    assert series["residual"].shape == ts.shape
    assert np.all(np.abs(series["residual"]) < 1e-6 * r["input_work"])
    assert series["residual"][-1] == pytest.approx(r["residual"])
    D = series["dissipated_by_element"].sum(1)
    assert np.all(np.diff(D) >= -1e-10 * D[-1])  # non-decreasing, up to solver noise
    assert series["potential_by_element"].shape == (21, 1)


# --- the hill crest ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_balances():
    """Both laws on the shortened manoeuvre, computed once for the module."""
    s = short_hill_crest()
    return {law: energy.energy_balance(s, law) for law in energy.LAWS}


@pytest.mark.parametrize("law", energy.LAWS)
def test_short_hill_crest_balance(short_balances, law):
    r = short_balances[law]
    assert r["result"] == "successful"
    if law == "exact":
        assert r["n_transitions"] > 10  # separations and impacts happened
    assert r["relative_residual"] < TOLERANCE
    # the terms are all there and of the expected sign
    assert r["external"]["engine"] > 0 and r["external"]["brake"] < 0 and r["external"]["road_load"] < 0
    assert r["external"]["gradient"] < 0  # climbing
    assert all(d >= -1e-9 for d in r["dissipated"].values())
    assert r["dissipated"]["transmission_mesh"] > 0 and r["dissipated"]["final_drive_mesh"] > 0
    assert abs(r["gravity_mismatch"]) < 1e-6 * abs(r["external"]["gradient"])
    total = r["external_total"] - (r["delta_kinetic"] + r["delta_potential"] + r["dissipated_total"])
    assert total == pytest.approx(r["residual"], abs=1e-9 * r["input_work"])
    assert r["input_work"] == pytest.approx(sum(abs(w) for w in r["external"].values()))


def test_short_hill_crest_laws_agree(short_balances):
    """At the default ε the smoothed law's energy terms match the exact law's."""
    exact, smoothed = short_balances["exact"], short_balances["smoothed"]
    for key in ("delta_kinetic", "external_total"):
        assert smoothed[key] == pytest.approx(exact[key], rel=1e-6)
    assert smoothed["dissipated_total"] == pytest.approx(exact["dissipated_total"], rel=1e-3)


#: The smoothed law in the event loop is slow (40 s: a segment program of its own): the
#: default run closes the balance of the smoothed law in one solve and of the exact law in
#: the event loop, the two pieces it combines.
@pytest.mark.parametrize("law,events", [("exact", None), ("smoothed", None),
                                        pytest.param("smoothed", True, marks=pytest.mark.slow)])
def test_full_hill_crest_balance(law, events):
    r = energy.energy_balance(hill_crest(), law, events=events)
    assert r["result"] == "successful"
    assert r["relative_residual"] < TOLERANCE
    assert all(d >= -1e-9 for d in r["dissipated"].values())
    assert abs(r["gravity_mismatch"]) < 1e-6 * abs(r["external"]["gradient"])
