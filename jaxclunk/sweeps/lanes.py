"""Lanes of a compiled batch: the variants of a chunk as one scenario whose leaves carry a
lane axis, and the programs that solve them (vmapped on one device, or split across the
CPU devices with `jax.shard_map`, each device looping over its own lanes).
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..metrics.simulation import Simulation, solve_surrogates
from ..metrics.surrogates import Surrogates
from ..scenario.parameters import accessor, get_parameter, set_parameters
from ..scenario.scenario import Scenario
from ..solve.options import ROSENBROCK, SolverOptions


def batched_scenario(base: Scenario, names, values) -> Scenario:
    """`base` with each varied parameter set to a 1-D array of values (validated)."""
    values = np.asarray(values, dtype=float)
    for name in names:
        accessor(base, name)  # unknown names raise with the valid list
        if np.ndim(get_parameter(base, name)) != 0:
            raise ValueError(f"sweep: parameter {name!r} is not a scalar and cannot be swept")
    return set_parameters(base, {n: values[:, i] for i, n in enumerate(names)})


def with_lane_axis(tree, n: int, like=None):
    """`tree` with a leading axis of `n` lanes on every array leaf, copied on the host. With
    `like` (the same tree unbatched), leaves whose shape differs from their `like` leaf
    already carry the axis and are kept.

    Every number a lane reads is then the lane's own: XLA rewrites a division by a value
    shared by all lanes, x / broadcast(w), as x · broadcast(1/w), which rounds otherwise
    than the lane's own x / w and would make a variant's result depend on its batch
    (`jaxclunk.solve.lanewise`)."""

    def lane(x, ref):
        if not eqx.is_array(x) or np.shape(x) != np.shape(ref):
            return x
        return jnp.asarray(np.broadcast_to(np.asarray(x), (n, *np.shape(x))))

    return jax.tree_util.tree_map(lane, tree, tree if like is None else like)


def lane_inputs(base: Scenario, names, rows, surrogates: Surrogates, options: SolverOptions):
    """(scenario, surrogates, options) of the variants `rows` (n_lanes × names), every
    array leaf with the lane axis: what `solve_lanes` takes."""
    n = int(np.shape(rows)[0])
    scenario = with_lane_axis(batched_scenario(base, names, rows), n, like=base)
    return scenario, with_lane_axis(surrogates, n), with_lane_axis(options, n)


def solve_lanes(inputs, devices=None) -> Simulation:
    """`solve_surrogates` of every lane of `inputs` (`lane_inputs`), one `Simulation` with
    the lane axis first (numpy arrays). Each lane computes what `simulate` computes for its
    variant alone, bit for bit, whatever the number of lanes, its position and the devices.

    One lane runs the very program `simulate` runs (unbatched: a vmapped while loop selects
    every carried value between its old and new state at every step, pure overhead for one
    lane). Several lanes run `jax.vmap` of it; with several `devices` (default: the default
    device alone) as `jax.shard_map` over them, each device solving an equal, contiguous
    share of the lanes in a loop of its own until its own lanes are done (the lanes padded
    to a multiple of the device count by repeating the last). Without fused multiply-add
    (`jaxclunk._jax.runtime.cap_isa`) the partitioned program gives every lane the bits the
    single-device one gives it; with FMA it does not (a lane's step count differs
    between the two)."""
    arrays, static = eqx.partition(inputs, eqx.is_array)
    n = jax.tree_util.tree_leaves(arrays)[0].shape[0]
    if n == 1:
        one = eqx.combine(jax.tree_util.tree_map(lambda x: x[0], arrays), static)
        out = solve_surrogates(*one, None)
        return jax.tree_util.tree_map(lambda x: np.asarray(x)[None], out)
    devices = [None] if not devices else list(devices)
    if len(devices) == 1:
        if devices[0] is not None:
            arrays = jax.device_put(arrays, devices[0])
        return jax.tree_util.tree_map(np.asarray, batch_program(static)(arrays))
    k = len(devices)
    extra = -n % k
    if extra:
        arrays = jax.tree_util.tree_map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)]), arrays)
    out = sharded_program(static, tuple(devices))(arrays)
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], out)


def solve_each(static):
    """`solve_surrogates` vmapped over the lanes of the array leaves it is given."""
    return lambda arrays: eqx.filter_vmap(solve_surrogates)(*eqx.combine(arrays, static))


@functools.lru_cache(maxsize=32)
def batch_program(static):
    """The vmapped solve of the lanes whose array leaves are the argument and whose other
    leaves are `static` (`jax.jit`: compiled once per lane count and static part)."""
    return jax.jit(solve_each(static))


@functools.lru_cache(maxsize=32)
def sharded_program(static, devices: tuple):
    """`batch_program` partitioned over `devices` along the lanes (`jax.shard_map`): each
    device runs the vmapped loop over its own lanes, and the devices never meet inside the
    solve (a vmapped loop partitioned by XLA would run every device until the slowest lane
    of the chunk is done)."""
    from jax.sharding import Mesh, PartitionSpec

    lanes = PartitionSpec("variants")
    mesh = Mesh(np.array(devices), ("variants",))
    return jax.jit(jax.shard_map(solve_each(static), mesh=mesh, in_specs=(lanes,), out_specs=lanes,
                                 check_vma=False))


#: Most lanes per device a sharded chunk is known to run with: with more, a Rodas5P crest
#: chunk split over two XLA CPU devices can hang XLA's CPU runtime (both devices idle,
#: nothing computed), with or without multi-threaded Eigen. One device runs larger chunks.
MAX_LANES_PER_DEVICE = 192


def sweep_devices(devices, solver: str, chunk: int) -> list:
    """The devices a chunk of `chunk` lanes is split over. Default (`devices` None): every
    JAX device for a Rosenbrock solver, the first for the others (module docstring), and
    one device where the split would exceed `MAX_LANES_PER_DEVICE`. Never more devices
    than lanes. Explicit `devices` that would exceed it are refused."""
    automatic = devices is None
    if automatic:
        devices = jax.devices() if solver in ROSENBROCK else jax.devices()[:1]
    devices = list(devices)
    if not devices:
        raise ValueError("sweep: devices must name at least one device")
    devices = devices[: max(chunk, 1)]  # no more devices than lanes: padding would only add lanes
    if len(devices) > 1 and math.ceil(chunk / len(devices)) > MAX_LANES_PER_DEVICE:
        if automatic:
            return devices[:1]
        raise ValueError(
            f"sweep: a chunk of {chunk} over {len(devices)} devices is {math.ceil(chunk / len(devices))} lanes "
            f"per device; above {MAX_LANES_PER_DEVICE} the sharded program hung XLA's CPU runtime here "
            f"(jaxclunk.sweeps.lanes.MAX_LANES_PER_DEVICE): use a chunk of at most "
            f"{MAX_LANES_PER_DEVICE * len(devices)} or one device"
        )
    return devices
