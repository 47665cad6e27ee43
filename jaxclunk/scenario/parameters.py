"""The parameter vocabulary: one name for every number of a scenario.

Named parameters (`PARAMETERS`) give the CLI, the sweeps and the gradient tools one
vocabulary: `get_parameter(s, "lash_transmission")`, `set_parameter(s, "turbine_drag",
0.5)`, or a dotted path for anything else, e.g. `element.input_shaft.stiffness` or
`inertia.turbine`. Setting a parameter validates the scenario again, so a bad value is
named before anything is traced or solved.
"""

from __future__ import annotations

from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._jax.validation import check_bounds
from ..model.presets import MESHES
from .scenario import Scenario, revalidate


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


#: Prefix of the levels of a shaped brake release (`BrakeProfile.release_levels`):
#: `brake_release_level_<i>`, i = 1 … n, fractions [-] of the tap level.
RELEASE_LEVEL = "brake_release_level_"


def _release_level(scenario: Scenario, name: str) -> Callable | None:
    """The accessor of `brake_release_level_<i>` when the brake has an i-th release level."""
    suffix = name[len(RELEASE_LEVEL):]
    levels = getattr(scenario.brake, "release_levels", ())
    if not (name.startswith(RELEASE_LEVEL) and suffix.isdigit() and 1 <= int(suffix) <= len(levels)):
        return None
    i = int(suffix) - 1
    return lambda s: s.brake.release_levels[i]


def _dotted(scenario: Scenario, name: str) -> Callable | None:
    """'element.<name>.<field>', 'inertia.<dof>' or 'brake_release_level_<i>' accessors."""
    if name.startswith(RELEASE_LEVEL):
        return _release_level(scenario, name)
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


def parameter_names(scenario: Scenario) -> list[str]:
    """Every name `set_parameter` accepts for `scenario` (named + dotted)."""
    names = list(PARAMETERS)
    for e in scenario.model.elements:
        for field in ("stiffness", "damping", "base_radius", "ratio", "lash"):
            if hasattr(e, field) and getattr(e, field) is not None:
                names.append(f"element.{e.name}.{field}")
    names += [f"inertia.{n}" for n in scenario.model.dof_names]
    names += [f"{RELEASE_LEVEL}{i}" for i in range(1, len(getattr(scenario.brake, "release_levels", ())) + 1)]
    return names


def parameter_unit(scenario: Scenario, name: str) -> str:
    """The SI unit of parameter `name`: a named one's from `PARAMETERS`; an element's
    stiffness and damping per its deformation (N m/rad, N m s/rad for a shaft; N/m, N s/m
    along a mesh's line of action), its base radius and lash in m, a ratio and a release level
    (a fraction of the tap level) "-", an inertia kg m^2."""
    if name in PARAMETERS:
        return PARAMETERS[name][1]
    accessor(scenario, name)  # an unknown name raises with the valid list
    if name.startswith(RELEASE_LEVEL):
        return "-"
    parts = name.split(".")
    if parts[0] == "inertia":
        return "kg m^2"
    field = parts[2]
    if field in ("base_radius", "lash"):
        return "m"
    if field == "ratio":
        return "-"
    per = scenario.model.elements[scenario.model.element_index(parts[1])].deformation_unit
    force = "N m" if per == "rad" else "N"
    return f"{force}/{per}" if field == "stiffness" else f"{force} s/{per}"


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


def leaf_positions(scenario: Scenario, names) -> list[int]:
    """Position of each parameter's leaf in the scenario pytree: two names with the same
    position (a named parameter and its dotted alias) are one parameter."""
    leaves, treedef = jax.tree_util.tree_flatten(scenario)
    indexed = jax.tree_util.tree_unflatten(treedef, list(range(len(leaves))))
    return [accessor(scenario, n)(indexed) for n in names]


def scalar_parameters(scenario: Scenario) -> tuple[str, ...]:
    """Every scalar parameter `set_parameter` accepts for `scenario` (named and dotted),
    each leaf once: a dotted alias of a named parameter (`element.transmission_mesh.lash`
    for `lash_transmission`) is left out."""
    scalars = []
    for name in parameter_names(scenario):
        try:
            if np.ndim(get_parameter(scenario, name)) == 0:
                scalars.append(name)
        except ValueError:
            continue
    out, seen = [], set()
    for name, leaf in zip(scalars, leaf_positions(scenario, scalars)):  # one flatten for all
        if leaf not in seen:
            seen.add(leaf)
            out.append(name)
    return tuple(out)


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
