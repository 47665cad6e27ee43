"""Small hand-checkable models for the tests (importable by the tests' subprocesses too:
`tests/` on the path)."""

import numpy as np

import jaxclunk
from jaxclunk.scenario.excitations import EngineMap, FiringHarmonics, Hill, PiecewiseLinear, TurbineDrag
from jaxclunk.scenario.scenario import Scenario


def small_driveline():
    """Engine, input shaft and one lash mesh (3 inertias, 100 µm of lash): 30 N m of throttle
    cut and 100 N m of brake applied over 20–30 ms make the flanks cross the lash within
    0.12 s. Its programs compile in a fraction of the preset's time."""
    model = jaxclunk.Model(
        [jaxclunk.Inertia("engine", 0.2), jaxclunk.Inertia("driving", 2.36e-3), jaxclunk.Inertia("driven", 0.5)],
        [jaxclunk.Shaft("input_shaft", "engine", "driving", 5000.0, 1.0),
         jaxclunk.GearMesh("transmission_mesh", "driving", "driven", base_radius=25.08e-3, ratio=1.47,
                           stiffness=5e8, damping=1000.0, lash=1e-4)],
    )
    return Scenario(
        model=model,
        engine=EngineMap([0.0, 100.0], [0.0, 10000.0], np.array([[0.0, 0.0], [100.0, 100.0]])),
        harmonics=FiringHarmonics(fraction=0.0, offset=0.0),
        throttle=PiecewiseLinear([0.0, 0.02, 0.03], [30.0, 30.0, 0.0], name="throttle"),
        brake=PiecewiseLinear([0.0, 0.02, 0.03], [0.0, 0.0, 100.0], name="brake"),
        hill=Hill(height=0.0),
        turbine_drag=TurbineDrag(drag=0.0),
        rolling_radius=0.3, road_load=5.0, initial_speed=10.0, initial_position=0.0,
        t0=0.0, t1=0.12, epsilon=1e-8,
        engine_node="engine", brake_nodes=("driven",), wheel_node="driven",
    )
