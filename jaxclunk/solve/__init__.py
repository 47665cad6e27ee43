"""Time integration: the equations of motion in twist coordinates, solver options, the
Rosenbrock solvers and their stage matrices, the smoothed solve with accumulators, the
event-driven reference of the exact law, and the crossings of the smoothed law.
"""

from .options import (
    SolverOptions as SolverOptions,
    SOLVERS as SOLVERS,
    ROSENBROCK as ROSENBROCK,
    result_code as result_code,
    result_name as result_name,
)
from .accumulators import AbstractAccumulator as AbstractAccumulator, NoAccumulators as NoAccumulators
from .stage_matrix import (
    AbstractStageMatrix as AbstractStageMatrix,
    DenseStageMatrix as DenseStageMatrix,
    SecondOrderStageMatrix as SecondOrderStageMatrix,
)
from .rosenbrock import AbstractRosenbrock as AbstractRosenbrock, Rodas4 as Rodas4, Rodas5P as Rodas5P
from .state import State as State, unflatten as unflatten
from .dynamics import (
    absolute as absolute,
    deformations as deformations,
    kinematics as kinematics,
    vector_field as vector_field,
)
from .external import external_torques as external_torques
from .jacobian import vector_field_jacobian as vector_field_jacobian
from .start import quasi_static_state as quasi_static_state
from .smoothed import (
    integrate as integrate,
    smoothed_problem as smoothed_problem,
    mesh_names as mesh_names,
    lash_properties as lash_properties,
    wheel_jerk as wheel_jerk,
)
from .reference import (
    REFERENCE_OPTIONS as REFERENCE_OPTIONS,
    Transition as Transition,
    EventSolution as EventSolution,
    event_driven_solve as event_driven_solve,
)
from .crossings import crossing_solve as crossing_solve
