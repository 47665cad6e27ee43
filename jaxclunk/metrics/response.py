"""Vehicle response metrics: how quickly the car answers the driver, the cost side of clunk.

The paper's conclusion, "reducing the rate of application of tip-in/out or brake torque
will attenuate the problem, however, this is to the detriment of vehicle response", needs
a number for the response. These are computed from a dense simulation (samples `ts` [s],
states `ys`, e.g. `jaxclunk.simulate(scenario, ts)` or the dense output of
`jaxclunk.measure`), all in SI units:

- `vehicle_speed` v = r_w θ̇_vehicle [m/s] (the vehicle DOF speed, no tyre slip) and
  `vehicle_acceleration` a(t) = dv/dt [m/s²], by central differences of the samples;
- `axle_torque`: the wheel torque T_axle(t) = Σ (k x + c ẋ) [N m] over the driveshafts,
  the elements between the driveline and the braked hubs (positive when driving);
- `time_to_fraction`: the delay t_f − t_s from an input's start t_s until a signal y has
  first made the fraction f (default 90 %) of its change Δ, the first t ≥ t_s with
  (y(t) − y₀)/Δ ≥ f (linear between samples), y₀ the mean of y over `baseline` before t_s;
- `centroid_lag`: the mean delay τ = ∫_{t_s}^{t_e} [1 − (y(t) − y₀)/Δ] dt [s] (trapezoids)
  of the normalised change: the first moment of the response, τ for a first-order lag
  1 − e^{−t/τ}, D/2 for a ramp of duration D. An integral, so the shuffle ringing (7 Hz)
  of the wheel torque averages out where a threshold crossing would jump between cycles;
- `response_metrics`: the three numbers of the hill crest (below).

Windows on the hill crest (docs/model.md §6). The tip-out (throttle 10 → 5 % over
4.0–4.2 s) and the brake tap (0 → 1500 N m over 4.0–4.1 s) start together, and the brake
is released at 4.48 s, ramped to 0 by 4.50 s and re-applied from 4.55 s, so each metric
has its own window and its own reference change:

- `tip_out_deceleration_delay` [s]: `time_to_fraction` of the vehicle acceleration from the
  tip-out start to the release start, Δ its mean over the last shuffle period
  (`SHUFFLE_PERIOD`, 1/7 s, about which it rings) before the release minus its mean over
  `BASELINE` before the tip-out. The tap dominates that change (≈ −3.3 m/s², the
  throttle's share ≈ −0.3 m/s²): it is the deceleration the driver feels after lifting
  off and tapping the brake, and it grows with the tip-out duration only through the
  throttle's share of its last 10 %.
- `tip_out_wheel_torque_lag` [s]: `centroid_lag` of the axle torque over the same window and
  final period. The brake on the hubs reaches the driveshafts only through the inertia
  upstream of them (≈ 4 % of J_eq), so most of the axle torque's change (≈ −215 N m) is the
  engine's: the tip-out response proper. (The tap's first effect is a short rise of the
  axle torque, the hubs braked against the driveline, so the lag of a fast tip-out can be
  negative: the torque is below its final value on average over the window.)
- `release_acceleration_delay` [s]: `time_to_fraction` of the vehicle acceleration from the
  release start to the re-apply start (release_time + release_duration + reapply_delay),
  Δ the rigid-body change of the release, ΔT_brake r_w / J_eq (ΔT_brake the brake torque
  at the release start minus that at its end, J_eq the rigid-body inertia referred to the
  wheel, `equivalent_inertia`): the window is too short (70 ms by default) for a measured
  final value to settle, and the re-apply would pull it back.

No wheel-torque lag is defined for the release: there the meshes separate, the axle
torque falls through zero and rattles (the clunk itself), and its value at the end of the
70 ms window is whatever the rattle leaves, not a final level.
"""

from __future__ import annotations

import jax
import numpy as np

from ..scenario.scenario import Scenario
from ..model.assembled import assemble
from ..solve.dynamics import kinematics

#: Default fraction of the change for `time_to_fraction` [-].
FRACTION = 0.9

#: Window [s] before an input's start over which the signal's initial value is averaged.
BASELINE = 0.05

#: Window [s] at the end of a response window over which its final value is averaged.
FINAL_WINDOW = 0.02

