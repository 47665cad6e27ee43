"""The parameter vocabulary: one name for every number of a scenario.

Named parameters (`PARAMETERS`) give the CLI, the sweeps and the gradient tools one
vocabulary: `get_parameter(s, "lash_transmission")`, `set_parameter(s, "turbine_drag",
0.5)`, or a dotted path for anything else, e.g. `element.input_shaft.stiffness` or
`inertia.turbine`. Setting a parameter validates the scenario again, so a bad value is
named before anything is traced or solved.

Shift parameters (`SHIFT_PARAMETERS`, for `jaxclunk.scenario.upshift.power_on_upshift` on
the `four_speed` gearbox) are composite: one number that sets several leaves, or one knot
of a pressure profile (`Composite`):

- `friction_slope` dμ/dv [s/rad]: the slope of the friction coefficient of every clutch
  and band at once. `four_speed` gives every friction element one `FrictionCoefficient`
  (one lining and one fluid), so one number moves them together; per element it is the
  dotted `element.<name>.friction.slope` (also `.static`, `.kinetic`, `.stribeck_speed`).
  Reading it where the elements' slopes differ is refused (name them one by one).
- `lash_planetary` δ [m], `mesh_damping_planetary` c [N s/m], `mesh_stiffness_planetary`
  k [N/m]: all four meshes of the Ravigneaux set at once (per mesh: `element.ring_mesh.lash` ...).
- `direct_clutch_transfer_pressure` [Pa]: the direct clutch's pressure at the end of the
  torque phase (knot 3 of its profile), `direct_clutch_lockup_pressure` [Pa] at the end of
  the inertia phase (knot 4), `direct_clutch_ramp_rate` [Pa/s] the inertia phase's apply
  ramp, (lockup − transfer)/inertia phase: setting it moves the lock-up knot, from the
  transfer pressure (applied after the knot values when both are set at once);
- `torque_reduction` r [-]: the engine torque reduction held through the inertia phase
  (both interior knots of its profile);
- `friction_width` w [rad/s]: the smoothed friction law's width (numerical, no band);
- `shift_time` t_a [s], `torque_phase` and `inertia_phase` [s]: the upshift's timeline, each
  moving the knots of the band's and the direct clutch's pressures and of the torque
  reduction that follow it (a longer torque phase delays the inertia phase as a whole).

On a scenario without a shift (the crest), or whose profiles are not the upshift's knot
layout, each of them raises a one-line ValueError saying it does not apply.
"""

from __future__ import annotations

from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._jax.validation import check_bounds, is_concrete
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


# --- composite parameters of a shift ----------------------------------------------------
class Composite:
    """A parameter that is not one leaf: `nodes(s)` the leaves it sets (a tuple; the value
    is written to each, or with `knots` to entries of one array leaf), `unit`,
    `description`; `late` parameters are applied after the others in one `set_parameters`
    call (a rate reads the knot it starts from). `check(s)` raises ValueError when it does
    not apply to `s`."""

    def __init__(self, nodes, unit, description, *, knots=None, check=None, get=None, put=None, late=False):
        self.nodes, self.unit, self.description = nodes, unit, description
        self.knots, self._check, self._get, self._put, self.late = knots, check, get, put, late

    def check(self, s):
        if self._check is not None:
            self._check(s)

    def __call__(self, s):
        """The value: the first node's (or the knot's); tied leaves that differ are refused."""
        self.check(s)
        if self._get is not None:
            return self._get(s)
        leaves = self.nodes(s)
        if self.knots is not None:
            return leaves[0][..., self.knots[0]]
        first = leaves[0]
        if is_concrete(leaves) and any(np.shape(x) != np.shape(first) or np.any(np.asarray(x) != np.asarray(first))
                                       for x in leaves[1:]):
            raise ValueError(f"is ambiguous here: the {len(leaves)} values it ties differ ({[np.asarray(x).tolist() for x in leaves]}); "
                             "set it to tie them, or address them one by one by their dotted names")
        return first

    def put(self, s, value):
        self.check(s)
        value = jnp.asarray(value, dtype=float)
        if self._put is not None:
            return self._put(s, value)
        leaves = self.nodes(s)
        if self.knots is not None:
            (arr,) = leaves
            arr = jnp.asarray(arr, dtype=float)
            shape = jnp.broadcast_shapes(arr.shape, value.shape + arr.shape[-1:])
            new = jnp.broadcast_to(arr, shape)
            for k in self.knots:
                new = new.at[..., k].set(value)
            return eqx.tree_at(self.nodes, s, (new,))
        return eqx.tree_at(self.nodes, s, tuple(value for _ in leaves))


#: The knot layout of `power_on_upshift`'s direct clutch: 0, shift, end of the torque phase,
#: end of the inertia phase, line pressure.
_DIRECT_KNOTS = 5
_TRANSFER, _LOCKUP = 2, 3


def _shift_required(what):
    def check(s):
        if getattr(s, "shift", None) is None:
            raise ValueError("does not apply to this scenario: it has no shift control (an upshift parameter)")
    return check


def _direct_profile(s):
    return s.shift.pressures[s.shift.elements.index("direct_clutch")]


