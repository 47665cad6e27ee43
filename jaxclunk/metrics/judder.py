"""Simulated judder: the growth rate of a driveline oscillation from a simulated signal, and
the friction slope at which it turns from decay to growth, against the linear prediction
(`jaxclunk.model.judder`).

Growth rate. An oscillation A e^{σ t} cos(ω t + φ) in a signal (a slip speed, a shaft's
twist rate) is isolated by a zero-phase band-pass around the mode's frequency (a
Butterworth filter run forwards and backwards, `scipy.signal.sosfiltfilt`); its envelope
|H{x}| (the analytic signal, `scipy.signal.hilbert`) is A e^{σ t}, so σ is the slope of a
least-squares straight line through log |H{x}| over a window that leaves out the filter's
end transients (`growth_rate`).

Simulated onset. On the judder rig (`jaxclunk.scenario.judder_rig`) every friction slope
shares one operating point, so a batch of slopes is one `jax.vmap` of one solve started
from the rig's equilibrium plus a small kick (`simulate_slopes`); σ(slope) from each lane,
and the onset is the slope at which σ crosses 0, interpolated linearly between the two
lanes either side (`simulated_judder_onset`), to be set beside `judder_threshold` for the
same operating point and damping (`rig_prediction`). `judder_map` does this for several
tyre dampings in one batch (studies/_shift_judder.py draws it).

Agreement (studies/_shift_judder.py, 9 slopes 0.7–1.3 × the prediction, 2 s, tyre damping
× 0.5 … 2): the simulated onset lies 0.14–0.52 % beyond the predicted slope (nominal:
−2.1923e-4 against −2.1866e-4 s/rad, 0.26 %), every lane's σ within a few 0.01 1/s of the
linearisation's max Re λ, independent of the kick's size (0.01–0.2 rad/s) and of the solver
tolerance (rtol 1e-6 or 1e-8: σ at the predicted slope −0.0121 and −0.0120 1/s). That small
extra damping in the simulation is the smoothed law's "locked" forward clutch, a damper of
≈ μ_s C_f/w rather than a lock: at w = 0.01 rad/s instead of 0.05, σ at the predicted slope
is −0.004 1/s.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..scenario.judder_rig import (
    LOCKED, RIG_FRICTION, SLIPPING, RigOperatingPoint, friction_with_slope, judder_rig, rig_extra_damping,
    with_direct_friction,
)
from ..scenario.scenario import Scenario
from ..solve.options import SolverOptions
from .simulation import simulate
from .surrogates import Surrogates

#: The rig's solves accumulate only the cheapest surrogates: the measurement is the slip.
RIG_SURROGATES = Surrogates(first_reengagement=False)


# --- the growth rate of a band ---------------------------------------------------------------

def growth_rate(ts, signal, band, *, order: int = 4, trim: float | None = None) -> float:
    """σ [1/s] of the oscillation of `signal` (sampled at uniform times `ts` [s]) in the
    frequency `band` (f_lo, f_hi) [Hz]: slope of the least-squares line through the log
    envelope of the band-passed signal (module docstring). `trim` [s] is left out at both
    ends (the filter's transients; default 3 periods of the band's lower edge)."""
    import scipy.signal

    ts = np.asarray(ts, dtype=float)
    x = np.asarray(signal, dtype=float)
    if ts.ndim != 1 or x.shape != ts.shape or ts.size < 16:
        raise ValueError(f"growth_rate: ts and signal must be 1-D of one length ≥ 16, got {ts.shape}, {x.shape}")
    dt = np.diff(ts)
    if not np.allclose(dt, dt[0], rtol=1e-6):
        raise ValueError("growth_rate: ts must be uniformly spaced")
    lo, hi = (float(f) for f in band)
    fs = 1.0 / dt[0]
    if not 0.0 < lo < hi < 0.5 * fs:
        raise ValueError(f"growth_rate: band must be 0 < f_lo < f_hi < the Nyquist frequency {0.5 * fs:g} Hz, "
                         f"got {band!r}")
    if not np.all(np.isfinite(x)):
        return float("nan")
    sos = scipy.signal.butter(order, (lo, hi), btype="bandpass", fs=fs, output="sos")
    y = scipy.signal.sosfiltfilt(sos, x - np.mean(x))
    envelope = np.abs(scipy.signal.hilbert(y))
    trim = 3.0 / lo if trim is None else float(trim)
    keep = (ts >= ts[0] + trim) & (ts <= ts[-1] - trim)
    if keep.sum() < 8:
        raise ValueError(f"growth_rate: the record ({ts[-1] - ts[0]:g} s) is too short for trim {trim:g} s at each end")
    slope, _ = np.polyfit(ts[keep], np.log(envelope[keep]), 1)
    return float(slope)


# --- solves of the rig ---------------------------------------------------------------------

def contact_margins(scenario, ys):
    """min over the saved states `ys` of |x| − δ/2 [m] for every lash element
    (`model.lash_elements` order): > 0 where the mesh stayed on a flank throughout, the
    linearisation's assumption (a mesh in its lash carries no force and stiffens nothing)."""
    from ..model.assembled import assemble
    from ..solve.dynamics import kinematics

    asm = assemble(scenario.model)

    def margin(y):
        return jnp.abs(asm.at_lash(kinematics(asm, y)[2])) - 0.5 * asm.lash

    return jnp.min(jax.vmap(margin)(ys), axis=0)


