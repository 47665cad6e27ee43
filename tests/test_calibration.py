"""Damping calibration: recovery of known coefficients and the preset's targets."""

import math

import numpy as np
import pytest

from jaxclunk import GearMesh, Inertia, Model, Shaft, Spring, calibrate_damping, modal_analysis
from jaxclunk.model import presets

from conftest import np_


def _geared_chain(c_mesh, c_shaft):
    """Free 3-DOF chain: 2 elastic modes, 2 damped elements."""
    return Model(
        [Inertia("a", 0.01), Inertia("b", 0.02), Inertia("c", 0.5)],
        [
            GearMesh("mesh", "a", "b", base_radius=0.02, ratio=2.0, stiffness=1e8, damping=c_mesh),
            Shaft("shaft", "b", "c", 5000.0, c_shaft),
        ],
    )


def _grounded_chain(c):
    """Grounded 4-DOF chain: 4 elastic modes, 4 damped elements."""
    return Model(
        [Inertia("a", 1.0), Inertia("b", 0.5), Inertia("c", 0.2), Inertia("d", 0.8)],
        [
            Spring("mount", "a", 1000.0, c[0]),
            Shaft("ab", "a", "b", 3000.0, c[1]),
            Shaft("bc", "b", "c", 2000.0, c[2]),
            Shaft("cd", "c", "d", 4000.0, c[3]),
        ],
    )


def test_recovers_known_coefficients_free_geared_chain():
    known = {"mesh": 300.0, "shaft": 1.5}
    truth = _geared_chain(known["mesh"], known["shaft"])
    ratios = np_(modal_analysis(truth).damping_ratios)
    assert ratios.shape == (2,)
    assert np.all((ratios > 0.005) & (ratios < 0.2))  # lightly damped, a sensible problem
    cal = calibrate_damping(_geared_chain(0.0, 0.0), ratios)
    assert set(cal.damping) == set(known)
    for name, c in known.items():
        assert cal.damping[name] == pytest.approx(c, rel=1e-6)
        assert float(cal.model.element(name).damping) == pytest.approx(c, rel=1e-6)
    assert cal.max_error < 1e-9


def test_recovers_known_coefficients_grounded_chain():
    known = [2.0, 3.0, 0.8, 2.5]
    truth = _grounded_chain(known)
    ratios = np_(modal_analysis(truth).damping_ratios)
    assert ratios.shape == (4,)
    assert np.all((ratios > 0.005) & (ratios < 0.2))
    cal = calibrate_damping(_grounded_chain([0.0] * 4), ratios)
    got = [cal.damping[n] for n in ("mount", "ab", "bc", "cd")]
    np.testing.assert_allclose(got, known, rtol=1e-6)
    np.testing.assert_allclose(np_(modal_analysis(cal.model).damping_ratios), ratios, rtol=1e-8)


def test_single_oscillator_closed_form():
    """ζ = c / (2√(kJ)) inverted by hand: c = 2 ζ √(kJ)."""
    J, k, zeta = 0.3, 1200.0, 0.04
    model = Model([Inertia("a", J)], [Spring("mount", "a", k)])
    cal = calibrate_damping(model, [zeta])
    assert cal.damping["mount"] == pytest.approx(2 * zeta * math.sqrt(k * J), rel=1e-8)


def test_calibration_leaves_stiffness_and_inertia_alone():
    model = _geared_chain(0.0, 0.0)
    cal = calibrate_damping(model, [0.02, 0.03])
    np.testing.assert_array_equal(np_(cal.model.stiffness_matrix()), np_(model.stiffness_matrix()))
    np.testing.assert_array_equal(np_(cal.model.inertia_vector()), np_(model.inertia_vector()))


def test_fit_only_selected_elements():
    # one mode, one element free, the other held at its value
    model = Model(
        [Inertia("a", 1.0)],
        [Spring("k1", "a", 400.0, 0.5), Spring("k2", "a", 500.0)],
    )
    zeta = 0.05
    cal = calibrate_damping(model, [zeta], elements=["k2"])
    assert set(cal.damping) == {"k2"}
    # total c = 2 ζ √(k J) with k = 900, J = 1; k1 keeps 0.5
    assert float(cal.model.element("k1").damping) == 0.5
    assert cal.damping["k2"] == pytest.approx(2 * zeta * 30.0 - 0.5, rel=1e-8)


@pytest.fixture(scope="module")
def preset_calibration():
    return calibrate_damping(presets.at_second_gear(), presets.TARGET_DAMPING_RATIOS)


def test_preset_calibration_reproduces_targets(preset_calibration):
    cal = preset_calibration
    # measured independently, on the returned model
    zeta = np_(modal_analysis(cal.model).damping_ratios)
    np.testing.assert_allclose(zeta, presets.TARGET_DAMPING_RATIOS, atol=0.001)
    assert cal.max_error < 0.001
    assert all(c >= 0 for c in cal.damping.values())
    assert set(cal.damping) == set(presets.at_second_gear().element_names)
    np.testing.assert_allclose(cal.targets, presets.TARGET_DAMPING_RATIOS)