def _check_direct(s):
    _shift_required("a direct-clutch pressure parameter")(s)
    if "direct_clutch" not in s.shift.elements or np.shape(_direct_profile(s).times)[-1] != _DIRECT_KNOTS:
        raise ValueError("does not apply to this scenario: it needs the "
                         f"direct clutch's {_DIRECT_KNOTS}-knot profile of power_on_upshift")


def _check_reduction(s):
    _shift_required("torque_reduction")(s)
    if np.shape(s.shift.torque_reduction.times)[-1] != 5:
        raise ValueError("does not apply to this scenario: it needs power_on_upshift's 5-knot "
                         "torque reduction profile")


def _friction_elements(s):
    return tuple(s.model.elements[i] for i in s.model.friction_elements)


def _check_friction(s):
    if not s.model.friction_elements:
        raise ValueError("does not apply to this scenario: its model has no clutches or bands")


def _planetary(s):
    from ..model.planetary import PlanetaryMesh

    return tuple(e for e in s.model.elements if isinstance(e, PlanetaryMesh))


def _check_planetary(name):
    def check(s):
        if not _planetary(s):
            raise ValueError("does not apply to this scenario: its model has no planetary meshes")
    return check


def _ramp_get(s):
    p = _direct_profile(s)
    t, v = p.times, p.values
    return (v[..., _LOCKUP] - v[..., _TRANSFER]) / (t[..., _LOCKUP] - t[..., _TRANSFER])


def _ramp_put(s, rate):
    p = _direct_profile(s)
    t, v = p.times, p.values
    lockup = v[..., _TRANSFER] + rate * (t[..., _LOCKUP] - t[..., _TRANSFER])
    return SHIFT_PARAMETERS["direct_clutch_lockup_pressure"].put(s, lockup)


#: The knots each timing of `power_on_upshift` moves, by profile (indices into its knots):
#: the start of the shift t_a moves every knot after t = 0, the torque phase's length the
#: knots from its end t_b on, the inertia phase's length those from its end t_c on.
_TIMING_KNOTS = {
    "shift_time": {"intermediate_band": (1, 2), "direct_clutch": (1, 2, 3, 4), "reduction": (1, 2, 3, 4)},
    "torque_phase": {"intermediate_band": (2,), "direct_clutch": (2, 3, 4), "reduction": (1, 2, 3, 4)},
    "inertia_phase": {"direct_clutch": (3, 4), "reduction": (3, 4)},
}
#: The knot layout `power_on_upshift` builds: knots per profile.
_LAYOUT = {"intermediate_band": 3, "direct_clutch": 5, "reduction": 5}


def _check_timing(s):
    _shift_required("a shift timing")(s)
    knots = {n: np.shape(p.times)[-1] for n, p in zip(s.shift.elements, s.shift.pressures)}
    knots["reduction"] = np.shape(s.shift.torque_reduction.times)[-1]
    if any(knots.get(n) != k for n, k in _LAYOUT.items()):
        raise ValueError("does not apply to this scenario: it needs power_on_upshift's knot layout (band 3, direct "
                         f"clutch 5, torque reduction 5 knots), got {knots}")


def _timing_get(name):
    def get(s):
        t = _direct_profile(s).times
        if name == "shift_time":
            return t[..., 1]
        if name == "torque_phase":
            return t[..., 2] - t[..., 1]
        return t[..., 3] - t[..., 2]
    return get


def _timing_put(name):
    def put(s, value):
        delta = value - _timing_get(name)(s)
        profiles = {n: p for n, p in zip(s.shift.elements, s.shift.pressures)}
        for profile_name, idx in _TIMING_KNOTS[name].items():
            if profile_name == "reduction":
                where = lambda s_: s_.shift.torque_reduction.times  # noqa: E731
                times = s.shift.torque_reduction.times
            else:
                j = s.shift.elements.index(profile_name)
                where = lambda s_, j=j: s_.shift.pressures[j].times  # noqa: E731
                times = profiles[profile_name].times
            times = jnp.asarray(times, dtype=float)
            shape = jnp.broadcast_shapes(times.shape, jnp.shape(delta) + times.shape[-1:])
            new = jnp.broadcast_to(times, shape)
            for k in idx:
                new = new.at[..., k].add(delta)
            s = eqx.tree_at(where, s, new)
        return s
    return put