#: Final window [s] of the tip-out: one period of the shuffle mode (7.0 Hz, docs/model.md §3),
#: about which the acceleration and the wheel torque ring until the release.
SHUFFLE_PERIOD = 1 / 7.0

#: The keys of `response_metrics`, with their units and what they measure.
RESPONSE_METRICS = {
    "tip_out_deceleration_delay": ("s", "tip-out: time to 90 % of the deceleration change"),
    "tip_out_wheel_torque_lag": ("s", "tip-out: centroid lag of the axle torque"),
    "release_acceleration_delay": ("s", "brake release: time to 90 % of the rigid-body acceleration change"),
}


# --- signals ---------------------------------------------------------------------------
def _dense(scenario: Scenario, ts, ys) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) as float arrays, rows with a non-finite state dropped (the event solution
    pads its samples with NaN); at least 3 increasing samples."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"response: scenario must be a Scenario, got {type(scenario).__name__}")
    t = np.asarray(ts, dtype=float)
    y = np.asarray(ys, dtype=float)
    n_state = 2 * scenario.model.n_dofs + 2
    if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.size or y.shape[1] < n_state:
        raise ValueError(f"response: ts must be 1-D (n,) and ys (n, ≥{n_state}) states, got {t.shape} and {y.shape}")
    ok = np.isfinite(t) & np.all(np.isfinite(y), axis=1)
    t, y = t[ok], y[ok]
    if t.size < 3 or np.any(np.diff(t) <= 0):
        raise ValueError("response: ts needs at least 3 finite, strictly increasing samples")
    return t, y


def vehicle_speed(scenario: Scenario, ts, ys) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], v [m/s]): the vehicle's speed v = r_w θ̇_vehicle (rolling radius r_w, no
    tyre slip) at the dense samples (rows with a non-finite state dropped)."""
    t, y = _dense(scenario, ts, ys)
    m = scenario.model
    asm = assemble(m)
    w = m.dof_index(scenario.wheel_node)

    def speed(state):
        return kinematics(asm, state)[1][w]

    return t, float(scenario.rolling_radius) * np.asarray(jax.vmap(speed)(y))


def vehicle_acceleration(scenario: Scenario, ts, ys) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], a [m/s²]): the vehicle's fore-aft acceleration a = dv/dt (`vehicle_speed`),
    central differences of the dense samples (`numpy.gradient`, second order at unequal
    steps)."""
    t, v = vehicle_speed(scenario, ts, ys)
    return t, np.gradient(v, t)


def axle_elements(scenario: Scenario) -> tuple[str, ...]:
    """Names of the driveshafts: the elements with one braked node (`brake_nodes`) and the
    other neither braked nor the vehicle (`wheel_node`); on the preset the right and left
    driveshafts (ring gear to hubs)."""
    m = scenario.model
    brake = set(scenario.brake_nodes)
    names = tuple(e.name for e in m.elements
                  if len(brake & set(e.nodes)) == 1 and not set(e.nodes) & {scenario.wheel_node}
                  and not set(e.nodes) <= brake)
    if not names:
        raise ValueError("response: the model has no driveshaft (an element from the driveline to a braked node)")
    return names


def axle_torque(scenario: Scenario, ts, ys) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], T_axle [N m]): the sum over `axle_elements` of k x + c ẋ (twist x [rad]
    and its rate from the state), the torque the driveline delivers to the wheels,
    oriented so that driving is positive."""
    t, y = _dense(scenario, ts, ys)
    m = scenario.model
    idx = [m.element_index(n) for n in axle_elements(scenario)]
    k = np.asarray(m.stiffness_vector())[idx]
    c = np.asarray(m.damping_vector())[idx]

    asm = assemble(m)

    def twist(state):
        return kinematics(asm, state)[2:]

    x, xd = (np.asarray(a)[:, idx] for a in jax.vmap(twist)(y))
    # the deformation is node a minus node b: driving torque is positive when the braked
    # node is the second one, so a driveshaft drawn the other way round is turned over
    sign = np.array([1.0 if m.elements[i].nodes[1] in scenario.brake_nodes else -1.0 for i in idx])
    return t, (x * k + xd * c) @ sign


def equivalent_inertia(scenario: Scenario) -> float:
    """J_eq = ρᵀ J ρ / ρ_w² [kg m²]: the rigid-body inertia of the whole driveline referred to
    the wheel DOF (ρ the rigid-body mode, ρ_w its wheel entry); a torque ΔT at the wheels
    changes the rigid-body acceleration by ΔT r_w / J_eq."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"equivalent_inertia: scenario must be a Scenario, got {type(scenario).__name__}")
    m = scenario.model
    rho = np.asarray(assemble(m).rigid_mode)
    w = m.dof_index(scenario.wheel_node)
    return float(rho @ (np.asarray(m.inertia_vector()) * rho)) / float(rho[w]) ** 2


