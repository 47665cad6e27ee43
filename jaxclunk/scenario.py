"""A scenario: model + excitations + initial-state rule + horizon, as one pytree.

Every numeric field is a leaf that may carry a batch axis (for `jax.vmap`) or be
differentiated. Named parameters (`PARAMETERS`) give the CLI, the sweeps and the
gradient tools one vocabulary: `get_parameter(s, "lash_transmission")`,
`set_parameter(s, "turbine_drag", 0.5)`, or a dotted path for anything else, e.g.
`element.input_shaft.stiffness` or `inertia.turbine`.
"""

from __future__ import annotations

from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ._validation import check_bounds, check_positive, check_nonnegative, is_concrete
from .excitations import (
    BrakeProfile,
    EngineMap,
    FiringHarmonics,
    Hill,
    PiecewiseLinear,
    ThrottleProfile,
    TurbineDrag,
)
from .model import Model
from .presets import MESHES, at_second_gear


class Scenario(eqx.Module):
    """A transient manoeuvre of a driveline model.

    Nodes (static): `engine_node` carries engine torque and turbine drag, `brake_nodes`
    share the brake torque equally (opposing forward rotation), `wheel_node` is the
    vehicle DOF carrying road gradient and road load.

    `rolling_radius` r_w [m]; vehicle mass m = J_wheel / r_w² [kg]; `road_load` [N m]
    (constant, opposing motion); `initial_speed` v₀ [m/s]; `initial_position` x₀ [m];
    `t0`, `t1` [s]; `epsilon` ε [m], the smoothing width of the backlash law.
    """

    model: Model
    engine: EngineMap
    harmonics: FiringHarmonics
    throttle: ThrottleProfile | PiecewiseLinear
    brake: BrakeProfile | PiecewiseLinear
    hill: Hill
    turbine_drag: TurbineDrag
    rolling_radius: ArrayLike
    road_load: ArrayLike
    initial_speed: ArrayLike
    initial_position: ArrayLike
    t0: ArrayLike
    t1: ArrayLike
    epsilon: ArrayLike
    engine_node: str = eqx.field(static=True)
    brake_nodes: tuple[str, ...] = eqx.field(static=True)
    wheel_node: str = eqx.field(static=True)

    def __check_init__(self):
        check_positive("scenario: rolling_radius", self.rolling_radius)
        check_nonnegative("scenario: road_load", self.road_load)
        check_positive("scenario: epsilon", self.epsilon)
        check_nonnegative("scenario: t0", self.t0)
        if is_concrete((self.t0, self.t1)):
            import numpy as np

            if not np.all(np.isfinite(np.asarray(self.t1))) or np.any(np.asarray(self.t1) <= np.asarray(self.t0)):
                raise ValueError(f"scenario: horizon t1 = {self.t1} must be finite and after t0 = {self.t0}")
        for node in (self.engine_node, *self.brake_nodes, self.wheel_node):
            self.model.dof_index(node)

    @property
    def vehicle_mass(self):
        return self.model.inertias[self.model.dof_index(self.wheel_node)].inertia / self.rolling_radius**2

    def validate(self) -> "Scenario":
        """Re-run every check (after `eqx.tree_at` edits, which bypass constructors)."""
        return revalidate(self)


#: Default backlash smoothing width ε [m], from the ε study on the D = 2 crest against the
#: exact law (studies/convergence.py; tested in tests/test_transient.py):
#: the transmission peak impact velocity is off by 32 %, 11 % and 0.0 % at ε = 1e-7, 1e-8
#: and 1e-9 m. The light kHz taps inside a burst penetrate ~1 µm, so a 10 nm law already
#: shifts their rebounds by ~1 %, which the rattle after the release amplifies; at 1 nm
#: the bursts follow the exact law (first separation within 3 ns). The smoothed solves
#: take no more steps at 1 nm (full crest, plain defaults: 14.7k vs 16.6k at 10 nm).
DEFAULT_EPSILON = 1e-9


def hill_crest(
    model: Model | None = None,
    *,
    turbine_drag: float = 2.0,
    epsilon: float = DEFAULT_EPSILON,
    t1: float = 5.0,
) -> Scenario:
    """The hill-crest manoeuvre of spec §6 on the AT powertrain (high drag by default).

    Every numeric leaf is a float64 array: `eqx.filter_jit` treats Python floats as
    static, so with floats each new value of a parameter would compile the solvers
    again; with arrays every scenario of this structure runs one compiled program."""
    return _float_leaves_as_arrays(Scenario(
        model=at_second_gear() if model is None else model,
        engine=EngineMap.from_csv(),
        harmonics=FiringHarmonics(),
        throttle=ThrottleProfile(),
        brake=BrakeProfile(),
        hill=Hill(),
        turbine_drag=TurbineDrag(drag=turbine_drag),
        rolling_radius=0.31,
        road_load=30.0,
        initial_speed=12.9,
        initial_position=-50.0,
        t0=0.0,
        t1=t1,
        epsilon=epsilon,
        engine_node="turbine",
        brake_nodes=("right_hub", "left_hub"),
        wheel_node="vehicle",
    ))