def slip_history(scenario, ys, element: str = SLIPPING):
    """The slip speed bᵀθ̇ [rad/s] of friction element `element` at every saved state `ys`."""
    from ..model.assembled import assemble
    from ..solve.dynamics import friction_slips
    from ..solve.state import unflatten

    m = scenario.model
    asm = assemble(m)
    j = [m.elements[i].name for i in m.friction_elements].index(element)
    return jax.vmap(lambda y: friction_slips(asm, unflatten(m.n_dofs, y).qd)[j])(ys)


TYRES = ("right_tyre", "left_tyre")


def with_tyre_damping(scenario, scale):
    """`scenario` with the damping of both tyres (`TYRES`) multiplied by `scale` (traced or
    batched too): the main absolute-side damper of the rig's judder mode, the output
    driveline's 19.6 Hz mode (tests/test_judder.py)."""
    m = scenario.model
    idx = [m.element_index(n) for n in TYRES]
    return eqx.tree_at(lambda sc: tuple(sc.model.elements[i].damping for i in idx), scenario,
                       tuple(m.elements[i].damping * scale for i in idx))


def rig_prediction(scenario, op: RigOperatingPoint, *, tyre_damping_scale: float = 1.0, **kwargs):
    """`judder_threshold` of the rig at exactly its operating point: the direct clutch slipping
    at `op.slip_speed` under `op.pressure`, the forward clutch locked, the absolute dampers of
    `rig_extra_damping`, the tyres' damping scaled by `tyre_damping_scale`."""
    from ..model.judder import judder_threshold

    model = with_tyre_damping(scenario, tyre_damping_scale).model
    return judder_threshold(model, SLIPPING, locked=LOCKED, pressure=op.pressure, slip_speed=op.slip_speed,
                            extra_damping=rig_extra_damping(op), **kwargs)


def predicted_growth_rate(scenario, op: RigOperatingPoint, slope, *, friction=RIG_FRICTION,
                          tyre_damping_scale: float = 1.0) -> float:
    """max Re λ [1/s] of the oscillatory modes of the linearised rig at friction slope `slope`
    (μ(v₀) held), the tyres' damping scaled by `tyre_damping_scale`: the linear σ."""
    from ..model.judder import slip_linearisation

    sc = with_direct_friction(with_tyre_damping(scenario, tyre_damping_scale),
                              friction_with_slope(friction, slope, op.slip_speed))
    lin = slip_linearisation(sc.model, SLIPPING, locked=LOCKED, pressure=op.pressure, slip_speed=op.slip_speed,
                             extra_damping=rig_extra_damping(op))
    return float(np.max(lin.modes.oscillatory.real))


