"""Excitations of the hill-crest manoeuvre (the model, §5–6: docs/model.md#s5-turbine-drag,
docs/model.md#s6-hill-crest), each a small pure function of time and state whose numeric
fields are differentiable pytree leaves.
"""

from __future__ import annotations

from importlib import resources

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._jax.validation import check_finite, check_nonnegative, check_positive, check_sorted, is_concrete

GRAVITY = 9.81  # m/s²


RAD_S_TO_RPM = 60.0 / (2.0 * np.pi)


def knot_interval(knots, x):
    """Index i of the knot interval [k_i, k_{i+1}) holding x, clipped to 0 … n − 2, for a
    short non-decreasing `knots` table: the count of knots ≤ x, as one vectorised compare
    (`jnp.searchsorted(method="compare_all")`). jnp's default bisection is a while loop
    of its own, a few kernels per level: inside a solver loop on the CPU that makes a
    sizeable part of the cost of a field evaluation."""
    i = jnp.searchsorted(knots, x, side="right", method="compare_all") - 1
    return jnp.clip(i, 0, jnp.shape(knots)[0] - 2)


def interp(x, xp, fp):
    """Piecewise-linear y(x) through the knots (xp_i, fp_i), held at fp_0 before xp_0 and
    at fp_{n−1} after the last knot, as `jnp.interp` (a zero-width interval gives its left
    value, without a 0/0), with the interval found by `knot_interval`."""
    i = knot_interval(xp, x)
    x0, x1, f0, f1 = xp[i], xp[i + 1], fp[i], fp[i + 1]
    dx = x1 - x0
    flat = dx <= 0.0
    slope = jnp.where(flat, 0.0, (f1 - f0) / jnp.where(flat, 1.0, dx))
    f = jnp.where(x >= x1, f1, f0 + slope * (x - x0))
    return jnp.where(x < xp[0], fp[0], f)


class PiecewiseLinear(eqx.Module):
    """y(t) linear between knots (t_i, y_i), held constant before the first and after the
    last knot. `times` [s] non-decreasing and ≥ 0, `values` in the signal's unit."""

    times: ArrayLike
    values: ArrayLike

    def __init__(self, times, values, *, name: str = "profile"):
        check_sorted(f"{name}: knot times", times)
        check_finite(f"{name}: knot values", values)
        t = jnp.asarray(times, dtype=float)
        v = jnp.asarray(values, dtype=float)
        if t.shape != v.shape:
            raise ValueError(f"{name}: knot times {t.shape} and values {v.shape} must have one shape")
        self.times = t
        self.values = v

    def knots(self):
        return self.times, self.values

    def __call__(self, t):
        return interp(t, self.times, self.values)


class ThrottleProfile(eqx.Module):
    """Throttle [%]: `initial` until `tip_out_time` [s], linear to `final` over
    `tip_out_duration` [s], then held (§6: 10 % → 5 % over 4.0–4.2 s)."""

    initial: ArrayLike = 10.0
    final: ArrayLike = 5.0
    tip_out_time: ArrayLike = 4.0
    tip_out_duration: ArrayLike = 0.2

    def __check_init__(self):
        check_nonnegative("throttle: initial", self.initial)
        check_nonnegative("throttle: final", self.final)
        check_nonnegative("throttle: tip_out_time", self.tip_out_time)
        check_positive("throttle: tip_out_duration", self.tip_out_duration)

    def knots(self):
        t0 = jnp.asarray(self.tip_out_time, dtype=float)
        times = jnp.stack([jnp.zeros_like(t0), t0, t0 + self.tip_out_duration])
        values = jnp.stack([self.initial, self.initial, self.final]).astype(float)
        return times, values

    def __call__(self, t):
        times, values = self.knots()
        return interp(t, times, values)


