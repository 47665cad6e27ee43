"""Smoothed sensitivities as one batch of lanes.

A smoothed sensitivity estimates the slope of E[m(p + δ)] over a jitter δ of the
parameters (`jaxclunk.sensitivity.smoothing`): every sample point is a lane of one
vmapped, chunked batch (`jaxclunk.sweeps.chunks.map_chunks`), each lane solving the
metrics and their forward-mode tangents at its point. The lanes are padded to whole
chunks with the fewest padding lanes (`least_padding`).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..solve.options import SolverOptions, result_code
from ..sweeps.chunks import map_chunks
from ..sweeps.lanes import batched_scenario
from .kernels import directional_batch, jacobian_batch
from .result import Sensitivity
from .smoothing import Smoothing, estimate

#: Solver options of a smoothed sensitivity unless given: `SolverOptions()` (Rodas5P at
#: the value defaults), forward mode for the estimators with tangents. Its K + 1 lanes per
#: point are one batch; the tolerance-level scatter of a chaotic metric is part of what
#: the jitter averages, and the standard error carries it.
SMOOTHED_OPTIONS = SolverOptions(adjoint="forward")


#: The smoothing every sensitivity is taken at unless told otherwise (`smoothing=None`:
#: the raw pointwise derivative).
DEFAULT_SMOOTHING = Smoothing()


def smoothed_sensitivity(base, names, metrics, single, points, smoothing, surrogates, options, chunk, progress):
    """Smoothed sensitivities (`jaxclunk.sensitivity.smoothing`) of `metrics` at `points`
    [n_points, n_params], all lanes in one chunked batch. Separate design: per point and
    parameter K + 1 lanes (the point itself, then K values of that parameter alone);
    joint: per point K + 1 lanes (the point, then K jointly jittered neighbours). Lanes
    are plain solves (a sweep) for the zeroth-order estimator; for the others each lane
    carries forward-mode tangents: along its parameter (separate), along all (joint)."""
    if options.adjoint != "forward":
        raise ValueError("sensitivity: a smoothed sensitivity takes forward-mode tangents or none; "
                         "reverse mode applies to the pointwise derivative only (smoothing=None)")
    points = np.atleast_2d(np.asarray(points, dtype=float))
    n_points, n = points.shape
    if not smoothing.at_bands:
        for j, name in enumerate(names):
            if np.any(points[:, j] == 0):
                raise ValueError(f"sensitivity: parameter {name!r} is 0 at a point, where a relative jitter "
                                 f"is no jitter; smooth it at another point or leave it out")
    half = smoothing.half_widths(names, points)  # [n_points, n]
    noise = smoothing.noise(n)
    xi = np.concatenate([np.zeros((1, noise.shape[1])), noise])  # lane 0: the point itself
    joint = smoothing.design == "joint"
    if joint:
        offsets = half[:, None, :] * xi  # [n_points, K + 1, n]
        lanes = points[:, None, :] + offsets
    else:
        offsets = half[:, :, None] * xi[:, 0]  # [n_points, n, K + 1]
        lanes = np.repeat(points[:, None, None, :], n, axis=1).repeat(xi.shape[0], axis=2)
        for j in range(n):
            lanes[:, j, :, j] += offsets[:, j, :]
    shape = lanes.shape[:-1]
    flat = lanes.reshape(-1, n)
    batched_scenario(base, names, flat)  # every jittered point validated (knot order, signs)
    per_chunk = least_padding(flat.shape[0], chunk)
    deriv = None
    if not smoothing.tangents:
        from ..sweeps.engine import sweep
        from ..sweeps.variants import Variants

        run = sweep(base, Variants(names, flat), chunk=per_chunk, options=options, surrogates=surrogates,
                    progress=progress)
        value = np.stack([run.metrics[m] for m in metrics], axis=-1)
        result, n_steps = run.result, run.n_steps
    elif joint:
        value, deriv, result, n_steps = map_chunks(
            lambda ps: jacobian_batch(base, names, tuple(metrics), surrogates, options, ps),
            jnp.asarray, flat, per_chunk, progress=progress).outputs
        deriv = np.moveaxis(np.asarray(deriv, dtype=float).reshape(*shape, len(metrics), n), -2, 0)
    else:
        directions = np.broadcast_to(np.eye(n)[None, :, None, :], lanes.shape).reshape(-1, n)
        value, deriv, result, n_steps = map_chunks(
            lambda r: directional_batch(base, names, tuple(metrics), surrogates, options, r),
            jnp.asarray, np.concatenate([flat, directions], axis=1), per_chunk, progress=progress).outputs
        deriv = np.moveaxis(np.asarray(deriv, dtype=float).reshape(*shape, len(metrics)), -1, 0)
    result = np.asarray(result).astype(int).reshape(shape)
    lane_ok = result == result_code("successful")
    value = np.moveaxis(np.where(lane_ok[..., None], np.asarray(value, dtype=float).reshape(*shape, -1), np.nan),
                        -1, 0)  # [n_metrics, *shape]
    if deriv is not None:
        deriv = np.where(lane_ok[..., None] if joint else lane_ok, deriv, np.nan)
    bad = ~lane_ok.reshape(n_points, -1)
    flat_result = result.reshape(n_points, -1)
    point_result = np.where(bad.any(axis=1), flat_result[np.arange(n_points), bad.argmax(axis=1)], flat_result[:, 0])
    point_ok = ~bad.any(axis=1)
    steps = np.asarray(n_steps).reshape(n_points, -1)[:, 0]
    out = {}
    for j, m in enumerate(metrics):
        v = value[j]
        d = None if deriv is None else deriv[j]
        if joint:
            est = estimate(smoothing, offsets[:, 1:], v[:, 1:], None if d is None else d[:, 1:])
            at_point, pointwise = v[:, 0], None if d is None else d[:, 0]
        else:
            est = estimate(smoothing, offsets[:, :, 1:], v[:, :, 1:], None if d is None else d[:, :, 1:])
            at_point, pointwise = v[:, 0, 0], None if d is None else d[:, :, 0]
        out[m] = Sensitivity(
            m, names, points, np.where(point_ok, at_point, np.nan), np.where(point_ok[:, None], est.gradient, np.nan),
            point_result, steps, "forward" if smoothing.tangents else "none", float(base.epsilon), smoothing, est,
            pointwise, half,
        )
    return out[metrics[0]] if single else out


def least_padding(n_lanes: int, chunk: int) -> int:
    """The chunk size of at most `chunk` that pads `n_lanes` lanes the least."""
    return int(math.ceil(n_lanes / math.ceil(n_lanes / chunk)))