@dataclasses.dataclass(frozen=True)
class SlopeSweep:
    """Result of `simulate_slopes`: per lane the friction `slopes` [s/rad] and
    `tyre_damping_scales` [-]; the saved times `ts` [s]; the direct clutch's `slip` speed
    [rad/s] per lane (n_lanes, n_times); the diffrax `results` codes; the residual
    accelerations `residual` [rad/s²] of the free motions in the initial state; per lane
    and lash element the `contact_margin` [m] (`contact_margins`); the wall-clock
    `seconds` of the batch (compilation included)."""

    slopes: np.ndarray
    tyre_damping_scales: np.ndarray
    ts: np.ndarray
    slip: np.ndarray
    results: np.ndarray
    residual: np.ndarray
    contact_margin: np.ndarray
    seconds: float

    def growth_rates(self, band, **kwargs) -> np.ndarray:
        """σ [1/s] of every lane's slip in `band` (`growth_rate`); NaN for a failed solve."""
        return np.array([growth_rate(self.ts, x, band, **kwargs) if r == 0 else np.nan
                         for x, r in zip(self.slip, self.results)])


def simulate_slopes(scenario, op: RigOperatingPoint, slopes, *, tyre_damping_scales=None, friction=RIG_FRICTION,
                    hub_kick: float = 0.05, sample_rate: float = 1000.0,
                    options: SolverOptions | None = None) -> SlopeSweep:
    """The rig `scenario` (`judder_rig`, operating point `op`) at every friction slope of
    `slopes` [s/rad] (μ(v₀) held, `friction_with_slope`), each lane with its tyres' damping
    scaled by `tyre_damping_scales` (default 1; same length as `slopes`), started from the
    rig's equilibrium with `hub_kick` [rad/s] on the wheel hubs, as one `jax.vmap` batch; the
    slip speed saved at `sample_rate` [Hz] over [t0, t1]. Neither the slope (μ(v₀) held)
    nor a damper changes the equilibrium, so every lane starts from the same state."""
    import time

    options = SolverOptions() if options is None else options
    slopes = np.asarray(slopes, dtype=float).ravel()
    scales = np.ones_like(slopes) if tyre_damping_scales is None else np.asarray(tyre_damping_scales, float).ravel()
    if scales.shape != slopes.shape:
        raise ValueError(f"simulate_slopes: {scales.size} tyre damping scales for {slopes.size} slopes")
    start = time.perf_counter()
    scenario = with_hub_kick(scenario, hub_kick)
    _, residual = rig_initial_state(scenario)
    t0, t1 = float(scenario.t0), float(scenario.t1)
    ts = jnp.asarray(np.arange(int(round((t1 - t0) * sample_rate)) + 1) / sample_rate + t0)

    def lane(s, c):
        sc = with_direct_friction(with_tyre_damping(scenario, c), friction_with_slope(friction, s, op.slip_speed))
        sim = simulate(sc, ts, options=options, surrogates=RIG_SURROGATES)
        return slip_history(sc, sim.ys), contact_margins(sc, sim.ys), sim.result

    slip, margins, results = jax.vmap(lane)(jnp.asarray(slopes), jnp.asarray(scales))
    slip, results = np.asarray(slip), np.asarray(results)
    return SlopeSweep(slopes=slopes, tyre_damping_scales=scales, ts=np.asarray(ts), slip=slip, results=results,
                      residual=np.asarray(residual), contact_margin=np.asarray(margins),
                      seconds=time.perf_counter() - start)


def zero_crossing(slopes, sigma) -> float:
    """The slope at which σ(slope) crosses 0, by linear interpolation between the two
    neighbouring slopes of opposite sign: going down from the highest slope, the first one
    with σ > 0 below one with σ < 0 (as `judder_threshold` searches); NaN if none."""
    order = np.argsort(np.asarray(slopes, dtype=float))
    s, g = np.asarray(slopes, dtype=float)[order], np.asarray(sigma, dtype=float)[order]
    for i in range(len(s) - 1, 0, -1):
        if np.isfinite(g[i]) and np.isfinite(g[i - 1]) and g[i] < 0.0 <= g[i - 1]:
            return float(s[i] - g[i] * (s[i - 1] - s[i]) / (g[i - 1] - g[i]))
    return float("nan")


