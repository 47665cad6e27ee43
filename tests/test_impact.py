"""Analytic single-impact tests of the lash machinery on a two-inertia gear pair.

The system is the transmission mesh of the preset on its own: driving gear J_a =
2.36e-3 kg m², driven gear J_b = 6.60e-3 kg m², r_a = 25.08 mm, n = 1.47, k = 5e8 N/m,
δ = 2 mm, wrapped in a `Scenario` with every excitation switched off (zero engine map,
no harmonics, brake or turbine drag, flat road, no road load). The relative motion
x = r_a θ_a − r_b θ_b then obeys

    m_eff ẍ = −F(x, ẋ),     m_eff = 1 / (r_a²/J_a + r_b²/J_b) = 2.116 kg,

so free flight is uniform motion and a flank contact is a linear spring-dashpot
oscillator. The solves are the package's own (`event_driven_solve`, exact law and
smoothed law); only the initial state is prescribed (x₀, ẋ₀) instead of the
quasi-static rule of docs/model.md §6, by substituting `reference.quasi_static_state`.
"""

import diffrax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxclunk
from jaxclunk.model import contact
from jaxclunk.solve import reference
from jaxclunk.model.contact import GAP, POS_CLIPPED, POS_CONTACT
from jaxclunk.model.assembled import assemble
from jaxclunk.solve import absolute, deformations, unflatten
from jaxclunk.scenario.excitations import EngineMap, FiringHarmonics, Hill, PiecewiseLinear, TurbineDrag
from jaxclunk.solve.reference import event_driven_solve
from jaxclunk.scenario.scenario import Scenario
from jaxclunk.solve.options import SolverOptions

J_A, J_B = 2.36e-3, 6.60e-3
R_A, RATIO = 25.08e-3, 1.47
K, C_DEFAULT, LASH = 5e8, 1000.0, 2e-3
HALF = 0.5 * LASH
M_EFF = 1.0 / (R_A**2 / J_A + (RATIO * R_A) ** 2 / J_B)
OMEGA = np.sqrt(K / M_EFF)
ZETA_TM = C_DEFAULT / (2 * np.sqrt(K * M_EFF))  # damping ratio of the transmission mesh contact
WHEEL_SPEED = 40.0  # rad/s, rigid-body rotation of the pair (irrelevant to x)

#: tight tolerances for the exact-law checks at 1e-6
TIGHT = SolverOptions(rtol=1e-10, atol_angle=1e-13, atol_speed=1e-9, atol_position=1e-9, dt0=1e-7)


def gear_pair(c=C_DEFAULT, *, t1, epsilon=1e-7):
    model = jaxclunk.Model(
        [jaxclunk.Inertia("driving", J_A), jaxclunk.Inertia("driven", J_B)],
        [jaxclunk.GearMesh("transmission_mesh", "driving", "driven", base_radius=R_A, ratio=RATIO,
                           stiffness=K, damping=c, lash=LASH)],
    )
    return Scenario(
        model=model,
        engine=EngineMap([0.0, 100.0], [0.0, 10000.0], np.zeros((2, 2))),
        harmonics=FiringHarmonics(fraction=0.0, offset=0.0),
        throttle=PiecewiseLinear([0.0], [0.0], name="throttle"),
        brake=PiecewiseLinear([0.0], [0.0], name="brake"),
        hill=Hill(height=0.0),
        turbine_drag=TurbineDrag(drag=0.0),
        rolling_radius=0.3,
        road_load=0.0,
        initial_speed=0.3 * WHEEL_SPEED,
        initial_position=0.0,
        t0=0.0,
        t1=jnp.asarray(t1, dtype=float),  # arrays, not Python floats: filter_jit would
        epsilon=jnp.asarray(epsilon, dtype=float),  # compile once per distinct value
        engine_node="driving",
        brake_nodes=("driven",),
        wheel_node="driven",
    )


def initial_state(scenario, x0, v0):
    """Base state with mesh deflection x₀ [m] and rate v₀ [m/s], the pair turning at
    WHEEL_SPEED: in twist coordinates x = r_a q_driving (q_driven is the reference)."""
    q = jnp.array([x0 / R_A, 0.0])
    qd = jnp.array([v0 / R_A, WHEEL_SPEED])
    _, omega = absolute(assemble(scenario.model), q, qd)
    return jnp.concatenate([q, qd, jnp.array([0.0, omega[0]])])


def solve(scenario, x0, v0, law, options=TIGHT):
    y0 = initial_state(scenario, x0, v0)
    s0 = unflatten(scenario.model.n_dofs, y0)
    x, xd = deformations(assemble(scenario.model), s0.q, s0.qd)
    assert float(x[0]) == pytest.approx(x0, rel=1e-12) and float(xd[0]) == pytest.approx(v0, rel=1e-12)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reference, "quasi_static_state", lambda sc, *a, **kw: (y0, jnp.asarray(0.0)))
        # 201 dense samples whatever the horizon: one compiled segment per law
        sol = event_driven_solve(scenario, law, options=options, sample_dt=float(scenario.t1) / 200)
    assert sol.ok, sol.result
    return sol


