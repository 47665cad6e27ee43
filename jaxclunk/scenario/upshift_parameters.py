"""The named parameters of `power_on_upshift`'s knot layout (`jaxclunk.scenario.upshift`),
declared in its scenarios' vocabulary (`jaxclunk.scenario.vocabulary`): composite
parameters (`jaxclunk.scenario.parameters.Composite`), each one number that sets knots of
the shift's pressure and torque-reduction profiles.

- `direct_clutch_transfer_pressure` [Pa]: the direct clutch's pressure at the end of the
  torque phase (knot 3 of its profile), `direct_clutch_lockup_pressure` [Pa] at the end of
  the inertia phase (knot 4), `direct_clutch_ramp_rate` [Pa/s] the inertia phase's apply
  ramp, (lockup − transfer)/inertia phase: setting it moves the lock-up knot, from the
  transfer pressure (applied after the knot values when both are set at once);
- `torque_reduction` r [-]: the engine torque reduction held through the inertia phase
  (both interior knots of its profile);
- `shift_time` t_a [s], `torque_phase` and `inertia_phase` [s]: the upshift's timeline, each
  moving the knots of the band's and the direct clutch's pressures and of the torque
  reduction that follow it (a longer torque phase delays the inertia phase as a whole).

On a scenario without a shift (the crest), or whose profiles are not the upshift's knot
layout, each of them raises a one-line ValueError saying it does not apply.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .parameters import Composite, _shift_required

#: The knot layout of `power_on_upshift`'s direct clutch: 0, shift, end of the torque phase,
#: end of the inertia phase, line pressure.
_DIRECT_KNOTS = 5
_TRANSFER, _LOCKUP = 2, 3


def _direct_profile(s):
    return s.shift.pressures[s.shift.elements.index("direct_clutch")]


def _check_direct(s):
    _shift_required(s)
    if "direct_clutch" not in s.shift.elements or np.shape(_direct_profile(s).times)[-1] != _DIRECT_KNOTS:
        raise ValueError("does not apply to this scenario: it needs the "
                         f"direct clutch's {_DIRECT_KNOTS}-knot profile of power_on_upshift")


def _check_reduction(s):
    _shift_required(s)
    if np.shape(s.shift.torque_reduction.times)[-1] != 5:
        raise ValueError("does not apply to this scenario: it needs power_on_upshift's 5-knot "
                         "torque reduction profile")


def _ramp_get(s):
    p = _direct_profile(s)
    t, v = p.times, p.values
    return (v[..., _LOCKUP] - v[..., _TRANSFER]) / (t[..., _LOCKUP] - t[..., _TRANSFER])


def _ramp_put(s, rate):
    p = _direct_profile(s)
    t, v = p.times, p.values
    lockup = v[..., _TRANSFER] + rate * (t[..., _LOCKUP] - t[..., _TRANSFER])
    return UPSHIFT_PARAMETERS["direct_clutch_lockup_pressure"].put(s, lockup)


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
    _shift_required(s)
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


#: The composite parameters of `power_on_upshift`'s knot layout (module docstring): name → `Composite`.
UPSHIFT_PARAMETERS: dict[str, Composite] = {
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
    "shift_time": Composite(lambda s: (_direct_profile(s).times,), "s", "start of the torque phase t_a",
                            check=_check_timing, get=_timing_get("shift_time"), put=_timing_put("shift_time")),
    "torque_phase": Composite(lambda s: (_direct_profile(s).times,), "s", "length of the torque phase",
                              check=_check_timing, get=_timing_get("torque_phase"), put=_timing_put("torque_phase")),
    "inertia_phase": Composite(lambda s: (_direct_profile(s).times,), "s", "length of the inertia phase",
                               check=_check_timing, get=_timing_get("inertia_phase"),
                               put=_timing_put("inertia_phase")),
}
