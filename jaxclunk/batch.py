"""Vectorised parameter studies: many variants of a scenario solved as one batch.

A `Variants` names scalar scenario parameters and holds one row of values per variant
(full-factorial grids keep their grid shape). `sweep` sets the varied parameters as
arrays on the scenario (validated per variant, e.g. knot order), gives every lane its own
copy of every other number it reads (`with_lane_axis`), then solves chunks of variants
with `jax.vmap` of `jaxclunk.simulate.solve_surrogates`, metrics only (online surrogates,
no dense trajectories). Chunks are padded to one shape, so the program compiles once.

One variant, one answer: a lane's arithmetic does not depend on the other lanes, on the
chunk size, on its position or on the devices (`jaxclunk.lanewise`, and XLA's CPU code
generation without fused multiply-add, `jaxclunk._runtime.cap_isa`), so a variant gets bit
for bit what `simulate` gives it alone, in any layout (tests/test_same_answer.py).

With several XLA host devices (`jax.config.update("jax_num_cpu_devices", 2)` right after
importing JAX, or `XLA_FLAGS=--xla_force_host_platform_device_count=2`; `jaxclunk sweep
--devices`) each chunk is split across them: an equal share of the lanes per device, each
device looping over its own share until its lanes are done (`solve_lanes`, `jax.shard_map`).
A Rosenbrock solver (fixed work per step) then uses both cores; with Kvaerno5 the nested
Newton loops stalled, so sweeps with the other solvers stay on the first device unless
`devices` says otherwise.

A variant whose solve fails keeps its diffrax result code and is flagged; its metrics
are NaN and `SweepResult.ok` is False there, so statistics can exclude it.

Beyond one process, `sweep(..., client=...)` runs each chunk as a task on a Dask cluster
(`jaxclunk.distributed`), and `sweep(..., out=...)` keeps each finished chunk on disk as
it completes, so that `resume=True` solves only what is missing (`jaxclunk.store`); the
results are labelled data (`SweepResult.to_xarray`, `jaxclunk.sweep_io`). Both go through
`map_chunks`, the one chunk loop.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import socket
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._compile_clock import CompileClock
from ._validation import check_bounds
from .scenario import PARAMETERS, Scenario, accessor, get_parameter, set_parameters
from .simulate import Simulation, mesh_names, solve_surrogates
from .solver import ROSENBROCK, SolverOptions, result_code, result_name
from .surrogates import Surrogates


@dataclasses.dataclass(frozen=True)
class Variants:
    """`names` of the varied parameters, `values` (n_variants, n_params), and the
    `grid_shape` of a full-factorial grid (None for lists and samples)."""

    names: tuple
    values: np.ndarray
    grid_shape: tuple | None = None
    axes: dict | None = None

    def __post_init__(self):
        values = np.asarray(self.values, dtype=float)
        if values.ndim != 2 or values.shape[1] != len(self.names):
            raise ValueError(
                f"variants: values must have shape (n_variants, {len(self.names)}), got {values.shape}"
            )
        if values.shape[0] < 1:
            raise ValueError("variants: at least one variant is required")
        if not np.all(np.isfinite(values)):
            raise ValueError("variants: values must be finite")
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "names", tuple(self.names))

    def __len__(self):
        return self.values.shape[0]

    @classmethod
    def grid(cls, axes: dict) -> "Variants":
        """Full-factorial grid: {name: 1-D values}; variant order is C order over axes."""
        if not axes:
            raise ValueError("grid: at least one axis is required")
        names = tuple(axes)
        arrays = []
        for name, vals in axes.items():
            arr = np.asarray(vals, dtype=float)
            if arr.ndim != 1 or arr.size < 1:
                raise ValueError(f"grid: axis {name!r} needs at least one value")
            arrays.append(arr)
        mesh = np.meshgrid(*arrays, indexing="ij")
        values = np.stack([m.ravel() for m in mesh], axis=1)
        return cls(names, values, tuple(a.size for a in arrays), dict(zip(names, arrays)))

    @classmethod
    def linspace(cls, spec: dict) -> "Variants":
        """Grid from {name: (start, stop, n)} (the CLI's NAME=START:STOP:N)."""
        axes = {}
        for name, (start, stop, n) in spec.items():
            n = int(n)
            if n < 1:
                raise ValueError(f"grid {name}: N must be at least 1, got {n}")
            if stop < start:
                raise ValueError(f"grid {name}: STOP ({stop}) must not be below START ({start})")
            axes[name] = np.linspace(start, stop, n)
        return cls.grid(axes)

    @classmethod
    def sample(cls, bounds: dict, n: int, method: str = "sobol", seed: int = 0) -> "Variants":
        """Random or quasi-random samples within {name: (low, high)}: method 'sobol',
        'lhs' (Latin hypercube) or 'random' (scipy.stats.qmc / numpy)."""
        from scipy.stats import qmc

        if n < 1:
            raise ValueError(f"sample: the number of samples must be at least 1, got {n}")
        names, low, high = check_bounds("sample", bounds)
        d = len(names)
        if method == "sobol":
            unit = qmc.Sobol(d, scramble=True, seed=seed).random(n)
        elif method == "lhs":
            unit = qmc.LatinHypercube(d, seed=seed).random(n)
        elif method == "random":
            unit = np.random.default_rng(seed).random((n, d))
        else:
            raise ValueError(f"sample: method must be 'sobol', 'lhs' or 'random', got {method!r}")
        return cls(names, qmc.scale(unit, low, high))


#: Result code of the variants of a chunk that failed twice on a cluster (its worker died
#: or it raised, twice): not a diffrax code; their metrics are NaN and their steps -1.
CHUNK_FAILED = -1


@dataclasses.dataclass
class SweepResult:
    """One row per variant: `values` of the varied parameters, every surrogate
    `metrics[name]`, the diffrax `result` code (`CHUNK_FAILED` where the chunk could not
    be solved), `n_steps`, `n_rejected`; `ok` flags successful solves. `wall_time` [s]
    is this run's, compile included; `compile_time` [s] the time spent compiling (or
    loading compiled programs from the persistent cache), summed over the processes
    that solved chunks, one `ChunkTiming` each in `timings`; `n_devices` chunks were
    split over; `n_resumed` chunks were read back from an interrupted run's store;
    `errors` {chunk index: message} of chunks that failed twice on a cluster.
    `defaults` are the scenario's scalar parameters (the values of those not varied),
    `attrs` provenance written with the results (`jaxclunk.store`)."""

    variants: Variants
    metrics: dict
    result: np.ndarray
    n_steps: np.ndarray
    n_rejected: np.ndarray
    wall_time: float
    compile_time: float
    n_devices: int = 1
    timings: tuple = ()
    defaults: dict = dataclasses.field(default_factory=dict)
    attrs: dict = dataclasses.field(default_factory=dict)
    n_resumed: int = 0
    errors: dict = dataclasses.field(default_factory=dict)

    @property
    def ok(self) -> np.ndarray:
        return self.result == result_code("successful")

    @property
    def n_failed(self) -> int:
        return int(np.sum(~self.ok))

    def metric_grid(self, name: str) -> np.ndarray:
        """A metric reshaped to the grid (failed variants NaN)."""
        values = np.where(self.ok, self.metrics[name], np.nan)
        shape = self.variants.grid_shape or (len(self.variants),)
        return values.reshape(shape)

    def failures(self) -> list[dict]:
        return [
            {**dict(zip(self.variants.names, self.variants.values[i])), "result": _result_label(self.result[i])}
            for i in np.flatnonzero(~self.ok)
        ]

    def by_worker(self) -> dict:
        """{worker: {"chunks", "compile", "solve"}} over `timings` [s]."""
        out = {}
        for t in self.timings:
            row = out.setdefault(t.worker, {"chunks": 0, "compile": 0.0, "solve": 0.0})
            row["chunks"] += 1
            row["compile"] += t.compile
            row["solve"] += t.solve
        return out

    def to_xarray(self):
        """The results as an `xarray.Dataset` (`jaxclunk.sweep_io.to_xarray`)."""
        from .sweep_io import to_xarray

        return to_xarray(self)

    def to_netcdf(self, path) -> None:
        """Write NetCDF4 (HDF5, via h5netcdf); `jaxclunk.sweep_io.load` reads it back."""
        from .sweep_io import save

        save(self, path, format="netcdf")

    def to_zarr(self, path) -> None:
        """Write a Zarr store (a directory); `jaxclunk.sweep_io.load` reads it back."""
        from .sweep_io import save

        save(self, path, format="zarr")


def _result_label(code) -> str:
    return "chunk_failed" if int(code) == CHUNK_FAILED else result_name(code)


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
    than the lane's own x / w and made a variant's result depend on its batch
    (`jaxclunk.lanewise`)."""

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
    (`jaxclunk._runtime.cap_isa`) the partitioned program gives every lane the bits the
    single-device one gives it; with FMA it did not (a step count 5235 against 5253 on the
    short crest)."""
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
        return jax.tree_util.tree_map(np.asarray, _batch_program(static)(arrays))
    k = len(devices)
    extra = -n % k
    if extra:
        arrays = jax.tree_util.tree_map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)]), arrays)
    out = _sharded_program(static, tuple(devices))(arrays)
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], out)