def judder_band(frequency_hz: float, width: float = 0.25):
    """The band (f (1 − width), f (1 + width)) [Hz] around a mode's frequency f."""
    return (frequency_hz * (1.0 - width), frequency_hz * (1.0 + width))


@dataclasses.dataclass(frozen=True)
class JudderOnset:
    """Result of `simulated_judder_onset`: the `predicted` threshold slope [s/rad]
    (`judder_threshold` at the rig's operating point) and its `frequency_hz`, the
    `simulated` onset slope [s/rad], their `relative_error` |sim − pred|/|pred|, the
    `band` [Hz] measured, the lanes' `sigma` [1/s] (simulated) and `linear_sigma` (the
    linearisation's max Re λ at the same slopes), the `sweep` and the `threshold`."""

    predicted: float
    simulated: float
    relative_error: float
    frequency_hz: float
    band: tuple
    sigma: np.ndarray
    linear_sigma: np.ndarray
    sweep: SlopeSweep
    threshold: object


def simulated_judder_onset(scenario=None, op: RigOperatingPoint | None = None, *, factors=None,
                           tyre_damping_scale: float = 1.0, **kwargs) -> JudderOnset:
    """The friction slope of judder onset simulated on the rig (default `judder_rig()`), beside
    the linear prediction for the same operating point: the slopes `factors` × predicted
    threshold (default 10 from 0.7 to 1.3) in one batch (`simulate_slopes`, `kwargs`), σ of
    each lane's slip in the band ±25 % around the predicted frequency (`growth_rate`), the
    onset where σ crosses 0 (`zero_crossing`)."""
    if scenario is None:
        scenario, op = judder_rig()
    factors = np.linspace(0.7, 1.3, 10) if factors is None else np.asarray(factors, dtype=float)
    threshold = rig_prediction(scenario, op, tyre_damping_scale=tyre_damping_scale)
    slopes = threshold.slope * factors
    sweep = simulate_slopes(scenario, op, slopes, tyre_damping_scales=np.full(slopes.shape, tyre_damping_scale),
                            **kwargs)
    band = judder_band(threshold.frequency_hz)
    sigma = sweep.growth_rates(band)
    linear = np.array([predicted_growth_rate(scenario, op, s, tyre_damping_scale=tyre_damping_scale) for s in slopes])
    simulated = zero_crossing(slopes, sigma)
    return JudderOnset(predicted=threshold.slope, simulated=simulated,
                       relative_error=abs(simulated - threshold.slope) / abs(threshold.slope),
                       frequency_hz=threshold.frequency_hz, band=band, sigma=sigma, linear_sigma=linear, sweep=sweep,
                       threshold=threshold)


@dataclasses.dataclass(frozen=True)
class JudderMap:
    """Result of `judder_map`: `tyre_damping_scales` (n_d,), the `slopes` [s/rad] (n_d, n_s)
    of each row (factors × that row's predicted threshold), the simulated `sigma` [1/s] and
    the linear `linear_sigma` over them, per row the `predicted` threshold slope, the
    `simulated` onset and the `frequency_hz`; the `sweep` (one batch of n_d n_s lanes)."""

    tyre_damping_scales: np.ndarray
    slopes: np.ndarray
    sigma: np.ndarray
    linear_sigma: np.ndarray
    predicted: np.ndarray
    simulated: np.ndarray
    frequency_hz: np.ndarray
    sweep: SlopeSweep

    @property
    def relative_error(self) -> np.ndarray:
        return np.abs(self.simulated - self.predicted) / np.abs(self.predicted)

    def write_csv(self, path) -> None:
        """`judder_threshold.csv`: one row per damping value, columns tyre_damping_scale,
        predicted_slope, simulated_slope [s/rad], relative_error, frequency_hz."""
        with open(path, "w") as fh:
            fh.write("tyre_damping_scale,predicted_slope,simulated_slope,relative_error,frequency_hz\n")
            for row in zip(self.tyre_damping_scales, self.predicted, self.simulated, self.relative_error,
                           self.frequency_hz):
                fh.write(",".join(f"{v:.10g}" for v in row) + "\n")