#: The composite parameters of a shift (module docstring): name → `Composite`.
SHIFT_PARAMETERS: dict[str, Composite] = {
    "friction_slope": Composite(lambda s: tuple(e.friction.slope for e in _friction_elements(s)), "s/rad",
                                "friction slope dμ/dv of every clutch and band", check=_check_friction),
    "lash_planetary": Composite(lambda s: tuple(e.lash for e in _planetary(s)), "m",
                                "lash δ of every planetary mesh", check=_check_planetary("lash_planetary")),
    "mesh_damping_planetary": Composite(lambda s: tuple(e.damping for e in _planetary(s)), "N s/m",
                                        "damping of every planetary mesh",
                                        check=_check_planetary("mesh_damping_planetary")),
    "mesh_stiffness_planetary": Composite(lambda s: tuple(e.stiffness for e in _planetary(s)), "N/m",
                                          "stiffness of every planetary mesh",
                                          check=_check_planetary("mesh_stiffness_planetary")),
    "direct_clutch_transfer_pressure": Composite(lambda s: (_direct_profile(s).values,), "Pa",
                                                 "direct clutch pressure at the end of the torque phase",
                                                 knots=(_TRANSFER,), check=_check_direct),
    "direct_clutch_lockup_pressure": Composite(lambda s: (_direct_profile(s).values,), "Pa",
                                               "direct clutch pressure at the end of the inertia phase",
                                               knots=(_LOCKUP,), check=_check_direct),
    "direct_clutch_ramp_rate": Composite(lambda s: (_direct_profile(s).values,), "Pa/s",
                                         "direct clutch apply ramp of the inertia phase", check=_check_direct,
                                         get=_ramp_get, put=_ramp_put, late=True),
    "torque_reduction": Composite(lambda s: (s.shift.torque_reduction.values,), "-",
                                  "engine torque reduction of the inertia phase", knots=(2, 3),
                                  check=_check_reduction),
    "friction_width": Composite(lambda s: (s.shift.width,), "rad/s", "smoothing width of the friction law",
                                check=_shift_required("friction_width")),
    "shift_time": Composite(lambda s: (_direct_profile(s).times,), "s", "start of the torque phase t_a",
                            check=_check_timing, get=_timing_get("shift_time"), put=_timing_put("shift_time")),
    "torque_phase": Composite(lambda s: (_direct_profile(s).times,), "s", "length of the torque phase",
                              check=_check_timing, get=_timing_get("torque_phase"), put=_timing_put("torque_phase")),
    "inertia_phase": Composite(lambda s: (_direct_profile(s).times,), "s", "length of the inertia phase",
                               check=_check_timing, get=_timing_get("inertia_phase"),
                               put=_timing_put("inertia_phase")),
}

#: Fields of a friction element's `FrictionCoefficient` addressable as `element.<name>.friction.<field>`.
FRICTION_FIELDS = ("static", "kinetic", "stribeck_speed", "slope")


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
    if (len(parts) == 4 and parts[0] == "element" and parts[2] == "friction" and parts[3] in FRICTION_FIELDS
            and parts[1] in model.element_names):
        i = model.element_index(parts[1])
        if i not in model.friction_elements:
            return None
        return lambda s: getattr(s.model.elements[i].friction, parts[3])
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
    names = list(PARAMETERS) + [n for n, c in SHIFT_PARAMETERS.items() if _applies(c, scenario)]
    for i in scenario.model.friction_elements:
        names += [f"element.{scenario.model.elements[i].name}.friction.{f}" for f in FRICTION_FIELDS]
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
    if name in SHIFT_PARAMETERS:
        return SHIFT_PARAMETERS[name].unit
    accessor(scenario, name)  # an unknown name raises with the valid list
    if name.startswith(RELEASE_LEVEL):
        return "-"
    parts = name.split(".")
    if len(parts) == 4:  # element.<name>.friction.<field>
        return {"stribeck_speed": "rad/s", "slope": "s/rad"}.get(parts[3], "-")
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


def _applies(composite: Composite, scenario: Scenario) -> bool:
    try:
        composite.check(scenario)
    except ValueError:
        return False
    return True


def accessor(scenario: Scenario, name: str) -> Callable:
    if name in PARAMETERS:
        return PARAMETERS[name][0]
    if name in SHIFT_PARAMETERS:
        return SHIFT_PARAMETERS[name]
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
    except ValueError as err:
        if isinstance(acc, Composite):
            raise ValueError(f"scenario parameter {name!r} {err}") from None
        raise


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
    late = [n for n in values if isinstance(accessor(scenario, n), Composite) and accessor(scenario, n).late]
    for name in [n for n in values if n not in late] + late:
        value = values[name]
        acc = accessor(scenario, name)
        if isinstance(acc, Composite):
            try:
                acc.check(scenario)
            except ValueError as err:
                raise ValueError(f"scenario parameter {name!r} {err}") from None
            scenario = acc.put(scenario, value)
            continue
        if _read(scenario, name, acc) is None:
            raise ValueError(f"scenario parameter {name!r} is not set in this scenario (None)")
        scenario = eqx.tree_at(acc, scenario, jnp.asarray(value, dtype=float))
    return revalidate(scenario)


def leaf_positions(scenario: Scenario, names) -> list[int]:
    """Position of each parameter's leaf in the scenario pytree: two names with the same
    position (a named parameter and its dotted alias) are one parameter."""
    leaves, treedef = jax.tree_util.tree_flatten(scenario)
    indexed = jax.tree_util.tree_unflatten(treedef, list(range(len(leaves))))
    out = []
    for n in names:
        acc = accessor(scenario, n)
        if isinstance(acc, Composite):  # the tuple of its leaves (and knots): a parameter of its own
            out.append((*acc.nodes(indexed), acc.knots or acc.late, acc.description))
        else:
            out.append(acc(indexed))
    return out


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
