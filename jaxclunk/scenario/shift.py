"""The control of a gear shift: apply pressures of the friction elements, their oscillation,
and the engine torque reduction of the inertia phase.

Apply pressure of friction element f [Pa]:

    p_f(t) = P_f(t) (1 + a sin(2π f_p t)),

with P_f a piecewise-linear profile (knot times non-decreasing, pressures ≥ 0), `a` the
relative amplitude of the pressure oscillation (0: none) and f_p its frequency [Hz]. Engine
torque during the shift: T_e (1 − r(t)), with r(t) ∈ [0, 1] the torque reduction profile
(spark retard or fuel cut-off in the inertia phase).

`width` w [rad/s] is the smoothing width of the smoothed friction law
(`jaxclunk.model.friction`); `locked_at_start` names the friction elements stuck at t0 (the
gear the shift starts in), from which the quasi-static initial state is found.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._jax.validation import check_finite, check_nonnegative, check_positive, check_sorted, is_concrete
from .excitations import PiecewiseLinear


class ShiftControl(eqx.Module):
    """Pressures and torque reduction of a shift (module docstring). `elements` (static):
    the friction elements' names, in the order of `pressures`."""

    elements: tuple[str, ...] = eqx.field(static=True)
    pressures: tuple[PiecewiseLinear, ...]
    torque_reduction: PiecewiseLinear
    width: ArrayLike
    oscillation_amplitude: ArrayLike
    oscillation_frequency: ArrayLike
    locked_at_start: tuple[str, ...] = eqx.field(static=True)

    def __init__(self, pressures: dict, *, torque_reduction: PiecewiseLinear | None = None, width=0.05,
                 oscillation_amplitude=0.0, oscillation_frequency=0.0, locked_at_start=()):
        if not isinstance(pressures, dict) or not pressures:
            raise ValueError("shift: pressures must be a non-empty {element name: PiecewiseLinear} mapping")
        profiles = []
        for name, profile in pressures.items():
            if not isinstance(profile, PiecewiseLinear):
                try:
                    times, values = profile
                except (TypeError, ValueError):
                    raise ValueError(f"shift: pressure of {name!r} must be a PiecewiseLinear or (times, values), "
                                     f"got {profile!r}") from None
                profile = PiecewiseLinear(times, values, name=f"shift: pressure of {name!r}")
            profiles.append(profile)
        self.elements = tuple(pressures)
        self.pressures = tuple(profiles)
        self.torque_reduction = (PiecewiseLinear([0.0], [0.0], name="shift: torque reduction")
                                 if torque_reduction is None else torque_reduction)
        self.width = jnp.asarray(width, dtype=float)
        self.oscillation_amplitude = jnp.asarray(oscillation_amplitude, dtype=float)
        self.oscillation_frequency = jnp.asarray(oscillation_frequency, dtype=float)
        self.locked_at_start = tuple(locked_at_start)

    def __check_init__(self):
        # the profiles' knots, field by field (a swept knot value carries a lane axis its
        # times do not): sorted times, finite non-negative pressures
        for name, profile in zip(self.elements, self.pressures):
            check_sorted(f"shift: pressure of {name!r}: knot times", profile.times)
            check_finite(f"shift: pressure of {name!r}: knot values", profile.values)
            check_nonnegative(f"shift: pressure of {name!r} (knot values, Pa)", profile.values)
        check_sorted("shift: torque reduction: knot times", self.torque_reduction.times)
        check_finite("shift: torque reduction: knot values", self.torque_reduction.values)
        check_positive("shift: width (friction smoothing, rad/s)", self.width)
        check_nonnegative("shift: oscillation_amplitude", self.oscillation_amplitude)
        check_nonnegative("shift: oscillation_frequency", self.oscillation_frequency)
        if is_concrete(self.oscillation_amplitude) and np.any(np.asarray(self.oscillation_amplitude) >= 1.0):
            raise ValueError("shift: oscillation_amplitude is relative to the pressure and must be below 1, got "
                             f"{np.asarray(self.oscillation_amplitude).tolist()}")
        r = self.torque_reduction.values
        if is_concrete(r) and (np.any(np.asarray(r) < 0) or np.any(np.asarray(r) > 1)):
            raise ValueError(f"shift: torque reduction is a fraction in [0, 1], got {np.asarray(r).tolist()}")
        unknown = [n for n in self.locked_at_start if n not in self.elements]
        if unknown:
            raise ValueError(f"shift: locked_at_start names {unknown}, which have no pressure profile")

    def pressure(self, t):
        """p_f(t) [Pa] of every element, in `elements` order, shape (n_friction,)."""
        base = jnp.stack([profile(t) for profile in self.pressures])
        phase = 2.0 * jnp.pi * self.oscillation_frequency * t
        return base * (1.0 + self.oscillation_amplitude * jnp.sin(phase))

    def torque_factor(self, t):
        """1 − r(t) [-]: the fraction of the engine's torque delivered."""
        return 1.0 - self.torque_reduction(t)

    def check_model(self, model) -> None:
        """Every friction element of `model` has a profile and every profile an element."""
        friction = [model.elements[i].name for i in model.friction_elements]
        if tuple(friction) != self.elements:
            missing = [n for n in friction if n not in self.elements]
            extra = [n for n in self.elements if n not in friction]
            if missing or extra:
                raise ValueError(f"shift: pressure profiles must cover the model's friction elements {friction}: "
                                 f"missing {missing}, unknown {extra}")
            raise ValueError(f"shift: pressure profiles must follow the model's order of friction elements {friction}")
        # a friction element locked at the start must hold: pressure > 0 at t0
        for name, profile in zip(self.elements, self.pressures):
            if name in self.locked_at_start and is_concrete((profile.times, profile.values)) and np.any(
                    _at_start(profile) <= 0):
                raise ValueError(f"shift: {name!r} is locked at the start but has no apply pressure there "
                                 "(a clutch with no capacity cannot hold)")


def _at_start(profile: PiecewiseLinear) -> np.ndarray:
    """The profile's value(s) at t = 0, per lane where its knots carry a lane axis (a swept
    knot time or value; `np.interp` row by row, for the check only)."""
    times, values = np.broadcast_arrays(np.asarray(profile.times, dtype=float), np.asarray(profile.values, dtype=float))
    rows = zip(times.reshape(-1, times.shape[-1]), values.reshape(-1, values.shape[-1]))
    return np.array([np.interp(0.0, t, v) for t, v in rows])
