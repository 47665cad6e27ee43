"""The hill-crest manoeuvre (the model's default scenario): tip-out, brake tap, release and
brake-and-hold over the crest of a hill, on the second-gear powertrain, and a short
version of it for tests and quick studies.
"""

from __future__ import annotations

from ..model.assembly import Model
from ..model.presets import at_second_gear
from .excitations import BrakeProfile, Hill, ThrottleProfile, TurbineDrag
from .parameters import (
    set_parameters,
)
from .preset_names import CREST
from .scenario import Scenario, preset_scenario

#: Default backlash smoothing width ε [m], from the ε study on the D = 2 crest against the
#: exact law (studies/convergence.py; tested in tests/test_transient.py; the results are
#: on docs/methods/solver.md#the-smoothing-width): the transmission peak impact velocity
#: converges to the exact law's as ε shrinks from 100 nm to 1 nm. The light kHz taps
#: inside a burst penetrate ~1 µm, so a 10 nm law already shifts their rebounds, which
#: the rattle after the release amplifies; at 1 nm the bursts follow the exact law. The
#: narrower width costs the smoothed solves no more steps than 10 nm.
DEFAULT_EPSILON = 1e-9


def hill_crest(
    model: Model | None = None,
    *,
    turbine_drag: float = 2.0,
    epsilon: float = DEFAULT_EPSILON,
    t1: float = 5.0,
) -> Scenario:
    """The hill-crest manoeuvre on the AT powertrain (the model, §6:
    docs/model.md#s6-hill-crest), high drag by default.

    Every numeric leaf is a float64 array: `eqx.filter_jit` treats Python floats as
    static, so with floats each new value of a parameter would compile the solvers
    again; with arrays every scenario of this structure runs one compiled program."""
    return preset_scenario(
        at_second_gear() if model is None else model,
        vocabulary=CREST,
        throttle=ThrottleProfile(),
        brake=BrakeProfile(),
        hill=Hill(),
        turbine_drag=TurbineDrag(drag=turbine_drag),
        initial_speed=12.9,
        initial_position=-50.0,
        t1=t1,
        epsilon=epsilon,
    )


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


def shaped_release(scenario: Scenario, levels) -> Scenario:
    """`scenario` with its brake release shaped through `levels`: n fractions [-] of the tap
    level in [0, 1] at n interior knots equally spaced over the release ramp
    (`BrakeProfile.release_levels`; parameters `brake_release_level_1` … `_n`). The levels
    of a linear ramp, 1 − i/(n + 1), give the unshaped release's brake torque."""
    import dataclasses

    import jax.numpy as jnp

    from .excitations import BrakeProfile
    from .scenario import revalidate

    if not isinstance(scenario, Scenario) or not isinstance(scenario.brake, BrakeProfile):
        raise ValueError("shaped_release: scenario must be a Scenario with a BrakeProfile brake")
    try:
        values = tuple(float(v) for v in levels)
    except (TypeError, ValueError):
        raise ValueError(f"shaped_release: levels must be a sequence of numbers, got {levels!r}") from None
    if not values:
        raise ValueError("shaped_release: levels needs at least one level")
    brake = dataclasses.replace(scenario.brake, release_levels=tuple(jnp.asarray(v) for v in values))
    return revalidate(dataclasses.replace(scenario, brake=brake))