class BrakeProfile(eqx.Module):
    """Total brake torque [N m]: a tap, a sharp release, then brake-and-hold (§6).

    Knots (t, T): (0, 0), (tap_time, 0), (tap_time + tap_rise, tap_level),
    (release_time, tap_level), (release_time + release_duration, 0),
    (… + reapply_delay, 0), (… + reapply_rise, hold_level), then held. Defaults give
    the knots of §6: (0,0) (4.0,0) (4.1,1500) (4.48,1500) (4.5,0) (4.55,0) (4.65,800).
    Each timing is a scalar, so moving one moves the later knots consistently.

    `release_levels` (default none) shapes the release: n levels λ₁ … λₙ [-], fractions of
    the tap level in [0, 1], at n interior knots equally spaced in time over the release,
    (release_time + i release_duration / (n + 1), λᵢ tap_level): an anti-clunk release
    curve through a few knots, each level a differentiable leaf (scenario parameters
    `brake_release_level_1` … `_n`). λᵢ = 1 − i/(n + 1) is the linear ramp; none gives
    the knots above unchanged.
    """

    tap_time: ArrayLike = 4.0
    tap_rise: ArrayLike = 0.1
    tap_level: ArrayLike = 1500.0
    release_time: ArrayLike = 4.48
    release_duration: ArrayLike = 0.02
    reapply_delay: ArrayLike = 0.05
    reapply_rise: ArrayLike = 0.1
    hold_level: ArrayLike = 800.0
    release_levels: tuple = ()

    def __check_init__(self):
        for name in ("tap_time", "tap_level", "hold_level", "reapply_delay"):
            check_nonnegative(f"brake: {name}", getattr(self, name))
        if not isinstance(self.release_levels, tuple):
            raise ValueError(f"brake: release_levels must be a tuple of levels in [0, 1], got {self.release_levels!r}")
        for i, level in enumerate(self.release_levels, start=1):
            check_nonnegative(f"brake: release level {i} (brake_release_level_{i})", level)
            if is_concrete(level) and np.any(np.asarray(level, dtype=float) > 1):
                raise ValueError(f"brake: release level {i} (brake_release_level_{i}) is a fraction of the tap "
                                 f"level and must be at most 1, got {np.asarray(level).tolist()}")
        for name in ("tap_rise", "release_duration", "reapply_rise", "release_time"):
            check_positive(f"brake: {name}", getattr(self, name))
        times = self.knots()[0]
        # with the durations positive, the only knot order that can break is the release
        # before the end of the tap: say so by name rather than by knot list
        if is_concrete(times) and np.any(np.asarray(times)[3] < np.asarray(times)[2]):
            raise ValueError(
                f"brake: knot times out of order: release_time = {np.asarray(self.release_time).tolist()} s "
                f"is before the end of the tap, tap_time + tap_rise = {np.asarray(times)[2].tolist()} s"
            )
        check_sorted("brake: knot times", times, axis=0)

    def knots(self):
        # every leaf may carry a batch axis (a sweep of any of them): broadcast to one shape
        zero = jnp.zeros(jnp.broadcast_shapes(*(jnp.shape(getattr(self, f)) for f in (
            "tap_time", "tap_rise", "tap_level", "release_time", "release_duration", "reapply_delay",
            "reapply_rise", "hold_level")), *(jnp.shape(v) for v in self.release_levels)))
        t_tap = jnp.asarray(self.tap_time, dtype=float) + zero
        t_rel = jnp.asarray(self.release_time, dtype=float) + zero
        t_off = t_rel + self.release_duration
        t_on = t_off + self.reapply_delay
        lvl = jnp.asarray(self.tap_level, dtype=float) + zero
        hold = jnp.asarray(self.hold_level, dtype=float) + zero
        n = len(self.release_levels)
        shape_t = [t_rel + (i / (n + 1)) * self.release_duration for i in range(1, n + 1)]
        shape_v = [lvl * jnp.asarray(v, dtype=float) for v in self.release_levels]
        times = jnp.stack([zero, t_tap, t_tap + self.tap_rise, t_rel, *shape_t, t_off, t_on, t_on + self.reapply_rise])
        values = jnp.stack([zero, zero, lvl, lvl, *shape_v, zero, zero, hold])
        return times, values

    def __call__(self, t):
        times, values = self.knots()
        return interp(t, times, values)


