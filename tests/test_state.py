"""The structured state and the assembled model: the one flattening of the state for the
solver, the assembled model's matrices against the model's own, the twist coordinates'
round trip, and the start rule's and the vocabulary's one-line errors."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk as jc
from jaxclunk.model.assembled import assemble
from jaxclunk.scenario.start import Start
from jaxclunk.scenario.vocabulary import Vocabulary
from jaxclunk.solve.state import State, base_size, blocks, unflatten


def test_state_flattens_and_unflattens_by_name():
    n = 3
    y = jnp.arange(base_size(n) + 2, dtype=float)  # [q (3), q̇ (3), s, ω̄, two accumulators]
    s = unflatten(n, y)
    np.testing.assert_array_equal(s.q, [0, 1, 2])
    np.testing.assert_array_equal(s.qd, [3, 4, 5])
    assert float(s.position) == 6 and float(s.mean_speed) == 7
    np.testing.assert_array_equal(s.accumulators, [8, 9])
    np.testing.assert_array_equal(s.flat(), y)
    np.testing.assert_array_equal(s.dynamics.flat(), y[:8])
    # a saved trajectory: leading axes carried through
    ys = jnp.stack([y, y + 100.0])
    np.testing.assert_array_equal(unflatten(n, ys).position, [6, 106])
    q, v, e, a = blocks(y, n, 2)
    np.testing.assert_array_equal(e, [6, 7])
    np.testing.assert_array_equal(a, [8, 9])
    with pytest.raises(ValueError, match="at least 8 entries"):
        unflatten(n, jnp.zeros(5))


@pytest.mark.parametrize("model", [jc.at_second_gear(), jc.four_speed()], ids=["preset", "gearbox"])
def test_assembled_model_is_the_models_matrices_once(model):
    asm = assemble(model)
    B = np.asarray(model.deformation_matrix())
    np.testing.assert_array_equal(asm.deformation, B)
    P = np.asarray(model.rigid_body_modes())
    np.testing.assert_array_equal(asm.rigid_modes, P)
    # every stiff element's deformation vanishes along every rigid-body mode
    stiff = [i for i, e in enumerate(model.elements) if e.carries_stiffness]
    assert np.max(np.abs(B[stiff] @ P)) < 1e-12
    # the twist columns vanish at every reference; B⁰ is B without the reference columns
    refs = list(model.references)
    assert np.all(np.asarray(asm.twist_columns)[:, refs] == 0.0)
    assert np.all(np.asarray(asm.twist_deformation)[:, refs] == 0.0)
    # θ → q → θ is the identity, and B q⁰ = B θ for the stiff elements (no large angles enter)
    rng = np.random.default_rng(0)
    theta = jnp.asarray(P @ rng.uniform(-1e3, 1e3, len(refs)) + rng.normal(scale=1e-3, size=model.n_dofs))
    q = asm.to_twist(theta)
    np.testing.assert_allclose(asm.from_twist(q), theta, rtol=1e-13, atol=1e-10)
    np.testing.assert_allclose((B @ np.asarray(asm.without_references(q)))[stiff], (B @ np.asarray(theta))[stiff],
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(asm.lash, [model.elements[i].lash for i in model.lash_elements])


def test_start_rule_and_vocabulary_refuse_bad_input_in_one_line():
    with pytest.raises(ValueError, match="start: flank must be one of"):
        Start(flank="up")
    with pytest.raises(ValueError, match="start: speeds"):
        Start(speeds=[1.0, np.nan])
    s = jc.hill_crest()
    with pytest.raises(ValueError, match=r"start: speeds must have one entry per DOF \(10\)"):
        dataclasses.replace(s, start=Start(speeds=np.ones(3)))
    with pytest.raises(ValueError, match="vocabulary: meshes must be a tuple of"):
        Vocabulary(meshes=("transmission",))
    # the preset declares its names; a scenario of one's own has none
    assert s.vocabulary.mesh_label("transmission_mesh") == "transmission"
    assert Vocabulary().mesh_label("transmission_mesh") == "transmission_mesh"
    assert jc.get_parameter(s, "lash_transmission") == pytest.approx(2e-3)
    with pytest.raises(ValueError, match="unknown scenario parameter 'lash_transmission'"):
        jc.get_parameter(dataclasses.replace(s, vocabulary=Vocabulary()), "lash_transmission")
