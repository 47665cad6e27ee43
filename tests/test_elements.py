"""Element library and model assembly: matrices against hand-built ones, rigid-body
motion, and input validation."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxclunk import Damper, GearMesh, Inertia, Model, Shaft, Spring, calibrate_damping
from jaxclunk.model import presets

from conftest import np_


# --------------------------------------------------------------------------------------
# element deformation vectors
# --------------------------------------------------------------------------------------
def test_shaft_b_vector_and_matrix():
    m = Model([Inertia("a", 1.0), Inertia("b", 2.0)], [Shaft("s", "a", "b", 500.0, 3.0)])
    np.testing.assert_allclose(np_(m.deformation_matrix()), [[1.0, -1.0]])
    np.testing.assert_allclose(np_(m.stiffness_matrix()), [[500.0, -500.0], [-500.0, 500.0]])
    np.testing.assert_allclose(np_(m.damping_matrix()), [[3.0, -3.0], [-3.0, 3.0]])
    np.testing.assert_allclose(np_(m.mass_matrix()), np.diag([1.0, 2.0]))


def test_gear_mesh_b_vector_and_matrix():
    r_a, n, k, c = 0.025, 1.5, 4e8, 900.0
    r_b = n * r_a
    m = Model(
        [Inertia("a", 1e-3), Inertia("b", 2e-3)],
        [GearMesh("g", "a", "b", base_radius=r_a, ratio=n, stiffness=k, damping=c)],
    )
    np.testing.assert_allclose(np_(m.deformation_matrix()), [[r_a, -r_b]])
    K = k * np.array([[r_a**2, -r_a * r_b], [-r_a * r_b, r_b**2]])
    np.testing.assert_allclose(np_(m.stiffness_matrix()), K, rtol=1e-14)
    np.testing.assert_allclose(np_(m.damping_matrix()), K * c / k, rtol=1e-14)


def test_effective_mass():
    g = GearMesh("g", 0, 1, base_radius=0.02, ratio=3.0, stiffness=1e8)
    # m_eff = 1 / (r_a^2/J_a + r_b^2/J_b) with r_b = 0.06
    assert float(g.effective_mass(0.004, 0.09)) == pytest.approx(1.0 / (0.0004 / 0.004 + 0.0036 / 0.09))


def test_ground_elements():
    m = Model([Inertia("a", 2.0)], [Spring("k", "a", 50.0, 0.5), Damper("d", "a", 0.25)])
    np.testing.assert_allclose(np_(m.stiffness_matrix()), [[50.0]])
    np.testing.assert_allclose(np_(m.damping_matrix()), [[0.75]])
    assert m.is_grounded
    assert m.rigid_body_mode() is None


def test_nodes_by_index_equal_nodes_by_name():
    by_name = Model([Inertia("a", 1.0), Inertia("b", 2.0)], [Shaft("s", "a", "b", 10.0)])
    by_index = Model([Inertia("a", 1.0), Inertia("b", 2.0)], [Shaft("s", 0, 1, 10.0)])
    np.testing.assert_array_equal(np_(by_name.stiffness_matrix()), np_(by_index.stiffness_matrix()))


# --------------------------------------------------------------------------------------
# a branched topology with a loop: pinion -> ring gear -> two driveshafts -> two hubs ->
# two tyres -> one vehicle inertia (the preset's rear axle)
# --------------------------------------------------------------------------------------
R_A, N_FD, K_MESH = 0.02, 3.5, 2e8
K_RD, K_LD, K_RT, K_LT = 11000.0, 9000.0, 21000.0, 23000.0
C_RD, C_LD, C_RT, C_LT, C_MESH = 0.1, 1.7, 16.0, 14.0, 150.0


def _axle_model():
    inertias = [
        Inertia("pinion", 4e-3),
        Inertia("ring", 5e-2),
        Inertia("right_hub", 0.75),
        Inertia("left_hub", 0.8),
        Inertia("vehicle", 150.0),
    ]
    elements = [
        GearMesh("fd", "pinion", "ring", base_radius=R_A, ratio=N_FD, stiffness=K_MESH, damping=C_MESH),
        Shaft("rd", "ring", "right_hub", K_RD, C_RD),
        Shaft("ld", "ring", "left_hub", K_LD, C_LD),
        Shaft("rt", "right_hub", "vehicle", K_RT, C_RT),
        Shaft("lt", "left_hub", "vehicle", K_LT, C_LT),
    ]
    return Model(inertias, elements, reference="vehicle")


def _hand_K(k_mesh, r_a, n, k_rd, k_ld, k_rt, k_lt):
    r_b = n * r_a
    km_aa, km_ab, km_bb = k_mesh * r_a**2, -k_mesh * r_a * r_b, k_mesh * r_b**2
    # DOFs: pinion, ring, right_hub, left_hub, vehicle
    return np.array(
        [
            [km_aa, km_ab, 0.0, 0.0, 0.0],
            [km_ab, km_bb + k_rd + k_ld, -k_rd, -k_ld, 0.0],
            [0.0, -k_rd, k_rd + k_rt, 0.0, -k_rt],
            [0.0, -k_ld, 0.0, k_ld + k_lt, -k_lt],
            [0.0, 0.0, -k_rt, -k_lt, k_rt + k_lt],
        ]
    )


def test_branched_loop_stiffness_matrix():
    m = _axle_model()
    K = np_(m.stiffness_matrix())
    K_hand = _hand_K(K_MESH, R_A, N_FD, K_RD, K_LD, K_RT, K_LT)
    np.testing.assert_allclose(K, K_hand, rtol=1e-13, atol=1e-9)
    # symmetric up to rounding (the assembly Bᵀ diag(k) B is not bit-symmetric)
    np.testing.assert_allclose(K, K.T, rtol=1e-15, atol=0)


def test_branched_loop_damping_matrix():
    m = _axle_model()
    C_hand = _hand_K(C_MESH, R_A, N_FD, C_RD, C_LD, C_RT, C_LT)
    np.testing.assert_allclose(np_(m.damping_matrix()), C_hand, rtol=1e-13, atol=1e-12)


def test_branched_loop_rigid_body_mode():
    m = _axle_model()
    rho = np_(m.rigid_body_mode())
    # reference = vehicle: everything behind the final drive turns at 1, the pinion at n
    np.testing.assert_allclose(rho, [N_FD, 1.0, 1.0, 1.0, 1.0], rtol=1e-14)
    K = np_(m.stiffness_matrix())
    assert np.max(np.abs(K @ rho)) <= 1e-9 * np.max(np.abs(K))


def test_preset_stiffness_matrix_from_spec_table(preset):
    """The preset's K against one built by hand from docs/model.md §2 table."""
    k_mesh = 5e8
    r3, n3 = 25.08e-3, 1.47
    r6, n6 = 21.63e-3, 3.45
    K = np.zeros((10, 10))

    def shaft(i, j, k):  # 1-based spec numbering
        i, j = i - 1, j - 1
        K[i, i] += k
        K[j, j] += k
        K[i, j] -= k
        K[j, i] -= k

    def mesh(i, j, r_a, n):
        i, j = i - 1, j - 1
        r_b = n * r_a
        K[i, i] += k_mesh * r_a**2
        K[j, j] += k_mesh * r_b**2
        K[i, j] -= k_mesh * r_a * r_b
        K[j, i] -= k_mesh * r_a * r_b

    shaft(1, 2, 20600)
    shaft(2, 3, 40700)
    mesh(3, 4, r3, n3)
    shaft(4, 5, 36600)
    shaft(5, 6, 30600)
    mesh(6, 7, r6, n6)
    shaft(7, 8, 11100)
    shaft(7, 9, 9390)
    shaft(8, 10, 22000)
    shaft(9, 10, 22000)
    K_model = np_(preset.stiffness_matrix())
    np.testing.assert_allclose(K_model, K, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(K_model, K_model.T, rtol=1e-15, atol=0)
    np.testing.assert_allclose(
        np_(preset.inertia_vector()),
        [0.235, 1.62e-2, 2.36e-3, 6.60e-3, 8.53e-4, 3.86e-3, 5.33e-2, 0.75, 0.75, 151.2],
    )
    rho = np_(preset.rigid_body_mode())
    np.testing.assert_allclose(rho, [n3 * n6] * 3 + [n6] * 3 + [1.0] * 4, rtol=1e-14)
    assert np.max(np.abs(K_model @ rho)) <= 1e-9 * np.max(np.abs(K_model))
    assert preset.dof_names == presets.DOF_NAMES


# --------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------
BAD_NUMBERS = [-1.0, float("nan"), float("inf")]
BAD_IDS = ["negative", "nan", "inf"]


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=BAD_IDS)
def test_bad_inertia(bad):
    with pytest.raises(ValueError, match=r"'drum'.*inertia"):
        Inertia("drum", bad)