# --- delays ----------------------------------------------------------------------------
def _check_signal(what: str, t, y, start: float, end: float | None, baseline: float):
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape or t.size < 3:
        raise ValueError(f"{what}: t and y must be 1-D of one length ≥ 3, got {t.shape} and {y.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y)) and np.all(np.diff(t) > 0)):
        raise ValueError(f"{what}: t must be finite and strictly increasing, y finite")
    for name, v in (("start", start), ("baseline", baseline)):
        if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v)):
            raise ValueError(f"{what}: {name} must be a finite number, got {v!r}")
    if baseline < 0:
        raise ValueError(f"{what}: baseline must be ≥ 0 [s], got {baseline}")
    end = float(t[-1]) if end is None else end
    if not (isinstance(end, (int, float, np.floating)) and np.isfinite(end) and end > start):
        raise ValueError(f"{what}: end must be a finite time after start = {start}, got {end!r}")
    if start - baseline < t[0] - 1e-12 or start >= t[-1] or end > t[-1] + 1e-12:
        raise ValueError(f"{what}: [start − baseline, end] = [{start - baseline}, {end}] s must lie within the "
                         f"samples [{t[0]}, {t[-1]}] s")
    return t, y, float(end)


def _mean_over(t, y, lo: float, hi: float) -> float:
    """Mean of y over [lo, hi] (the sample at lo when the window has no width)."""
    if hi <= lo:
        return float(np.interp(lo, t, y))
    grid = np.concatenate([[lo], t[(t > lo) & (t < hi)], [hi]])
    vals = np.interp(grid, t, y)
    return float(np.trapezoid(vals, grid) / (hi - lo))


def _change(what, t, y, start, end, baseline, change, final_window):
    y0 = _mean_over(t, y, start - baseline, start)
    if change is None:
        if not (isinstance(final_window, (int, float, np.floating)) and 0 < final_window <= end - start):
            raise ValueError(f"{what}: final_window must be in (0, end − start = {end - start}] s, "
                             f"got {final_window!r}")
        change = _mean_over(t, y, end - final_window, end) - y0
    elif not (isinstance(change, (int, float, np.floating)) and np.isfinite(change)):
        raise ValueError(f"{what}: change must be a finite number or None, got {change!r}")
    if change == 0:
        raise ValueError(f"{what}: the signal's change over the window is 0, so no fraction of it is defined")
    return y0, float(change)


def time_to_fraction(t, y, start: float, *, end: float | None = None, change: float | None = None,
                     fraction: float = FRACTION, baseline: float = BASELINE,
                     final_window: float = FINAL_WINDOW) -> float | None:
    """Delay [s] from `start` until y has first made `fraction` of its change.

    y₀ is the mean of y over [start − `baseline`, start] (its value at `start` for
    baseline 0); the change Δ is `change` (in y's unit) if given, else the mean of y over
    the last `final_window` [s] before `end` (default: the last sample) minus y₀. The
    delay is t_f − start for the first t_f in [start, end] with (y(t_f) − y₀)/Δ ≥ `fraction`,
    linear between samples; None if y does not get there by `end`. For y = 1 − e^{−(t−t_s)/τ}
    and fraction f it is −τ ln(1 − f) (τ ln 10 at 90 %); for a ramp of duration D, f D.
    """
    t, y, end = _check_signal("time_to_fraction", t, y, start, end, baseline)
    if not (isinstance(fraction, (int, float, np.floating)) and 0 < fraction <= 1):
        raise ValueError(f"time_to_fraction: fraction must be in (0, 1], got {fraction!r}")
    y0, dy = _change("time_to_fraction", t, y, start, end, baseline, change, final_window)
    grid = np.concatenate([[start], t[(t > start) & (t < end)], [end]])
    u = (np.interp(grid, t, y) - y0) / dy - fraction
    hit = np.flatnonzero(u >= 0)
    if hit.size == 0:
        return None
    i = int(hit[0])
    if i == 0:
        return 0.0
    # linear crossing between grid[i−1] (below) and grid[i] (at or above)
    ta, tb, ua, ub = grid[i - 1], grid[i], u[i - 1], u[i]
    return float(ta + (tb - ta) * (-ua) / (ub - ua) - start)


