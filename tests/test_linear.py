"""Linear analysis against hand-derived natural frequencies and damping ratios."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk
from jaxclunk import GearMesh, Inertia, Model, Shaft, Spring, modal_analysis, undamped_modes
from jaxclunk.model import presets

from conftest import np_

TWO_PI = 2 * math.pi


def omega(modes, r=0):
    return TWO_PI * float(modes.frequencies_hz[r])


# --------------------------------------------------------------------------------------
# two inertias on a shaft
# --------------------------------------------------------------------------------------
J1, J2, K12 = 2.0, 3.0, 600.0


def two_inertia(k=K12, c=0.0):
    return Model([Inertia("a", J1), Inertia("b", J2)], [Shaft("s", "a", "b", k, c)])


def test_two_inertia_frequency():
    modes = modal_analysis(two_inertia())
    # ω² = k (1/J1 + 1/J2) = 600 (1/2 + 1/3) = 500
    assert modes.frequencies_hz.shape == (1,)
    assert omega(modes) == pytest.approx(math.sqrt(500.0), rel=1e-12)


def test_two_inertia_one_rigid_body_mode_and_shapes():
    modes = modal_analysis(two_inertia())
    assert modes.mode_shapes.shape == (2, 1)
    assert modes.rigid_body_modes.shape == (2, 1)
    M = np.diag([J1, J2])
    phi = np_(modes.mode_shapes)
    rigid = np_(modes.rigid_body_modes)
    # mass normalisation φᵀ M φ = 1 and M-orthogonality to the rigid-body mode
    assert (phi.T @ M @ phi).item() == pytest.approx(1.0, rel=1e-12)
    assert (rigid.T @ M @ rigid).item() == pytest.approx(1.0, rel=1e-12)
    assert abs((rigid.T @ M @ phi).item()) < 1e-12
    # hand: rigid body (1, 1)/√(J1+J2); elastic J1 φ1 + J2 φ2 = 0, φ1² = 1/(J1 + J1²/J2)
    np.testing.assert_allclose(np.abs(rigid[:, 0]), [1 / math.sqrt(J1 + J2)] * 2, rtol=1e-12)
    phi1 = 1 / math.sqrt(J1 + J1**2 / J2)
    np.testing.assert_allclose(np.abs(phi[:, 0]), [phi1, phi1 * J1 / J2], rtol=1e-12)
    assert phi[0, 0] * phi[1, 0] < 0  # the inertias swing against each other


def test_free_chain_has_one_zero_eigenvalue():
    m = Model(
        [Inertia("a", 1.0), Inertia("b", 0.5), Inertia("c", 2.0)],
        [Shaft("ab", "a", "b", 100.0), Shaft("bc", "b", "c", 300.0)],
    )
    w2 = np_(undamped_modes(m)[0])
    scale = w2.max()
    assert abs(w2[0]) < 1e-12 * scale
    assert np.all(w2[1:] > 1e-6 * scale)
    modes = modal_analysis(m)
    assert modes.frequencies_hz.shape == (2,)
    assert modes.rigid_body_modes.shape == (3, 1)
    # hand: ω² are the roots of J1J2J3 λ² − [k1 J3 (J1+J2) + k2 J1 (J2+J3)] λ + k1k2 (J1+J2+J3) = 0
    J = (1.0, 0.5, 2.0)
    k1, k2 = 100.0, 300.0
    a = J[0] * J[1] * J[2]
    b = -(k1 * J[2] * (J[0] + J[1]) + k2 * J[0] * (J[1] + J[2]))
    c = k1 * k2 * sum(J)
    roots = sorted(np.roots([a, b, c]))
    np.testing.assert_allclose((TWO_PI * np_(modes.frequencies_hz)) ** 2, roots, rtol=1e-10)


def test_grounded_single_inertia():
    J, k = 0.4, 250.0
    m = Model([Inertia("a", J)], [Spring("mount", "a", k)])
    modes = modal_analysis(m)
    assert modes.rigid_body_modes.shape == (1, 0)
    assert modes.frequencies_hz.shape == (1,)
    assert omega(modes) == pytest.approx(math.sqrt(k / J), rel=1e-12)
    assert m.rigid_body_mode() is None


def test_grounded_chain_has_no_rigid_body_mode():
    # J1 on a grounding spring k0, shaft k to J2:
    # J1 J2 ω⁴ − (J1 k + J2 (k0 + k)) ω² + k0 k = 0
    J1_, J2_, k0, k = 1.0, 2.0, 50.0, 200.0
    m = Model([Inertia("a", J1_), Inertia("b", J2_)], [Spring("g", "a", k0), Shaft("s", "a", "b", k)])
    modes = modal_analysis(m)
    assert modes.rigid_body_modes.shape == (2, 0)
    assert modes.mode_shapes.shape == (2, 2)
    roots = sorted(np.roots([J1_ * J2_, -(J1_ * k + J2_ * (k0 + k)), k0 * k]))
    assert min(roots) > 0
    np.testing.assert_allclose((TWO_PI * np_(modes.frequencies_hz)) ** 2, roots, rtol=1e-12)


# --------------------------------------------------------------------------------------
# gears
# --------------------------------------------------------------------------------------
JA, JB, RA, N, KM = 2e-3, 5e-3, 0.025, 1.5, 4e8


def test_geared_pair_frequency():
    m = Model(
        [Inertia("a", JA), Inertia("b", JB)],
        [GearMesh("g", "a", "b", base_radius=RA, ratio=N, stiffness=KM)],
    )
    modes = modal_analysis(m)
    rb = N * RA
    expected = math.sqrt(KM * (RA**2 / JA + rb**2 / JB))
    assert modes.frequencies_hz.shape == (1,)
    assert modes.rigid_body_modes.shape == (2, 1)
    assert omega(modes) == pytest.approx(expected, rel=1e-12)
    # the mesh's effective mass gives the same frequency: ω² = k / m_eff
    m_eff = float(m.elements[0].effective_mass(JA, JB))
    assert omega(modes) == pytest.approx(math.sqrt(KM / m_eff), rel=1e-12)


def _geared_chain(k_mesh, k_shaft=1000.0):
    return Model(
        [Inertia("a", 0.01), Inertia("b", 0.02), Inertia("c", 1.0)],
        [
            GearMesh("g", "a", "b", base_radius=0.02, ratio=3.0, stiffness=k_mesh),
            Shaft("s", "b", "c", k_shaft),
        ],
    )


def test_geared_chain_rigid_body_mode_and_reduced_inertia():
    Ja, Jb, Jc, n = 0.01, 0.02, 1.0, 3.0
    m = _geared_chain(1e9)
    rho = np_(m.rigid_body_mode())  # reference: last DOF 'c'
    np.testing.assert_allclose(rho, [n, 1.0, 1.0], rtol=1e-14)
    assert rho[1] == pytest.approx(rho[0] / n, rel=1e-14)
    # reduced to the input: ρ scaled so ρ_a = 1 gives J_red = J_a + (J_b + J_c)/n²
    rho_a = rho / rho[0]
    J_red = Ja + (Jb + Jc) / n**2
    assert rho_a @ np_(m.mass_matrix()) @ rho_a == pytest.approx(J_red, rel=1e-14)
    # the eigen-solver's mass-normalised rigid-body mode is ρ_a / √J_red
    rigid = np_(modal_analysis(m).rigid_body_modes)[:, 0]
    rigid = rigid * np.sign(rigid[0])
    np.testing.assert_allclose(rigid, rho_a / math.sqrt(J_red), rtol=1e-7)


def test_geared_chain_frequencies():
    Ja, Jb, Jc, r_a, n, ks = 0.01, 0.02, 1.0, 0.02, 3.0, 1000.0
    r_b = n * r_a
    # stiff mesh: the shaft mode sees J_b + n² J_a (the input reflected to the output)
    k_mesh = 1e12
    modes = modal_analysis(_geared_chain(k_mesh, ks))
    w2 = (TWO_PI * np_(modes.frequencies_hz)) ** 2
    assert w2[0] == pytest.approx(ks * (1 / (Jb + n**2 * Ja) + 1 / Jc), rel=1e-4)
    # any mesh stiffness: Σ ω² = trace(M⁻¹ K)
    for k_mesh in (1e9, 1e12):
        modes = modal_analysis(_geared_chain(k_mesh, ks))
        w2 = (TWO_PI * np_(modes.frequencies_hz)) ** 2
        trace = k_mesh * r_a**2 / Ja + (k_mesh * r_b**2 + ks) / Jb + ks / Jc
        assert w2.sum() == pytest.approx(trace, rel=1e-10)


# --------------------------------------------------------------------------------------
# damping
# --------------------------------------------------------------------------------------
def test_single_damped_oscillator():
    J, k, c = 0.5, 800.0, 1.2
    m = Model([Inertia("a", J)], [Spring("mount", "a", k, c)])
    modes = modal_analysis(m)
    zeta = c / (2 * math.sqrt(k * J))
    assert float(modes.damping_ratios[0]) == pytest.approx(zeta, rel=1e-10)
    wd = math.sqrt(k / J) * math.sqrt(1 - zeta**2)
    assert TWO_PI * float(modes.damped_frequencies_hz[0]) == pytest.approx(wd, rel=1e-10)


def test_two_inertia_damping_ratio():
    c = 3.0
    modes = modal_analysis(two_inertia(c=c))
    J_r = J1 * J2 / (J1 + J2)
    zeta = c / (2 * math.sqrt(K12 * J_r))
    assert modes.damping_ratios.shape == (1,)
    assert float(modes.damping_ratios[0]) == pytest.approx(zeta, rel=1e-10)
    # c/(2√(k J_r)) = c ω / (2 k) with ω² = k / J_r
    assert zeta == pytest.approx(c * math.sqrt(500.0) / (2 * K12), rel=1e-12)


def test_rayleigh_damping_of_a_free_geared_chain():
    """Stiffness-proportional damping C = β K: every mode has ζ_r = β ω_r / 2 exactly.
    (Regression: the rigid-body double-zero eigenvalue, split by rounding into a tiny
    complex pair, used to be reported as the first elastic mode with ζ ≈ 0.)"""
    beta, k_mesh, k_shaft = 1e-4, 2e6, 5000.0
    m = Model(
        [Inertia("a", 0.01), Inertia("b", 0.02), Inertia("c", 0.5)],
        [
            GearMesh("g", "a", "b", base_radius=0.02, ratio=2.0, stiffness=k_mesh, damping=beta * k_mesh),
            Shaft("s", "b", "c", k_shaft, beta * k_shaft),
        ],
    )
    modes = modal_analysis(m)
    w = TWO_PI * np_(modes.frequencies_hz)
    np.testing.assert_allclose(np_(modes.damping_ratios), beta * w / 2, rtol=1e-9)
    np.testing.assert_allclose(
        TWO_PI * np_(modes.damped_frequencies_hz), w * np.sqrt(1 - (beta * w / 2) ** 2), rtol=1e-9
    )


def test_absolute_damper_on_a_free_pair():
    """A drag D on one inertia of a free pair. Char. polynomial of the elastic part
    (the rigid mode becomes a decaying real root):
    J1J2 s³ + (D J2) s² + k (J1 + J2) s + D k = 0  (after dividing out s)."""
    D = 0.8
    modes = modal_analysis(two_inertia(), turbine_drag=D, drag_node="a")
    roots = np.roots([J1 * J2, D * J2, K12 * (J1 + J2), D * K12])
    osc = roots[roots.imag > 0][0]
    assert float(modes.damping_ratios[0]) == pytest.approx(-osc.real / abs(osc), rel=1e-9)
    # zero drag is the undamped result
    assert float(modal_analysis(two_inertia(), turbine_drag=0.0).damping_ratios[0]) == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------------------
# gradients
# --------------------------------------------------------------------------------------
def test_grad_of_frequency_wrt_stiffness():
    def w(k):
        m = Model([Inertia("a", J1), Inertia("b", J2)], [Shaft("s", "a", "b", k)])
        return TWO_PI * modal_analysis(m).frequencies_hz[0]

    k = K12
    w0 = float(w(k))
    dw = float(jax.grad(w)(k))
    assert dw == pytest.approx(w0 / (2 * k), rel=1e-10)
    assert dw == pytest.approx(0.5 * math.sqrt((1 / J1 + 1 / J2) / k), rel=1e-10)


def test_grad_of_damping_ratio_wrt_damping():
    # ζ = c / (2√(k J_r)) is linear in c
    J_r = J1 * J2 / (J1 + J2)

    def zeta(c):
        return modal_analysis(two_inertia(c=c)).damping_ratios[0]

    assert float(jax.grad(zeta)(2.0)) == pytest.approx(1 / (2 * math.sqrt(K12 * J_r)), rel=1e-8)


# --------------------------------------------------------------------------------------
# the preset
# --------------------------------------------------------------------------------------
def test_preset_shape(preset_modes):
    assert preset_modes.frequencies_hz.shape == (9,)
    assert preset_modes.mode_shapes.shape == (10, 9)
    assert preset_modes.rigid_body_modes.shape == (10, 1)
    assert preset_modes.damping_ratios.shape == (9,)
    f = np_(preset_modes.frequencies_hz)
    assert np.all(np.diff(f) > 0)


def test_preset_modes_2_to_9_match_published(preset_modes):
    f = np_(preset_modes.frequencies_hz)
    pub = np.asarray(presets.PUBLISHED_FREQUENCIES_HZ)
    np.testing.assert_allclose(f[1:], pub[1:], rtol=0.01)


def test_preset_shuffle_is_7_hz(preset_modes):
    assert float(preset_modes.frequencies_hz[0]) == pytest.approx(7.00, abs=0.05)


def test_preset_low_modes_from_a_three_inertia_estimate(preset_modes):
    """Independent hand estimate of shuffle and the axle mode: three lumped bodies,
    everything reduced to the wheel side (θ_engine-side = n θ_wheel: inertias times n²,
    stiffnesses times n²):
      J_T = (n_t n_fd)² (J1 + J2 + J3) + n_fd² (J4 + J5 + J6)   drivetrain
      J_H = J7 + J8 + J9                                        ring gear and hubs
      J_V = J10                                                 vehicle
    k_TH = the input, sun, output and propeller shafts (reflected) in series with the two
    driveshafts in parallel (the meshes are rigid at this frequency); k_HV = the two tyres
    in parallel. ω² are the roots of the free three-inertia chain's characteristic
    polynomial J_T J_H J_V λ² − [k1 J_V (J_T+J_H) + k2 J_T (J_H+J_V)] λ + k1 k2 ΣJ = 0."""
    n_t, n_fd = 1.47, 3.45
    J_T = (n_t * n_fd) ** 2 * (0.235 + 1.62e-2 + 2.36e-3) + n_fd**2 * (6.60e-3 + 8.53e-4 + 3.86e-3)
    J_H = 5.33e-2 + 0.75 + 0.75
    J_V = 151.2
    k1 = 1 / (
        (1 / 20600 + 1 / 40700) / (n_t * n_fd) ** 2
        + (1 / 36600 + 1 / 30600) / n_fd**2
        + 1 / (11100 + 9390)
    )
    k2 = 2 * 22000.0
    a = J_T * J_H * J_V
    b = -(k1 * J_V * (J_T + J_H) + k2 * J_T * (J_H + J_V))
    c = k1 * k2 * (J_T + J_H + J_V)
    f_est = np.sqrt(sorted(np.roots([a, b, c]).real)) / TWO_PI
    f = np_(preset_modes.frequencies_hz)
    assert f[0] == pytest.approx(f_est[0], rel=0.02)  # shuffle, ~7.0 Hz
    assert f[1] == pytest.approx(f_est[1], rel=0.03)  # axle, ~32 Hz


def test_preset_damping_ratios_match_targets(preset_modes):
    np.testing.assert_allclose(
        np_(preset_modes.damping_ratios), presets.TARGET_DAMPING_RATIOS, atol=0.001
    )


def test_preset_mass_normalised(preset, preset_modes):
    M = np_(preset.mass_matrix())
    phi = np.hstack([np_(preset_modes.rigid_body_modes), np_(preset_modes.mode_shapes)])
    np.testing.assert_allclose(phi.T @ M @ phi, np.eye(10), atol=1e-9)
    rho = np_(preset.rigid_body_mode())
    rigid = np_(preset_modes.rigid_body_modes)[:, 0]
    np.testing.assert_allclose(np.abs(rigid), rho / math.sqrt(rho @ M @ rho), rtol=1e-6)


def test_preset_turbine_drag_damps_shuffle(preset_modes, preset_modes_high_drag):
    low = float(preset_modes.damping_ratios[0])
    high = float(preset_modes_high_drag.damping_ratios[0])
    assert low == pytest.approx(0.006, abs=0.001)
    assert high > 0.05
    # the undamped frequencies do not depend on damping
    np.testing.assert_allclose(
        np_(preset_modes_high_drag.frequencies_hz), np_(preset_modes.frequencies_hz), rtol=1e-12
    )
    # the drag sits on the turbine: the high modes barely change
    np.testing.assert_allclose(
        np_(preset_modes_high_drag.damping_ratios)[5:], np_(preset_modes.damping_ratios)[5:], atol=1e-4
    )


def test_preset_drag_first_order_estimate(preset, preset_modes, preset_modes_high_drag):
    """Light-damping estimate of the drag's share: Δζ ≈ D φ₁(turbine)² / (2 ω)."""
    phi_t = float(preset_modes.mode_shapes[0, 0])
    w = omega(preset_modes)
    dzeta = 2.0 * phi_t**2 / (2 * w)
    got = float(preset_modes_high_drag.damping_ratios[0] - preset_modes.damping_ratios[0])
    assert got == pytest.approx(dzeta, rel=0.05)
