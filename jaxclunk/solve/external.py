"""The external torques of a scenario on the model's nodes: the engine (the map's mean
torque, the firing harmonics, the turbine's dynamic drag), the brakes, the road (gradient
and road load), and the rates of the two first-order states they drive (the vehicle
position s and the turbine's mean speed ω̄, `jaxclunk.solve.state`).
"""

from __future__ import annotations

import jax.numpy as jnp

from ..scenario.excitations import GRAVITY
from ..scenario.scenario import Scenario


def engine_torques(scenario: Scenario, t, angle, speed, mean_speed, *, harmonics=True):
    """The three torques on the engine node [N m]: the map's mean torque at the throttle
    and speed θ̇_e (times the shift's torque factor 1 − r(t), if the scenario shifts), the
    firing harmonics in θ_e (None, not computed, if `harmonics` is False), and the
    turbine's dynamic drag."""
    mean = scenario.engine(scenario.throttle(t), speed)
    if scenario.shift is not None:
        mean = mean * scenario.shift.torque_factor(t)
    harmonic = scenario.harmonics(mean, angle) if harmonics else None
    return mean, harmonic, scenario.turbine_drag.torque(speed, mean_speed)


def engine_torque(scenario: Scenario, t, angle, speed, mean_speed, *, harmonics=True):
    """Torque on the engine node [N m]: the sum of `engine_torques` (without the firing
    harmonics if `harmonics` is False)."""
    mean, harmonic, drag = engine_torques(scenario, t, angle, speed, mean_speed, harmonics=harmonics)
    torque = mean if harmonic is None else mean + harmonic
    return torque + drag


def brake_torque(scenario: Scenario, t):
    """Torque on each brake node [N m]: −T_brake(t) shared equally."""
    return -scenario.brake(t) / len(scenario.brake_nodes)


def gradient_torque(scenario: Scenario, position):
    """Torque of the road gradient on the wheel node [N m]: −m g sin φ(s) r_w."""
    sin_phi, _ = scenario.hill.sin_cos(position)
    return -scenario.vehicle_mass * GRAVITY * sin_phi * scenario.rolling_radius


def road_torque(scenario: Scenario, position):
    """Torque on the wheel node [N m]: the gradient's and the road load's."""
    return gradient_torque(scenario, position) - scenario.road_load


def position_rate(scenario: Scenario, wheel_speed, position):
    """ṡ = r_w θ̇_wheel cos φ(s) [m/s], the rate of the vehicle position s along the road
    (its horizontal component; the vehicle's speed along the road is r_w θ̇_wheel,
    `jaxclunk.metrics.response.vehicle_speed`)."""
    return scenario.rolling_radius * wheel_speed * scenario.hill.sin_cos(position)[1]


def external_torques(scenario: Scenario, t, theta, omega, position, mean_speed, *, harmonics=True):
    """τ_ext [N m] on every DOF (engine, brake and road torques on their nodes), plus
    (ṡ, dω̄/dt) with ṡ = r_w θ̇_wheel cos φ(s)."""
    m = scenario.model
    e = m.dof_index(scenario.engine_node)
    w = m.dof_index(scenario.wheel_node)
    tau = jnp.zeros(m.n_dofs)
    speed = omega[e]
    tau = tau.at[e].add(engine_torque(scenario, t, theta[e], speed, mean_speed, harmonics=harmonics))
    brake = brake_torque(scenario, t)
    for node in scenario.brake_nodes:
        tau = tau.at[m.dof_index(node)].add(brake)
    tau = tau.at[w].add(road_torque(scenario, position))
    s_dot = position_rate(scenario, omega[w], position)
    wbar_dot = scenario.turbine_drag.mean_speed_rate(speed, mean_speed)
    return tau, s_dot, wbar_dot