def _solve_each(static):
    """`solve_surrogates` vmapped over the lanes of the array leaves it is given."""
    return lambda arrays: eqx.filter_vmap(solve_surrogates)(*eqx.combine(arrays, static))


@functools.lru_cache(maxsize=32)
def _batch_program(static):
    """The vmapped solve of the lanes whose array leaves are the argument and whose other
    leaves are `static` (`jax.jit`: compiled once per lane count and static part)."""
    return jax.jit(_solve_each(static))


@functools.lru_cache(maxsize=32)
def _sharded_program(static, devices: tuple):
    """`_batch_program` partitioned over `devices` along the lanes (`jax.shard_map`): each
    device runs the vmapped loop over its own lanes, and the devices never meet inside the
    solve (a vmapped loop partitioned by XLA would run every device until the slowest lane
    of the chunk is done)."""
    from jax.sharding import Mesh, PartitionSpec

    lanes = PartitionSpec("variants")
    mesh = Mesh(np.array(devices), ("variants",))
    return jax.jit(jax.shard_map(_solve_each(static), mesh=mesh, in_specs=(lanes,), out_specs=lanes,
                                 check_vma=False))


def sweep(
    base: Scenario,
    variants: Variants,
    *,
    chunk: int = 256,
    options: SolverOptions | None = None,
    surrogates: Surrogates | None = None,
    progress: bool = False,
    devices: list | None = None,
    pad: bool = False,
    sort_by: str | None = None,
    client=None,
    out=None,
    resume: bool = False,
) -> SweepResult:
    """Solve every variant of `base` (smoothed model, metrics only), `chunk` at a time.

    `sort_by`: a varied parameter that predicts the cost (the step count) of a variant;
    the variants are then solved in its order, so each chunk holds variants of similar
    cost and its vmapped loop waits less for its slowest member (turbine drag drives
    Kvaerno5's steps on the crest: 1.5x less CPU measured, benchmarks/README.md). The
    result is in the variants' own order either way.

    `devices`: the devices each chunk is split across (default: all of JAX's devices for
    a Rosenbrock solver, the first device for the others; see `sweep_devices`).

    `client`: a `dask.distributed.Client` (`jaxclunk.distributed.cluster`); every chunk
    is then a task on its cluster, solved on the worker's one device (`devices` does not
    apply), and a chunk whose worker dies is run again elsewhere.

    `out`: a path (".zarr": a Zarr store, else NetCDF4) the result is written to; while
    the sweep runs, each finished chunk is kept in `<out>.chunks/` as it completes
    (`jaxclunk.store.ChunkStore`), so an interrupted sweep loses only the chunks in
    flight, and `resume=True` solves only the missing chunks of the same sweep (the
    same scenario, variants, chunk size, order and solver options; anything else is
    refused before anything is changed).

    A sweep smaller than `chunk` runs as one chunk of its own size unless `pad`: then it
    is padded to `chunk` variants, so it runs the very program a full chunk runs. Lanes of
    a batch do not interact, so a variant gets the same result alone (padded) as inside
    any batch of that chunk size. A program compiled for another batch size may differ
    in the last bits, which the rattling (chaotic) phases of the manoeuvre amplify to
    differences of the order of the solver tolerance.
    """
    if not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"sweep: chunk size must be a positive integer, got {chunk!r}")
    if client is not None and devices is not None:
        raise ValueError("sweep: devices do not apply with a client (each worker solves on its one device)")
    if resume and out is None:
        raise ValueError("sweep: resume needs the store to resume from (out)")
    options = SolverOptions() if options is None else options
    surrogates = Surrogates() if surrogates is None else surrogates
    names = variants.names
    n = len(variants)
    chunk = int(chunk if pad else min(chunk, n))
    devices = [None] if client is not None else sweep_devices(devices, options.solver, chunk)
    n_dev = len(devices)
    if chunk % n_dev:
        chunk = int(math.ceil(chunk / n_dev) * n_dev)
    if sort_by is not None and sort_by not in names:
        raise ValueError(f"sweep: sort_by must be one of the varied parameters {list(names)}, got {sort_by!r}")
    # validate every variant before solving anything
    batched_scenario(base, names, variants.values)
    order = (np.argsort(variants.values[:, names.index(sort_by)], kind="stable") if sort_by is not None
             else np.arange(n))
    if sort_by is not None and n_dev > 1:
        order = _deal(order, chunk, n_dev)
    store = None
    if out is not None:
        from .store import ChunkStore

        store = ChunkStore.open(out, base, variants, chunk=chunk, order=order, options=options,
                                surrogates=surrogates, resume=resume)
        if store.complete is not None:
            return store.complete

    metric_names = surrogates.metric_names(mesh_names(base))

    def build(rows):
        return lane_inputs(base, names, rows, surrogates, options)

    def keep(sim):
        table = np.stack([np.asarray(sim.surrogates[k]) for k in metric_names], axis=1)
        return table, sim.result, sim.n_steps, sim.n_rejected

    run = map_chunks(
        lambda inputs: solve_lanes(inputs, None if n_dev == 1 else devices),
        build,
        variants.values[order],
        chunk,
        progress=progress,
        keep=keep,
        client=client,
        done=None if store is None else store.finished(),
        on_chunk=None if store is None else store.write,
    )
    back = np.argsort(order)  # solving order -> the variants' own order
    table, result, n_steps, n_rejected = (a[back] for a in run.outputs)
    result = np.where(run.failed[back], CHUNK_FAILED, result).astype(int)
    ok = result == result_code("successful")
    metrics = {k: np.where(ok, table[:, i], np.nan) for i, k in enumerate(metric_names)}
    res = SweepResult(
        variants=variants,
        metrics=metrics,
        result=result,
        n_steps=n_steps,
        n_rejected=n_rejected,
        wall_time=run.wall,
        compile_time=float(sum(t.compile for t in run.timings)),
        n_devices=n_dev,
        timings=run.timings,
        defaults=scenario_defaults(base),
        attrs={} if store is None else store.attrs,
        n_resumed=run.n_resumed,
        errors=run.errors,
    )
    if store is not None:
        store.finish(res)
    return res


