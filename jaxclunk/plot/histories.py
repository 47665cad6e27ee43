"""The physical quantities a figure plots, from the base state of a solution: absolute
speeds, element twists, mesh displacements and the forcing terms.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..model.assembled import assemble
from ..solve.dynamics import kinematics
from ..solve.external import engine_torques, gradient_torque
from ..solve.state import unflatten


# --- derived time histories ------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Histories:
    """Physical time histories of one solution (finite samples only).

    `t` [s]; `theta`, `omega` (n, n_dofs) absolute angles [rad] and speeds [rad/s];
    `x`, `xd` (n, n_elements) element deformations (rad for shafts, m for meshes) and
    rates; `position` [m]; `mean_speed` ω̄₁ [rad/s]; `throttle` [%]; `engine_mean`,
    `engine_harmonic`, `turbine_drag` [N m] on the engine DOF; `gradient` [N m] road
    gradient torque on the wheel DOF, `road_load` [N m] (its magnitude); `brake` [N m]
    total; `elevation` [m]; `angle` [rad]."""

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    position: np.ndarray
    mean_speed: np.ndarray
    throttle: np.ndarray
    engine_mean: np.ndarray
    engine_harmonic: np.ndarray
    turbine_drag: np.ndarray
    gradient: np.ndarray
    road_load: float
    brake: np.ndarray
    elevation: np.ndarray
    angle: np.ndarray


def histories(scenario, sol) -> Histories:
    """The quantities plotted, from the base state `sol.ys` (rows with NaN dropped), each
    computed by the model's own functions (`jaxclunk.solve.dynamics`), vmapped over the
    samples."""
    m = scenario.model
    ok = np.all(np.isfinite(sol.ys), axis=1)
    e = m.dof_index(scenario.engine_node)

    asm = assemble(m)

    def at(t, y):
        s = unflatten(m.n_dofs, y)
        position, mean_speed = s.position, s.mean_speed
        theta, omega, x, xd = kinematics(asm, y)
        mean, harmonic, drag = engine_torques(scenario, t, theta[e], omega[e], mean_speed)
        return dict(theta=theta, omega=omega, x=x, xd=xd, position=position, mean_speed=mean_speed,
                    throttle=scenario.throttle(t), engine_mean=mean, engine_harmonic=harmonic, turbine_drag=drag,
                    gradient=gradient_torque(scenario, position), brake=scenario.brake(t),
                    elevation=scenario.hill.elevation(position), angle=scenario.hill.angle(position))

    t = np.asarray(sol.ts)[ok]
    values = jax.vmap(at)(jnp.asarray(t), jnp.asarray(np.asarray(sol.ys)[ok]))
    return Histories(t=t, road_load=float(scenario.road_load), **{k: np.asarray(v) for k, v in values.items()})
