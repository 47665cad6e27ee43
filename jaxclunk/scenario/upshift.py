"""The power-on 2→3 upshift of the four-speed gearbox (`jaxclunk.model.gearbox`): a torque
phase, then an inertia phase.

The shift is band-to-clutch: the intermediate band (off-going, holding the reverse sun in
second) releases while the direct clutch (on-coming, locking the carrier to the input for
third) applies; the forward clutch stays applied at line pressure.

Timeline (defaults; pressures [Pa], times [s]):

- until `shift_time`: steady second gear, band at `band_pressure`, direct clutch filled
  to `fill_pressure` (its piston stroked, no slip torque: a released clutch turning with
  the slip of second gear still drags C μ(v) at the fill pressure, so it is small);
- torque phase, `shift_time` … + `torque_phase`: the direct clutch's pressure ramps to
  `transfer_pressure`, taking over the torque, and the band's falls to 0;
- inertia phase: the direct clutch ramps on to `lockup_pressure` over `inertia_phase`,
  pulling the input down to third-gear speed, with the engine torque reduced by
  `torque_reduction` (a fraction) until the clutch should lock; then line pressure.

Level road, throttle held at `throttle` %, vehicle at `initial_speed` [m/s]. The driveline
beyond the ring gear is the 10-DOF preset's.
"""

from __future__ import annotations

from ..model.gearbox import GEARS, four_speed
from .excitations import BrakeProfile, PiecewiseLinear, ThrottleProfile, TurbineDrag
from .preset_names import UPSHIFT
from .scenario import Scenario, preset_scenario
from .shift import ShiftControl

#: Default smoothing width of the friction law [rad/s] (tests/test_shift.py: the lock-up time
#: and engagement energy of the smoothed law against the exact law as w shrinks).
DEFAULT_FRICTION_WIDTH = 0.05

LINE_PRESSURE = 8e5  # Pa


def power_on_upshift(model=None, *, throttle: float = 20.0, initial_speed: float = 15.0, shift_time: float = 0.1,
                     torque_phase: float = 0.08, inertia_phase: float = 0.3, band_pressure: float = 5e5,
                     fill_pressure: float = 0.3e5, transfer_pressure: float = 2.4e5, lockup_pressure: float = 4.0e5,
                     torque_reduction: float = 0.3, width: float = DEFAULT_FRICTION_WIDTH,
                     oscillation_amplitude: float = 0.0, oscillation_frequency: float = 0.0,
                     turbine_drag: float = 2.0, epsilon: float = 1e-9, t1: float = 0.8) -> Scenario:
    """The 2→3 upshift (module docstring) on `model` (default `four_speed()`)."""
    model = four_speed() if model is None else model
    t_a, t_b = shift_time, shift_time + torque_phase
    t_c = t_b + inertia_phase
    line = LINE_PRESSURE
    pressures = {}
    for i in model.friction_elements:
        name = model.elements[i].name
        if name == "forward_clutch":
            pressures[name] = PiecewiseLinear([0.0], [line], name="pressure of forward_clutch")
        elif name == "intermediate_band":
            pressures[name] = PiecewiseLinear([0.0, t_a, t_b], [band_pressure, band_pressure, 0.0],
                                              name="pressure of intermediate_band")
        elif name == "direct_clutch":
            pressures[name] = PiecewiseLinear(
                [0.0, t_a, t_b, t_c, t_c + 0.05], [fill_pressure, fill_pressure, transfer_pressure, lockup_pressure,
                                                   line], name="pressure of direct_clutch")
        else:
            pressures[name] = PiecewiseLinear([0.0], [0.0], name=f"pressure of {name}")
    reduction = PiecewiseLinear([0.0, t_b, t_b + 0.02, t_c - 0.02, t_c], [0.0, 0.0, torque_reduction,
                                                                         torque_reduction, 0.0],
                                name="torque reduction")
    shift = ShiftControl(pressures, torque_reduction=reduction, width=width,
                         oscillation_amplitude=oscillation_amplitude, oscillation_frequency=oscillation_frequency,
                         locked_at_start=GEARS["2"])
    return preset_scenario(
        model,
        vocabulary=UPSHIFT,
        throttle=ThrottleProfile(initial=throttle, final=throttle, tip_out_time=0.0, tip_out_duration=1.0),
        brake=BrakeProfile(tap_level=0.0, hold_level=0.0, tap_time=t1 + 1.0, release_time=t1 + 1.2),
        turbine_drag=TurbineDrag(drag=turbine_drag),
        initial_speed=initial_speed,
        t1=t1,
        epsilon=epsilon,
        shift=shift,
    )