def scenario_defaults(scenario: Scenario) -> dict:
    """{name: value} of every named scalar parameter `scenario` has (SI units,
    `jaxclunk.scenario.PARAMETERS`)."""
    out = {}
    for name in PARAMETERS:
        try:
            value = get_parameter(scenario, name)
        except ValueError:
            continue
        if np.ndim(value) == 0:
            out[name] = float(value)
    return out


#: Most lanes per device a sharded chunk has been seen to run with: on this 2-core machine
#: a Rodas5P crest chunk split over two XLA CPU devices ran with 128 and 192 lanes per
#: device and hung with 224 and 256 (both devices idle, nothing computed; reproduced at
#: t1 = 0.05 s), with or without multi-threaded Eigen. One device runs 512 lanes.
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
            f"(jaxclunk.batch.MAX_LANES_PER_DEVICE): use a chunk of at most "
            f"{MAX_LANES_PER_DEVICE * len(devices)} or one device"
        )
    return devices


@dataclasses.dataclass(frozen=True)
class ChunkTiming:
    """One solved chunk: its `index`, the `worker` process that solved it
    ("host:pid"), the seconds it spent `compile`-ing (trace, lowering and XLA compile,
    or loading the program from the persistent cache: `jaxclunk._compile_clock`) and
    the rest of its wall time, `solve` [s]."""

    index: int
    worker: str
    compile: float
    solve: float