def centroid_lag(t, y, start: float, *, end: float | None = None, change: float | None = None,
                 baseline: float = BASELINE, final_window: float = FINAL_WINDOW) -> float:
    """Mean delay τ = ∫_{start}^{end} [1 − (y(t) − y₀)/Δ] dt [s] of y's change (y₀ and Δ as in
    `time_to_fraction`): the area between the normalised response and a step at `start`,
    the first moment of the response. τ for a first-order lag with time constant τ
    (once the window is long against τ), D/2 for a ramp of duration D; an integral, so
    an oscillation about the final value averages out."""
    t, y, end = _check_signal("centroid_lag", t, y, start, end, baseline)
    y0, dy = _change("centroid_lag", t, y, start, end, baseline, change, final_window)
    grid = np.concatenate([[start], t[(t > start) & (t < end)], [end]])
    remaining = 1.0 - (np.interp(grid, t, y) - y0) / dy
    return float(np.trapezoid(remaining, grid))


# --- the hill crest ----------------------------------------------------------------------
def response_windows(scenario: Scenario) -> dict:
    """{"tip_out": (start, end), "release": (start, end)} [s] of `response_metrics`: the
    tip-out from its start to the brake release start; the release from its start to the
    re-apply start (release_time + release_duration + reapply_delay). Needs the crest's
    `ThrottleProfile` and `BrakeProfile` (any release shape)."""
    th, b = scenario.throttle, scenario.brake
    for part, fields in ((th, ("tip_out_time", "tip_out_duration")),
                         (b, ("release_time", "release_duration", "reapply_delay"))):
        for f in fields:
            if not hasattr(part, f):
                raise ValueError(f"response: the scenario's {type(part).__name__} has no {f}; the response "
                                 "windows need the hill crest's ThrottleProfile and BrakeProfile")
            if np.ndim(getattr(part, f)) != 0:
                raise ValueError(f"response: {f} must be a scalar (one scenario, not a batch)")
    t_tip = float(th.tip_out_time)
    t_rel = float(b.release_time)
    if t_rel <= t_tip:
        raise ValueError(f"response: the brake release ({t_rel} s) must come after the tip-out start ({t_tip} s)")
    return {"tip_out": (t_tip, t_rel),
            "release": (t_rel, t_rel + float(b.release_duration) + float(b.reapply_delay))}


def response_metrics(scenario: Scenario, ts, ys, *, fraction: float = FRACTION) -> dict:
    """The hill crest's response metrics {name: value [s] or None} (`RESPONSE_METRICS`; the
    module docstring gives the windows and why), from the dense samples `ts` [s], `ys` of
    one solve of `scenario`; the samples must cover `BASELINE` before the tip-out to the
    re-apply start. None where a signal does not reach its fraction in its window."""
    win = response_windows(scenario)
    t, a = vehicle_acceleration(scenario, ts, ys)
    _, torque = axle_torque(scenario, ts, ys)
    (t_tip, t_rel), (_, t_on) = win["tip_out"], win["release"]
    if t[0] > t_tip - BASELINE + 1e-12 or t[-1] < t_on - 1e-12:
        raise ValueError(f"response: the samples [{t[0]}, {t[-1]}] s must cover [{t_tip - BASELINE}, {t_on}] s")
    b = scenario.brake
    drop = float(b(t_rel)) - float(b(t_rel + float(b.release_duration)))
    rigid = drop * float(scenario.rolling_radius) / equivalent_inertia(scenario)
    final = min(SHUFFLE_PERIOD, t_rel - t_tip)
    return {
        "tip_out_deceleration_delay": time_to_fraction(t, a, t_tip, end=t_rel, fraction=fraction,
                                                       final_window=final),
        "tip_out_wheel_torque_lag": centroid_lag(t, torque, t_tip, end=t_rel, final_window=final),
        "release_acceleration_delay": time_to_fraction(t, a, t_rel, end=t_on, change=rigid, fraction=fraction),
    }