def judder_map(scenario=None, op: RigOperatingPoint | None = None, *, tyre_damping_scales=(0.5, 1.0, 2.0),
               factors=None, **kwargs) -> JudderMap:
    """Judder map data over friction slope × tyre damping on the rig (default `judder_rig()`):
    for each scale of the tyres' damping its predicted threshold (`rig_prediction`), the
    slopes `factors` × it (default 9 from 0.7 to 1.3), all rows in one batch
    (`simulate_slopes`, `kwargs`); σ per lane in the band around that row's predicted
    frequency, the simulated onset per row, and the linear σ at every point."""
    if scenario is None:
        scenario, op = judder_rig()
    scales = np.asarray(tyre_damping_scales, dtype=float)
    factors = np.linspace(0.7, 1.3, 9) if factors is None else np.asarray(factors, dtype=float)
    thresholds = [rig_prediction(scenario, op, tyre_damping_scale=c) for c in scales]
    predicted = np.array([t.slope for t in thresholds])
    freq = np.array([t.frequency_hz for t in thresholds])
    slopes = predicted[:, None] * factors[None, :]
    lanes = np.broadcast_to(scales[:, None], slopes.shape)
    sweep = simulate_slopes(scenario, op, slopes.ravel(), tyre_damping_scales=lanes.ravel(), **kwargs)
    sigma = np.stack([
        np.array([growth_rate(sweep.ts, x, judder_band(freq[i])) if r == 0 else np.nan
                  for x, r in zip(sweep.slip[i * len(factors):(i + 1) * len(factors)],
                                  sweep.results[i * len(factors):(i + 1) * len(factors)])])
        for i in range(len(scales))])
    linear = np.array([[predicted_growth_rate(scenario, op, s, tyre_damping_scale=c) for s in row]
                       for row, c in zip(slopes, scales)])
    simulated = np.array([zero_crossing(row, g) for row, g in zip(slopes, sigma)])
    return JudderMap(tyre_damping_scales=scales, slopes=slopes, sigma=sigma, linear_sigma=linear, predicted=predicted,
                     simulated=simulated, frequency_hz=freq, sweep=sweep)


def rig_initial_state(scenario: Scenario, *, hub_kick: float | None = None):
    """The rig's initial state (module docstring) in the solver's layout
    (`jaxclunk.solve.state`): the quasi-static start of its `Start` rule
    (`jaxclunk.solve.start.quasi_static_state`: the operating point's speeds, which the
    scenario carries, and the quasi-static twist under the balanced loads by Newton steps of
    the smoothed lash law, least squares where the unloaded reverse-sun mesh stays
    mid-lash), with `hub_kick` [rad/s] on both wheel hubs if given. Returns (y0, the
    residual accelerations along the three free motions [rad/s²], ≈ 0 for a balanced rig)."""
    if hub_kick is not None:
        scenario = with_hub_kick(scenario, hub_kick)
    return _smoothed_start(scenario)


@eqx.filter_jit
def _smoothed_start(scenario):
    from ..solve.smoothed import smoothed_lash_force
    from ..solve.start import quasi_static_state

    return quasi_static_state(scenario, smoothed_lash_force(scenario))


HUBS = ("right_hub", "left_hub")


def with_hub_kick(scenario: Scenario, hub_kick) -> Scenario:
    """The rig `scenario` with its start's kick: `hub_kick` [rad/s] on both wheel hubs
    (`HUBS`), the perturbation that starts the driveline's modes."""
    from ..scenario.start import Start

    m = scenario.model
    kick = jnp.zeros(m.n_dofs)
    for node in HUBS:
        kick = kick.at[m.dof_index(node)].set(jnp.asarray(hub_kick, dtype=float))
    start = scenario.start if scenario.start is not None else Start(flank="load")
    return eqx.tree_at(lambda sc: sc.start, scenario, Start(start.speeds, kick, start.flank),
                       is_leaf=lambda x: x is None)
