"""A driveline of one's own, built here from the element library and none of the presets,
runs through every feature without an edit under jaxclunk/: `simulate`, `measure` with the
exact law, a `sweep` with replicates, and `gradient`, all by dotted parameter names. Its
lash element goes by its element name, and no roughness class of the preset crest is
attached to its metrics (nobody measured them on this driveline)."""

import numpy as np
import pytest

import jaxclunk as jc
from jaxclunk.scenario.excitations import EngineMap, FiringHarmonics, Hill, PiecewiseLinear, TurbineDrag

#: The gear pair's ratio and the final shaft's stiffness [N m/rad].
RATIO, K_AXLE = 3.0, 4000.0


def own_driveline(t1=0.15):
    """Engine, a clutch shaft, one gear pair with 0.2 mm of lash, an axle shaft to the car:
    30 N m of throttle cut and 120 N m of brake over 30–40 ms cross the lash."""
    model = jc.Model(
        [jc.Inertia("crank", 0.25), jc.Inertia("pinion", 3e-3), jc.Inertia("gear", 0.05), jc.Inertia("car", 60.0)],
        [jc.Shaft("clutch_shaft", "crank", "pinion", 3000.0, 0.8),
         jc.GearMesh("pair", "pinion", "gear", base_radius=0.02, ratio=RATIO, stiffness=3e8, damping=800.0,
                     lash=2e-4),
         jc.Shaft("axle", "gear", "car", K_AXLE, 2.0)],
    )
    return jc.Scenario(
        model=model,
        engine=EngineMap([0.0, 100.0], [0.0, 10000.0], np.array([[0.0, 0.0], [100.0, 100.0]])),
        harmonics=FiringHarmonics(fraction=0.0, offset=0.0),
        throttle=PiecewiseLinear([0.0, 0.03, 0.04], [30.0, 30.0, 0.0], name="throttle"),
        brake=PiecewiseLinear([0.0, 0.03, 0.04], [0.0, 0.0, 120.0], name="brake"),
        hill=Hill(height=0.0), turbine_drag=TurbineDrag(drag=0.0),
        rolling_radius=0.3, road_load=5.0, initial_speed=10.0, initial_position=0.0,
        t0=0.0, t1=t1, epsilon=1e-8,
        engine_node="crank", brake_nodes=("car",), wheel_node="car",
    )


@pytest.fixture(scope="module")
def scenario():
    return own_driveline()


def test_simulate_starts_at_the_rigid_speeds_and_the_mesh_crosses(scenario):
    sim = jc.simulate(scenario, np.linspace(0.0, 0.15, 4))
    assert sim.ok
    names = jc.metric_names(scenario)
    assert names[0] == "pair.time_in_clearance"  # no preset label: the element's name
    # at t0 every DOF turns at the rigid-body speed of v0 = 10 m/s: car 10/0.3, gear the
    # same (a shaft), pinion and crank RATIO times it
    s0 = jc.solve.unflatten(4, sim.ys[0])
    omega = jc.solve.absolute(jc.model.assembled.assemble(scenario.model), s0.q, s0.qd)[1]
    np.testing.assert_allclose(np.asarray(omega), [RATIO * 10 / 0.3, RATIO * 10 / 0.3, 10 / 0.3, 10 / 0.3],
                               rtol=1e-12)
    assert float(sim.surrogates["pair.onsets"]) >= 1.0  # the brake pulls the flanks across the lash


def test_measure_exact_names_the_element_and_attaches_no_crest_class(scenario):
    sol, metrics = jc.measure(scenario, "exact")
    assert sol.ok and list(metrics["meshes"]) == ["pair"]
    assert metrics["meshes"]["pair"]["n_impacts"] >= 1
    assert "surrogate_classes" not in metrics
    # the preset crest does carry its measured classes
    assert jc.metric_class("transmission.impact_energy", jc.hill_crest()) == "chaotic"
    assert jc.metric_class("pair.impact_energy", scenario) == ""


def test_sweep_replicates_and_gradient_by_dotted_names(scenario):
    ens = jc.sweep(scenario, jc.Variants.grid({"element.pair.lash": [1.5e-4, 2.5e-4]}), replicates=4,
                   jitter={"element.axle.stiffness": "5%"})
    assert ens.n_failed == 0 and ens.metrics["pair.time_in_clearance"].shape == (8,)
    assert np.all(np.isfinite(ens.metrics["pair.time_in_clearance"]))
    # a larger lash keeps the flanks apart longer: the cell means order so
    st = ens.statistics()["pair.time_in_clearance"]
    assert st.mean[1] > st.mean[0]
    # the pointwise derivative through the solve against a central difference of two
    # plain solves at ± 2 % of the lash, at the same solver options. The difference has
    # converged (15.87 s/m at ± 2 %, 15.85 at ± 0.5 %); forward mode through the adaptive
    # solve gives 14.95 s/m, 5.8 % below it (the same before the assembled model): the
    # onsets' weights and the step-size control are differentiated along with the dynamics.
    # rtol 0.1 covers that measured gap, not a wrong sign, unit or parameter.
    name, metric, lash = "element.pair.lash", "pair.first_reengagement_time", 2e-4
    options = jc.SolverOptions().scaled(0.01)
    g = jc.gradient(scenario, metric, [name], smoothing=None, epsilon=None, options=options)
    h = 0.02 * lash
    up, down = (float(jc.simulate(jc.set_parameters(scenario, {name: lash + d}), options=options).surrogates[metric])
                for d in (h, -h))
    assert (up - down) > 0  # more lash, later re-engagement
    assert float(np.ravel(g.gradient)[0]) == pytest.approx((up - down) / (2 * h), rel=0.1)