def test_effective_mass_and_oscillator_constants():
    assert M_EFF == pytest.approx(2.116, abs=1e-3)
    assert OMEGA == pytest.approx(15370.0, rel=1e-4)
    assert ZETA_TM == pytest.approx(0.01537, rel=1e-3)


# --- (a) free flight across the clearance -------------------------------------------------
V_FLIGHT = 0.1  # m/s
X0_FLIGHT = -HALF + 1e-6  # 1 µm inside the gap from the coast flank (10 ε)
T_FLIGHT = (HALF - X0_FLIGHT) / V_FLIGHT  # 0.01999 s


EPSILONS = [1e-7, 1e-8]  # m: the scale the brief names and the package default (hill_crest)


@pytest.fixture(scope="module")
def flights():
    out = {"exact": solve(gear_pair(t1=T_FLIGHT + 1e-4), X0_FLIGHT, V_FLIGHT, "exact")}
    for eps in EPSILONS:
        out[eps] = solve(gear_pair(t1=T_FLIGHT + 1e-4, epsilon=eps), X0_FLIGHT, V_FLIGHT, "smoothed")
    return out


def test_free_flight_exact(flights):
    """No force in the clearance: x = x₀ + v t, the drive flank is met at (δ/2 − x₀)/v."""
    sol = flights["exact"]
    onset = sol.transitions[0]
    # the pair is a driveline of its own: its mesh goes by its element name
    assert (onset.before, onset.after, onset.mesh) == (GAP, POS_CONTACT, "transmission_mesh")
    assert onset.t == pytest.approx(T_FLIGHT, rel=1e-6)
    assert onset.velocity == pytest.approx(V_FLIGHT, rel=1e-9)
    # dense samples before the impact follow the straight line
    before = sol.ts < T_FLIGHT
    x = sol.ys[before, 0] * R_A
    np.testing.assert_allclose(x, X0_FLIGHT + V_FLIGHT * sol.ts[before], rtol=0, atol=1e-12)
    assert sol.mode_time["transmission_mesh"][GAP] == pytest.approx(T_FLIGHT, rel=1e-6)


@pytest.mark.parametrize("eps", EPSILONS)
def test_free_flight_smoothed(flights, eps):
    sol = flights[eps]
    onset = sol.transitions[0]
    assert (onset.before, onset.after) == (GAP, POS_CONTACT)
    assert onset.t == pytest.approx(T_FLIGHT, rel=1e-2)
    assert onset.velocity == pytest.approx(V_FLIGHT, rel=1e-2)


# --- (b) restitution of the unclipped spring-dashpot --------------------------------------
def unclipped_restitution(zeta):
    return np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))


def clipped_restitution(zeta):
    """See `test_clipped_restitution_exact`."""
    return np.exp(-zeta * (np.pi - 2 * np.arcsin(zeta)) / np.sqrt(1 - zeta**2))


def _linear_contact(t, y, c):
    x, xd = y
    F = contact.exact_lash_force(x, xd, K, c, LASH, POS_CONTACT)
    return jnp.stack([xd, -F / M_EFF])


def _returned(t, y, args, **kw):
    return y[0] - HALF


_RETURN_EVENT = diffrax.Event(_returned, root_finder=optx.Newton(rtol=1e-12, atol=1e-18))


@pytest.mark.parametrize("zeta", [ZETA_TM, 0.3])
def test_unclipped_spring_dashpot_restitution(zeta):
    """The linear contact force of the exact law's contact mode, F = k (x − δ/2) + c ẋ,
    *without* the no-pull clip, held until x returns to δ/2: the classic
    e = exp(−ζ π / √(1 − ζ²)) after a contact of half a damped period π/ω_d.
    (Integrated here with diffrax directly: the package's exact law always clips.)"""
    c = 2 * zeta * np.sqrt(K * M_EFF)
    v = 0.1
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_linear_contact), diffrax.Kvaerno5(), t0=0.0, t1=1e-3, dt0=1e-8,
        y0=jnp.array([HALF + 1e-12, v]), args=jnp.asarray(c),
        stepsize_controller=diffrax.PIDController(rtol=1e-11, atol=1e-16),
        event=_RETURN_EVENT, max_steps=100000,
    )
    t_exit, (x_exit, v_exit) = float(sol.ts[-1]), np.asarray(sol.ys[-1])
    omega_d = OMEGA * np.sqrt(1 - zeta**2)
    assert t_exit == pytest.approx(np.pi / omega_d, rel=1e-6)
    assert -v_exit / v == pytest.approx(unclipped_restitution(zeta), rel=1e-6)
    # the clip lets the flanks part earlier and faster than the linear law
    assert clipped_restitution(zeta) > unclipped_restitution(zeta)


# --- (c) restitution with the no-pull clip ------------------------------------------------
V_IMPACT = 0.1  # m/s
LEAD = 1e-3  # s of free flight before the impact
X0_IMPACT = HALF - V_IMPACT * LEAD