class EngineMap(eqx.Module):
    """Mean engine torque [N m] by bilinear interpolation in throttle [%] and engine speed
    [rpm], clamped at the table edges. `torque` has shape (n_throttle, n_speed)."""

    throttle: ArrayLike
    speed_rpm: ArrayLike
    torque: ArrayLike

    def __init__(self, throttle, speed_rpm, torque):
        throttle = np.asarray(throttle, dtype=float)
        speed_rpm = np.asarray(speed_rpm, dtype=float)
        torque = np.asarray(torque, dtype=float)
        if throttle.ndim != 1 or speed_rpm.ndim != 1 or throttle.size < 2 or speed_rpm.size < 2:
            raise ValueError("engine map: throttle and speed axes must be 1-D with at least 2 points")
        if torque.shape != (throttle.size, speed_rpm.size):
            raise ValueError(
                f"engine map: torque table must have shape (n_throttle, n_speed) = "
                f"({throttle.size}, {speed_rpm.size}), got {torque.shape}"
            )
        for name, axis in (("throttle", throttle), ("speed", speed_rpm)):
            if not np.all(np.isfinite(axis)) or np.any(np.diff(axis) <= 0):
                raise ValueError(f"engine map: {name} axis must be finite and strictly increasing")
        check_finite("engine map: torque", torque)
        self.throttle = jnp.asarray(throttle)
        self.speed_rpm = jnp.asarray(speed_rpm)
        self.torque = jnp.asarray(torque)

    @classmethod
    def from_csv(cls, path=None) -> "EngineMap":
        """Read a map: header 'throttle,<rpm>,…', then one row per throttle [%]. Lines
        starting with '#' are comments. Default: the map of §6 shipped with jaxclunk."""
        if path is None:
            text = resources.files("jaxclunk").joinpath("data/engine-map.csv").read_text()
        else:
            with open(path) as fh:
                text = fh.read()
        rows = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
        header = rows[0].split(",")
        speed = [float(v) for v in header[1:]]
        cells = [r.split(",") for r in rows[1:]]
        # check before np.array: a ragged list raises numpy's own, unhelpful ValueError
        if not cells or any(len(c) != len(speed) + 1 for c in cells):
            raise ValueError(f"engine map {path or 'default'}: every row needs {len(speed) + 1} values")
        data = np.array([[float(v) for v in c] for c in cells])
        return cls(data[:, 0], speed, data[:, 1:])

    def __call__(self, throttle, speed_rad_s):
        thr = jnp.clip(throttle, self.throttle[0], self.throttle[-1])
        rpm = jnp.clip(speed_rad_s * RAD_S_TO_RPM, self.speed_rpm[0], self.speed_rpm[-1])
        i = knot_interval(self.throttle, thr)
        j = knot_interval(self.speed_rpm, rpm)
        u = (thr - self.throttle[i]) / (self.throttle[i + 1] - self.throttle[i])
        v = (rpm - self.speed_rpm[j]) / (self.speed_rpm[j + 1] - self.speed_rpm[j])
        T = self.torque
        return (
            (1 - u) * (1 - v) * T[i, j]
            + u * (1 - v) * T[i + 1, j]
            + (1 - u) * v * T[i, j + 1]
            + u * v * T[i + 1, j + 1]
        )


class FiringHarmonics(eqx.Module):
    """Firing torque (a max(T_mean, 0) + b) sin(order θ) [N m]; six-cylinder four-stroke:
    order 3, a = 0.25, b = 5 N m (§6)."""

    fraction: ArrayLike = 0.25
    offset: ArrayLike = 5.0
    order: ArrayLike = 3.0

    def __check_init__(self):
        check_nonnegative("harmonics: fraction", self.fraction)
        check_nonnegative("harmonics: offset", self.offset)
        check_positive("harmonics: order", self.order)

    def __call__(self, mean_torque, angle):
        return (self.fraction * jnp.maximum(mean_torque, 0.0) + self.offset) * jnp.sin(self.order * angle)


class Hill(eqx.Module):
    """Parabolic hill y(x) = h (1 − (2x/w)²) for |x| ≤ w/2 (edges included: §6 starts the car on the edge, at 11.31°), flat outside; `height` h [m],
    `width` w [m]. Road angle φ = atan(dy/dx)."""

    height: ArrayLike = 5.0
    width: ArrayLike = 100.0

    def __check_init__(self):
        check_nonnegative("hill: height", self.height)
        check_positive("hill: width", self.width)

    def elevation(self, x):
        inside = jnp.abs(x) <= 0.5 * self.width
        return jnp.where(inside, self.height * (1 - (2 * x / self.width) ** 2), 0.0)

    def slope(self, x):
        inside = jnp.abs(x) <= 0.5 * self.width
        return jnp.where(inside, -8.0 * self.height * x / self.width**2, 0.0)

    def angle(self, x):
        """Road angle φ = atan(dy/dx) [rad]."""
        return jnp.arctan(self.slope(x))

    def sin_cos(self, x):
        """(sin φ, cos φ) of the road angle, (y', 1)/√(1 + y'²) with y' = dy/dx: the
        dynamics use these instead of `angle`. (XLA's CPU `atan` rounds differently in its
        vectorised and its scalar code, so through it the last bit of the road torque
        would depend on a lane's position in a batch; see `jaxclunk.solve.lanewise`.)"""
        slope = self.slope(x)
        inv_hyp = 1.0 / jnp.sqrt(1.0 + slope * slope)
        return slope * inv_hyp, inv_hyp


class TurbineDrag(eqx.Module):
    """Turbine dynamic drag T = −D (θ̇₁ − ω̄₁) [N m], ω̄₁ a first-order low-pass of θ̇₁:
    dω̄₁/dt = (θ̇₁ − ω̄₁)/τ. `drag` D [N m s/rad], `time_constant` τ [s] (§5)."""

    drag: ArrayLike = 2.0
    time_constant: ArrayLike = 0.5

    def __check_init__(self):
        check_nonnegative("turbine_drag: drag", self.drag)
        check_positive("turbine_drag: time_constant", self.time_constant)

    def torque(self, speed, mean_speed):
        return -self.drag * (speed - mean_speed)

    def mean_speed_rate(self, speed, mean_speed):
        return (speed - mean_speed) / self.time_constant