@dataclasses.dataclass(frozen=True)
class ChunkRun:
    """What `map_chunks` returns: the kept `outputs` over every row (in row order),
    this run's `wall` time [s], one `ChunkTiming` per chunk solved in this run,
    `failed` (n_rows,) True on rows of chunks that failed twice on a cluster (their
    outputs are NaN for floats, -1 for integers), `errors` {chunk: message} for those,
    and `n_resumed`, the chunks taken from `done` instead of solved."""

    outputs: tuple
    wall: float
    timings: tuple
    failed: np.ndarray
    errors: dict
    n_resumed: int = 0


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_chunk(solve, build, keep, rows, n_real):
    """`keep(solve(build(rows)))` as numpy arrays of the first `n_real` rows, with a
    `ChunkTiming` (index -1: the caller knows it) split into compile and the rest. This
    is what a cluster worker runs for each task, and the in-process loop for each chunk."""
    t0 = time.perf_counter()
    with CompileClock() as clock:
        out = jax.block_until_ready(solve(build(rows)))
        arrays = [np.asarray(a)[:n_real] for a in keep(out)]
    total = time.perf_counter() - t0
    return arrays, ChunkTiming(-1, _worker_name(), clock.seconds, total - clock.seconds)


def map_chunks(solve, build, values, chunk: int, *, progress=False, keep=None, client=None, done=None,
               on_chunk=None) -> ChunkRun:
    """Run `solve(build(rows))` over `values` (variants × parameters), `chunk` rows at a
    time, the last chunk padded (repeating its last row) so that every call has the
    same shape and compiles once. `keep(outputs)` selects what to keep of each call (default: all
    outputs), and the kept arrays are concatenated over chunks with the padding dropped.

    `client`: a `dask.distributed.Client`; each chunk is then one task on its cluster
    (`jaxclunk.distributed.solve_chunks`: a chunk whose worker dies or that raises is run
    once more, a second failure flags its rows), else the chunks run here one by one.
    `done` {chunk index: kept arrays} are chunks finished earlier (a resumed sweep), not
    solved again; `on_chunk(index, arrays)` is called as each chunk finishes (to store it).
    """
    keep = (lambda out: out) if keep is None else keep
    values = np.asarray(values)
    if values.ndim != 2 or values.shape[0] < 1:
        raise ValueError(f"map_chunks: values must be (n_variants, n_params), got shape {values.shape}")
    if not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"map_chunks: chunk size must be a positive integer, got {chunk!r}")
    n = values.shape[0]
    n_chunks = int(math.ceil(n / chunk))
    done = dict(done or {})
    if any(not 0 <= c < n_chunks for c in done):
        raise ValueError(f"map_chunks: done chunks must be indices below {n_chunks}, got {sorted(done)}")

    def rows_of(c):
        rows = values[c * chunk : (c + 1) * chunk]
        n_real = rows.shape[0]
        if n_real < chunk:
            rows = np.concatenate([rows, np.repeat(rows[-1:], chunk - n_real, axis=0)])
        return rows, n_real

    todo = [c for c in range(n_chunks) if c not in done]
    parts, timings, errors = dict(done), [], {}
    t_start = time.perf_counter()
    if client is None:
        finished = ((c, *run_chunk(solve, build, keep, *rows_of(c))) for c in todo)
    else:
        from .distributed import solve_chunks

        finished = solve_chunks(client, run_chunk, (solve, build, keep), {c: rows_of(c) for c in todo})
    for k, (c, arrays, timing) in enumerate(finished):
        if isinstance(timing, ChunkTiming):
            parts[c] = arrays
            timings.append(dataclasses.replace(timing, index=c))
            if on_chunk is not None:
                on_chunk(c, arrays)
        else:  # a failure message
            errors[c] = timing
        if progress:
            elapsed = time.perf_counter() - t_start
            left = elapsed / (k + 1) * (len(todo) - k - 1)
            print(
                f"\rchunk {len(done) + k + 1}/{n_chunks}  {elapsed:7.1f} s elapsed, ~{left:7.1f} s left",
                end="" if k + 1 < len(todo) else "\n",
                file=sys.stderr,
                flush=True,
            )
    wall = time.perf_counter() - t_start
    if not parts:
        raise RuntimeError(f"map_chunks: every chunk failed; {next(iter(errors.values()), 'no chunk ran')}")
    template = next(iter(parts.values()))
    failed = np.zeros(n, dtype=bool)
    for c in errors:
        n_real = rows_of(c)[1]
        failed[c * chunk : c * chunk + n_real] = True
        parts[c] = [np.full((n_real, *a.shape[1:]), np.nan if a.dtype.kind == "f" else -1, dtype=a.dtype)
                    for a in template]
    outputs = tuple(np.concatenate(a) for a in zip(*(parts[c] for c in range(n_chunks))))
    return ChunkRun(outputs, wall, tuple(timings), failed, errors, len(done))


def _deal(order, chunk: int, n_dev: int):
    """`order` with each chunk's rows dealt round-robin to the `n_dev` devices (device d
    gets rows d, d + n_dev, ... of the chunk): in a chunk sorted by cost each device then
    gets an equal mix, instead of the first device the cheapest half and the last one the
    dearest, which the first would wait for."""
    blocks = [order[i : i + chunk] for i in range(0, len(order), chunk)]
    return np.concatenate([np.concatenate([b[d::n_dev] for d in range(n_dev)]) for b in blocks])