def clipped_bounce(zeta):
    """Closed form of one impact under the exact (clipped) law.

    With u = x − δ/2 the penetration, the contact phase is the damped oscillator
    u'' + 2ζω u' + ω² u = 0, u(0) = 0, u'(0) = v (ω² = k/m_eff, 2ζω = c/m_eff, ζ < 1):

        u = (v/ω_d) e^{−ζωt} sin ω_d t,   u' = v e^{−ζωt} [cos ω_d t − (ζω/ω_d) sin ω_d t].

    The no-pull clip ends the contact when k u + c u' = 0, i.e. u'/u = −ω/(2ζ). With
    u'/u = ω_d cot(ω_d t) − ζω this is cot φ = (2ζ² − 1)/(2ζ√(1 − ζ²)) for φ = ω_d t;
    writing ζ = sin β, the right side is −cos 2β / sin 2β, so φ = π − 2β:

        t_e = (π − 2 arcsin ζ) / ω_d.

    There cos φ = −(1 − 2ζ²) and sin φ = 2ζ√(1 − ζ²), so the bracket of u' is exactly −1:

        u'(t_e) = −v e^{−ζω t_e},   e = exp(−ζ (π − 2 arcsin ζ) / √(1 − ζ²)),
        u(t_e) = (v/ω_d) e sin φ = 2ζ e v / ω  (> 0: the flanks part while still deflected).

    The clipped phase is free flight at −e v, back to u = 0 after u(t_e)/(e v) = 2ζ/ω.
    Returns (t_e, e, 2ζ/ω).
    """
    omega_d = OMEGA * np.sqrt(1 - zeta**2)
    t_e = (np.pi - 2 * np.arcsin(zeta)) / omega_d
    return t_e, clipped_restitution(zeta), 2 * zeta / OMEGA


ZETAS = [ZETA_TM, 0.3]  # the transmission mesh (c = 1000 N s/m) and a heavily damped one


@pytest.fixture(scope="module")
def bounces():
    out = {}
    for zeta in ZETAS:
        c = 2 * zeta * np.sqrt(K * M_EFF)
        out[zeta] = {"exact": solve(gear_pair(c, t1=LEAD + 5e-4), X0_IMPACT, V_IMPACT, "exact")}
        for eps in EPSILONS:
            out[zeta][eps] = solve(gear_pair(c, t1=LEAD + 5e-4, epsilon=eps), X0_IMPACT, V_IMPACT, "smoothed")
    return out


@pytest.mark.parametrize("zeta", ZETAS)
def test_clipped_restitution_exact(bounces, zeta):
    """Exact law: onset, clip and separation at the closed-form times, leaving at −e v."""
    t_e, e, t_back = clipped_bounce(zeta)
    tr = bounces[zeta]["exact"].transitions
    assert [(x.before, x.after) for x in tr] == [(GAP, POS_CONTACT), (POS_CONTACT, POS_CLIPPED), (POS_CLIPPED, GAP)]
    onset, clip, sep = tr
    assert onset.t == pytest.approx(LEAD, rel=1e-6)
    assert onset.velocity == pytest.approx(V_IMPACT, rel=1e-9)
    assert clip.t - onset.t == pytest.approx(t_e, rel=1e-6)
    assert -clip.velocity / V_IMPACT == pytest.approx(e, rel=1e-6)
    assert sep.t - clip.t == pytest.approx(t_back, rel=1e-6)
    assert -sep.velocity / V_IMPACT == pytest.approx(e, rel=1e-6)  # no force while clipped


@pytest.mark.parametrize("eps", EPSILONS)
@pytest.mark.parametrize("zeta", ZETAS)
def test_clipped_restitution_smoothed(bounces, zeta, eps):
    """Smoothed law at ε = 1e-7 and 1e-8 m (peak penetration v/ω ≈ 6.5 µm = 65 ε at 1e-7):
    the same bounce within 1 %, read at the located |x| = δ/2 crossings (contact onset
    and return)."""
    t_e, e, t_back = clipped_bounce(zeta)
    tr = bounces[zeta][eps].transitions
    assert [(x.before, x.after) for x in tr] == [(GAP, POS_CONTACT), (POS_CONTACT, GAP)]
    onset, sep = tr
    assert onset.t == pytest.approx(LEAD, rel=1e-2)
    assert onset.velocity == pytest.approx(V_IMPACT, rel=1e-2)
    assert sep.t - onset.t == pytest.approx(t_e + t_back, rel=1e-2)
    assert -sep.velocity / V_IMPACT == pytest.approx(e, rel=1e-2)


def test_sample_grids_of_one_bucket_share_a_shape():
    """Sample times are padded to `bucket_size` with the last time: 4601 and 5001 samples
    both run the 5120-sample program, and the padding never precedes a real sample
    (diffrax needs non-decreasing times)."""
    for n, size in ((1, 64), (64, 64), (65, 80), (851, 896), (4601, 5120), (5001, 5120)):
        grid = np.linspace(0.0, 1.0, n)
        padded = reference.padded(grid)
        assert padded.shape == (size,) and reference.bucket_size(n) == size, n
        np.testing.assert_array_equal(padded[:n], grid)
        assert np.all(padded[n:] == grid[-1]) and np.all(np.diff(padded) >= 0)