def _float_leaves_as_arrays(tree):
    def leaf(x):
        if isinstance(x, (int, float, np.floating, np.integer)) and not isinstance(x, bool):
            return jnp.asarray(x, dtype=float)
        return x

    return jax.tree_util.tree_map(leaf, tree)


def short_hill_crest(model: Model | None = None, *, turbine_drag: float = 2.0, epsilon: float = DEFAULT_EPSILON,
                     t1: float = 1.0) -> Scenario:
    """The driver inputs of the hill crest moved into the first second (tip-out and brake
    tap at 0.3 s, release at 0.78 s) for tests, quick studies and notebooks: the same
    sequence of tip-out, tap, release and hold, about a third of the full run's steps.
    The road is not moved: the car is still ~40 m before the crest, on a slope, where the
    full run's release is near the crest; and the driveline is still settling from the
    quasi-static start. A smoke-test manoeuvre, not the published one."""
    return set_parameters(
        hill_crest(model, turbine_drag=turbine_drag, epsilon=epsilon, t1=t1),
        {"throttle_tip_out_time": 0.3, "brake_tap_time": 0.3, "brake_release_time": 0.78},
    )


# --- named parameters ------------------------------------------------------------------
def _mesh(short: str) -> Callable:
    name = MESHES[short]
    return lambda s: s.model.elements[s.model.element_index(name)]


#: Named scalar parameters: name → (accessor, unit, description, positive?).
PARAMETERS: dict[str, tuple[Callable, str, str]] = {
    "lash_transmission": (lambda s: _mesh("transmission")(s).lash, "m", "transmission mesh clearance δ"),
    "lash_final_drive": (lambda s: _mesh("final_drive")(s).lash, "m", "final-drive clearance δ"),
    "turbine_drag": (lambda s: s.turbine_drag.drag, "N m s/rad", "turbine dynamic drag D"),
    "turbine_time_constant": (lambda s: s.turbine_drag.time_constant, "s", "mean-speed low-pass τ"),
    "epsilon": (lambda s: s.epsilon, "m", "backlash smoothing width ε"),
    "brake_tap_time": (lambda s: s.brake.tap_time, "s", "start of the brake tap"),
    "brake_tap_rise": (lambda s: s.brake.tap_rise, "s", "rise time of the tap"),
    "brake_tap_level": (lambda s: s.brake.tap_level, "N m", "tap brake torque"),
    "brake_release_time": (lambda s: s.brake.release_time, "s", "start of the release"),
    "brake_release_duration": (lambda s: s.brake.release_duration, "s", "release ramp duration"),
    "brake_reapply_delay": (lambda s: s.brake.reapply_delay, "s", "pause before reapplying"),
    "brake_reapply_rise": (lambda s: s.brake.reapply_rise, "s", "reapply ramp duration"),
    "brake_hold_level": (lambda s: s.brake.hold_level, "N m", "brake-and-hold torque"),
    "throttle_initial": (lambda s: s.throttle.initial, "%", "throttle before tip-out"),
    "throttle_final": (lambda s: s.throttle.final, "%", "throttle after tip-out"),
    "throttle_tip_out_time": (lambda s: s.throttle.tip_out_time, "s", "start of the tip-out"),
    "throttle_tip_out_duration": (lambda s: s.throttle.tip_out_duration, "s", "tip-out ramp duration"),
    "hill_height": (lambda s: s.hill.height, "m", "hill height h"),
    "hill_width": (lambda s: s.hill.width, "m", "hill width w"),
    "road_load": (lambda s: s.road_load, "N m", "road load torque"),
    "initial_speed": (lambda s: s.initial_speed, "m/s", "initial vehicle speed v₀"),
    "harmonic_fraction": (lambda s: s.harmonics.fraction, "-", "firing harmonic fraction"),
    "harmonic_offset": (lambda s: s.harmonics.offset, "N m", "firing harmonic offset"),
    "rolling_radius": (lambda s: s.rolling_radius, "m", "tyre rolling radius"),
}


