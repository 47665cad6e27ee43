"""The one chunk loop of the sweeps and the smoothed sensitivities: the variants are dealt
into chunks of one shape (padded), each solved by one compiled program, in process or
as tasks on a Dask cluster, each finished chunk handed to `keep` (the store).
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import sys
import time

import jax
import numpy as np

from .._jax.compile_clock import CompileClock
from .result import ChunkTiming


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


def worker_name() -> str:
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
    return arrays, ChunkTiming(-1, worker_name(), clock.seconds, total - clock.seconds)


def map_chunks(solve, build, values, chunk: int, *, progress=False, keep=None, client=None, done=None,
               on_chunk=None) -> ChunkRun:
    """Run `solve(build(rows))` over `values` (variants × parameters), `chunk` rows at a
    time, the last chunk padded (repeating its last row) so that every call has the
    same shape and compiles once. `keep(outputs)` selects what to keep of each call (default: all
    outputs), and the kept arrays are concatenated over chunks with the padding dropped.

    `client`: a `dask.distributed.Client`; each chunk is then one task on its cluster
    (`jaxclunk.sweeps.distributed.solve_chunks`: a chunk whose worker dies or that raises is run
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


def deal(order, chunk: int, n_dev: int):
    """`order` with each chunk's rows dealt round-robin to the `n_dev` devices (device d
    gets rows d, d + n_dev, ... of the chunk): in a chunk sorted by cost each device then
    gets an equal mix, instead of the first device the cheapest half and the last one the
    dearest, which the first would wait for."""
    blocks = [order[i : i + chunk] for i in range(0, len(order), chunk)]
    return np.concatenate([np.concatenate([b[d::n_dev] for d in range(n_dev)]) for b in blocks])
