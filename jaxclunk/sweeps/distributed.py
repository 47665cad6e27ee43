"""Dask distributed as the sweep engine beyond one process: chunks are tasks.

`cluster(workers=N)` starts a `dask.distributed.LocalCluster` of N worker processes with
one thread and one XLA CPU device each (so N workers use N cores), `cluster(scheduler=
ADDRESS)` connects to a running scheduler; either yields the `Client` that
`jaxclunk.sweeps.engine.sweep(..., client=...)` (`jaxclunk sweep --workers/--scheduler`) takes.
`solve_chunks` is the one place chunks become tasks: `jaxclunk.sweeps.chunks.map_chunks` hands it
the chunk function and the rows and gets the chunks back as they finish, in any order.

Each task carries the (small) scenario and solver options, pickled once by the client,
not a handle to data held by one worker, so any worker can run any chunk again. A worker
unpickles them once per sweep (`_program`) and reuses those objects, so equinox's jit
cache, which keys on them, hits: the chunk program is traced and compiled at the
worker's first chunk only (unpickled anew per task, it would be traced again for each);
with `JAXCLUNK_CACHE_DIR` on a file system the workers share, the first worker's compile
is every later worker's load (`jaxclunk._jax.cache`). A chunk whose
worker dies is rescheduled by the scheduler (the local cluster allows one such death
per chunk: `distributed.scheduler.allowed-failures` = 1; an external scheduler keeps its
own setting, Dask's default is 3), one that raises is run once more (`retries=1`); a
second failure is reported for that chunk, and the other chunks complete. At most a few
tasks per worker thread are in flight, so the scheduler's memory does not grow with the
number of chunks (docs/methods/sweeps.md#scale-plan).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import uuid
from pathlib import Path

#: Seconds `cluster(scheduler=...)` waits for a scheduler before giving up.
CONNECT_TIMEOUT = 10.0


def worker_environment() -> dict:
    """Environment of a local worker process: this process's jaxclunk first on the path
    (a worker imports the same code), one XLA CPU device (`JAX_NUM_CPU_DEVICES`, any
    device count forced in `XLA_FLAGS` dropped) and this process's compilation cache."""
    import jax

    root = str(Path(__file__).resolve().parents[2])  # the directory holding the jaxclunk package
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
    flags = re.sub(r"--xla_force_host_platform_device_count=\S+", "", os.environ.get("XLA_FLAGS", "")).strip()
    cache = jax.config.jax_compilation_cache_dir
    return {"PYTHONPATH": path, "JAX_NUM_CPU_DEVICES": "1", "XLA_FLAGS": flags,
            "JAXCLUNK_CACHE_DIR": str(cache) if cache else "off"}


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None, *, timeout: float = CONNECT_TIMEOUT):
    """A `dask.distributed.Client`: on a new local cluster of `workers` processes (one
    thread, one device each; closed on exit) or on the running scheduler at `scheduler`
    (e.g. "tcp://10.0.0.5:8786"; a scheduler not reached within `timeout` [s] raises
    ValueError). Give exactly one of the two."""
    if (workers is None) == (scheduler is None):
        raise ValueError("cluster: give either workers (a local cluster) or scheduler (an address)")
    import dask
    from distributed import Client, LocalCluster

    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"cluster: workers must be a positive integer, got {workers!r}")
        with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
            local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                 dashboard_address=None, env=worker_environment())
        with local, Client(local) as client:
            yield client
        return
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ValueError(f"cluster: scheduler must be an address such as tcp://host:8786, got {scheduler!r}")
    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"scheduler {scheduler} not reached within {timeout:g} s "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    with client:
        yield client


#: This process's unpickled sweep programs by digest (on a worker: one per sweep it ran).
_PROGRAMS: dict = {}


def _program(digest: str, blob: bytes):
    if digest not in _PROGRAMS:
        import cloudpickle

        _PROGRAMS.clear()  # one sweep at a time: drop the previous sweep's scenario
        _PROGRAMS[digest] = cloudpickle.loads(blob)
    return _PROGRAMS[digest]


def _task(digest: str, blob: bytes, rows, n_real):
    fn, program = _program(digest, blob)
    return fn(*program, rows, n_real)


def solve_chunks(client, fn, program: tuple, chunks: dict, *, in_flight: int | None = None):
    """Submit `fn(*program, rows, n_real)` for every chunk {index: (rows, n_real)} as a
    task and yield (index, arrays, timing) as they finish; a chunk that failed twice
    yields (index, None, message). At most `in_flight` tasks are submitted at a time
    (default: 4 per worker thread, at least 16), so the scheduler holds O(workers) task
    payloads rather than O(chunks). Unfinished tasks are cancelled when the caller stops
    early (Ctrl-C)."""
    import cloudpickle
    from distributed import as_completed

    if in_flight is None:
        threads = sum(w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values())
        in_flight = max(4 * threads, 16)
    blob = cloudpickle.dumps((fn, program))
    digest = hashlib.sha256(blob).hexdigest()
    token = uuid.uuid4().hex[:8]
    pending = iter(chunks.items())
    futures = {}

    def submit_next():
        for c, (rows, n_real) in pending:
            future = client.submit(_task, digest, blob, rows, n_real, key=f"jaxclunk-chunk-{c}-{token}",
                                   pure=False, retries=1)
            futures[future] = c
            return future
        return None

    first = [f for f in (submit_next() for _ in range(in_flight)) if f is not None]
    queue = as_completed(first)
    try:
        for future in queue:
            c = futures.pop(future)
            following = submit_next()
            if following is not None:
                queue.add(following)
            if future.status == "finished":
                arrays, timing = future.result()
                yield c, arrays, timing
            else:
                try:
                    exc = future.exception()
                    message = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                except Exception as err:  # cancelled: no exception to fetch
                    message = f"{future.status} ({type(err).__name__})"
                yield c, None, f"chunk {c} failed twice: {message}"
    finally:
        client.cancel([f for f in futures if not f.done()])