def _dotted(scenario: Scenario, name: str) -> Callable | None:
    """'element.<name>.<field>' or 'inertia.<dof>' accessors."""
    parts = name.split(".")
    model = scenario.model
    if len(parts) == 3 and parts[0] == "element" and parts[1] in model.element_names:
        i = model.element_index(parts[1])
        field = parts[2]
        if field == "lash":
            field = "lash"
        if not hasattr(model.elements[i], field) or field in ("name", "nodes"):
            return None
        return lambda s: getattr(s.model.elements[i], field)
    if len(parts) == 2 and parts[0] == "inertia" and parts[1] in model.dof_names:
        i = model.dof_index(parts[1])
        return lambda s: s.model.inertias[i].inertia
    return None


def parameter_names(scenario: Scenario | None = None) -> list[str]:
    """Every name `set_parameter` accepts for `scenario` (named + dotted)."""
    scenario = hill_crest() if scenario is None else scenario
    names = list(PARAMETERS)
    for e in scenario.model.elements:
        for field in ("stiffness", "damping", "base_radius", "ratio", "lash"):
            if hasattr(e, field) and getattr(e, field) is not None:
                names.append(f"element.{e.name}.{field}")
    names += [f"inertia.{n}" for n in scenario.model.dof_names]
    return names


def accessor(scenario: Scenario, name: str) -> Callable:
    if name in PARAMETERS:
        return PARAMETERS[name][0]
    acc = _dotted(scenario, name)
    if acc is None:
        valid = ", ".join(parameter_names(scenario))
        raise ValueError(f"unknown scenario parameter {name!r}; valid names: {valid}")
    return acc


def _read(scenario: Scenario, name: str, acc: Callable):
    """acc(scenario), with a named parameter that the scenario's parts do not have (e.g.
    `brake_tap_time` when the brake is a `PiecewiseLinear`) reported as a ValueError."""
    try:
        return acc(scenario)
    except AttributeError as err:
        raise ValueError(f"scenario parameter {name!r} does not apply to this scenario: {err}") from None


def get_parameter(scenario: Scenario, name: str):
    value = _read(scenario, name, accessor(scenario, name))
    if value is None:
        raise ValueError(f"scenario parameter {name!r} is not set in this scenario (None)")
    return value


def set_parameter(scenario: Scenario, name: str, value) -> Scenario:
    """A copy of `scenario` with parameter `name` = `value` (validated)."""
    return set_parameters(scenario, {name: value})


def set_parameters(scenario: Scenario, values: dict) -> Scenario:
    """A copy with several parameters replaced at once, then every check re-run, so a
    combination (e.g. knot order) is validated as a whole."""
    for name, value in values.items():
        acc = accessor(scenario, name)
        if _read(scenario, name, acc) is None:
            raise ValueError(f"scenario parameter {name!r} is not set in this scenario (None)")
        scenario = eqx.tree_at(acc, scenario, jnp.asarray(value, dtype=float))
    return revalidate(scenario)


def check_parameter_bounds(scenario: Scenario, bounds: dict) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Names, lower and upper bounds; each bound finite with lo < hi, and the scenario
    valid at both (so a negative bound of a positive parameter is refused here)."""
    names, lo, hi = check_bounds("bounds", bounds)
    for end in (lo, hi):  # each end alone is a valid scenario (positivity, knot order)
        for name, v in zip(names, end):
            try:
                set_parameters(scenario, {name: v})
            except ValueError as err:
                raise ValueError(f"bounds: {v} of {name!r} is not a valid value: {err}") from None
    return names, lo, hi


def revalidate(scenario: Scenario) -> Scenario:
    """Run every constructor check of the scenario and its parts on their current values."""
    from .elements import Damper, GearMesh, Inertia, Shaft, Spring

    m = scenario.model
    for j in m.inertias:
        Inertia(j.name, j.inertia)
    for e in m.elements:
        if isinstance(e, GearMesh):
            GearMesh(e.name, *e.nodes, base_radius=e.base_radius, ratio=e.ratio,
                     stiffness=e.stiffness, damping=e.damping, lash=e.lash)
        elif isinstance(e, Shaft):
            Shaft(e.name, *e.nodes, e.stiffness, e.damping)
        elif isinstance(e, Spring):
            Spring(e.name, *e.nodes, e.stiffness, e.damping)
        elif isinstance(e, Damper):
            Damper(e.name, *e.nodes, e.damping)
    parts = {"harmonics": scenario.harmonics, "throttle": scenario.throttle, "brake": scenario.brake,
             "hill": scenario.hill, "turbine_drag": scenario.turbine_drag}
    for part_name, part in parts.items():
        if hasattr(part, "__check_init__"):
            part.__check_init__()
        elif isinstance(part, PiecewiseLinear):
            PiecewiseLinear(part.times, part.values, name=part_name)
    scenario.__check_init__()
    return scenario