def test_zero_inertia():
    with pytest.raises(ValueError, match=r"'drum'.*inertia.*positive"):
        Inertia("drum", 0.0)


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=BAD_IDS)
@pytest.mark.parametrize("param", ["stiffness", "damping"])
def test_bad_shaft(param, bad):
    kwargs = {"stiffness": 100.0, "damping": 1.0, param: bad}
    with pytest.raises(ValueError, match=rf"'axle'.*{param}"):
        Shaft("axle", "a", "b", kwargs["stiffness"], kwargs["damping"])


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=BAD_IDS)
@pytest.mark.parametrize("param", ["stiffness", "damping"])
def test_bad_spring(param, bad):
    kwargs = {"stiffness": 100.0, "damping": 1.0, param: bad}
    with pytest.raises(ValueError, match=rf"'mount'.*{param}"):
        Spring("mount", "a", kwargs["stiffness"], kwargs["damping"])


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=BAD_IDS)
def test_bad_damper(bad):
    with pytest.raises(ValueError, match=r"'drag'.*damping"):
        Damper("drag", "a", bad)


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=BAD_IDS)
@pytest.mark.parametrize("param", ["base_radius", "ratio", "stiffness", "damping", "lash"])
def test_bad_gear_mesh(param, bad):
    kwargs = dict(base_radius=0.02, ratio=2.0, stiffness=1e8, damping=10.0, lash=1e-3)
    kwargs[param] = bad
    with pytest.raises(ValueError, match=rf"'fd'.*{param}"):
        GearMesh("fd", "a", "b", **kwargs)


@pytest.mark.parametrize("param", ["base_radius", "ratio", "stiffness", "lash"])
def test_zero_gear_mesh_parameter(param):
    kwargs = dict(base_radius=0.02, ratio=2.0, stiffness=1e8, lash=1e-3)
    kwargs[param] = 0.0
    with pytest.raises(ValueError, match=rf"'fd'.*{param}.*positive"):
        GearMesh("fd", "a", "b", **kwargs)


def test_zero_damping_is_allowed():
    assert float(Shaft("s", 0, 1, 10.0, 0.0).damping) == 0.0


def test_non_numeric_parameter():
    with pytest.raises(ValueError, match=r"'axle'.*stiffness.*number"):
        Shaft("axle", "a", "b", "stiff")


def test_node_index_out_of_range():
    with pytest.raises(ValueError, match=r"'s2'.*node 2 out of range"):
        Model([Inertia("a", 1.0), Inertia("b", 1.0)], [Shaft("s1", 0, 1, 1.0), Shaft("s2", 1, 2, 1.0)])
    with pytest.raises(ValueError, match=r"'s1'.*node -1 out of range"):
        Model([Inertia("a", 1.0), Inertia("b", 1.0)], [Shaft("s1", -1, 1, 1.0)])


def test_unknown_node_name():
    with pytest.raises(ValueError, match=r"'s1'.*unknown node 'c'"):
        Model([Inertia("a", 1.0), Inertia("b", 1.0)], [Shaft("s1", "a", "c", 1.0)])


def test_same_node_twice():
    with pytest.raises(ValueError, match=r"'s1'.*distinct"):
        Model([Inertia("a", 1.0), Inertia("b", 1.0)], [Shaft("s1", "a", "a", 1.0), Shaft("s2", 0, 1, 1.0)])


def test_unconnected_dof():
    with pytest.raises(ValueError, match=r"'c'.*not connected"):
        Model([Inertia("a", 1.0), Inertia("b", 1.0), Inertia("c", 1.0)], [Shaft("s", "a", "b", 1.0)])


def test_dof_held_only_by_a_damper_is_unconnected():
    """A damper carries no stiffness: 'c' would be a second rigid-body mode."""
    with pytest.raises(ValueError, match=r"\['a', 'b'\] are not connected to 'c' through stiffness"):
        Model(
            [Inertia("a", 1.0), Inertia("b", 1.0), Inertia("c", 1.0)],
            [Shaft("s", "a", "b", 1.0), Damper("d", "c", 1.0)],
        )


def test_two_separate_chains_are_unconnected():
    with pytest.raises(ValueError, match=r"\['a', 'b'\] are not connected to 'd'"):
        Model(
            [Inertia(n, 1.0) for n in "abcd"],
            [Shaft("ab", "a", "b", 1.0), Shaft("cd", "c", "d", 1.0)],
        )


def test_chains_joined_through_ground_are_connected():
    """Two grounded oscillators are one model (connected through the ground)."""
    m = Model([Inertia("a", 1.0), Inertia("b", 4.0)], [Spring("ka", "a", 9.0), Spring("kb", "b", 16.0)])
    assert m.rigid_body_mode() is None


def test_duplicate_dof_names():
    with pytest.raises(ValueError, match=r"duplicate DOF names.*'a'"):
        Model([Inertia("a", 1.0), Inertia("a", 2.0)], [Shaft("s", 0, 1, 1.0)])


def test_duplicate_element_names():
    with pytest.raises(ValueError, match=r"duplicate element names.*'s'"):
        Model(
            [Inertia("a", 1.0), Inertia("b", 1.0), Inertia("c", 1.0)],
            [Shaft("s", "a", "b", 1.0), Shaft("s", "b", "c", 1.0)],
        )


def test_unknown_element_lookup():
    m = Model([Inertia("a", 1.0), Inertia("b", 1.0)], [Shaft("s", "a", "b", 1.0)])
    with pytest.raises(ValueError, match=r"no element named 'x'"):
        m.element("x")


def test_calibrate_wrong_target_shape(preset):
    with pytest.raises(ValueError, match=r"targets must have shape \(9,\)"):
        calibrate_damping(preset, [0.01] * 8)
    with pytest.raises(ValueError, match=r"targets must have shape \(9,\)"):
        calibrate_damping(preset, np.full((3, 3), 0.01))


@pytest.mark.parametrize("bad", [0.0, -0.01, 1.0, float("nan")])
def test_calibrate_bad_target_values(preset, bad):
    targets = list(presets.TARGET_DAMPING_RATIOS)
    targets[3] = bad
    with pytest.raises(ValueError, match=r"targets"):
        calibrate_damping(preset, targets)


def test_calibrate_unknown_element(preset):
    with pytest.raises(ValueError, match=r"no element named 'clutch'"):
        calibrate_damping(preset, presets.TARGET_DAMPING_RATIOS, elements=["clutch"])
