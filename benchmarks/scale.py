from jaxclunk.sweeps.io import save_sweep
"""Measurements behind the scale plan (README "Sweeps beyond one process: the scale plan").

    python benchmarks/scale.py [--tasks 1000] [--lanes 16,64,256] [--out scale.json]

1. Scheduler and client overhead per task: `jaxclunk.sweeps.chunks.map_chunks` on a two-worker
   `LocalCluster` with a stand-in chunk function (returns its rows; no JAX program), 1
   row per chunk, `--tasks` chunks, with and without the chunk journal
   (`jaxclunk.sweeps.store.ChunkStore.write`): wall time per task.
2. What a task carries: the pickled chunk program of the crest sweep (scenario, solver
   options, surrogates and the chunk functions; `jaxclunk.sweeps.distributed.solve_chunks` sends
   it with every task) and the rows.
3. Store size per variant: a synthetic 3-parameter grid result of 10⁴ variants (the
   crest sweep's 9 metrics, random values) as NetCDF4 and Zarr, and a journal chunk file
   of 256 variants (the kept final states: the crest's state vector).
4. Memory per worker: peak RSS of a fresh worker process after solving one chunk of
   each `--lanes` size (crest at t1 = t0 + 50 ms: the same program as the full horizon;
   the vmapped state and stage matrices are per lane, the compiled program is not).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

HERE = os.path.dirname(os.path.abspath(__file__))


def _dir_size(path) -> int:
    if os.path.isfile(path):
        return os.path.getsize(path)
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)


def _journal(tmp):
    """A chunk journal in `tmp` without a manifest: only its writes are measured."""
    from pathlib import Path

    from jaxclunk.sweeps.store import ChunkStore

    store = ChunkStore(Path(tmp) / "s.nc", manifest={})
    store.journal.mkdir(exist_ok=True)
    return store


def task_overhead(n_tasks: int) -> dict:
    import numpy as np

    from jaxclunk.sweeps.chunks import map_chunks
    from jaxclunk.sweeps.distributed import cluster

    values = np.arange(float(n_tasks)).reshape(-1, 1)
    out = {}
    with cluster(workers=2) as client, tempfile.TemporaryDirectory() as tmp:
        map_chunks(lambda rows: (rows,), np.asarray, values[:4], 1, client=client)  # warm the workers
        t0 = time.perf_counter()
        run = map_chunks(lambda rows: (rows,), np.asarray, values, 1, client=client)
        out["per_task_s"] = (time.perf_counter() - t0) / n_tasks
        assert np.array_equal(run.outputs[0], values)

        journal = _journal(tmp)
        t0 = time.perf_counter()
        map_chunks(lambda rows: (rows, rows[:, 0].astype(int)), np.asarray, values, 1, client=client,
                   on_chunk=journal.write)
        out["per_task_with_journal_s"] = (time.perf_counter() - t0) / n_tasks
    out["n_tasks"] = n_tasks
    return out


def payload() -> dict:
    import cloudpickle
    import numpy as np

    from jaxclunk.sweeps.lanes import lane_inputs, solve_lanes
    from jaxclunk.sweeps.chunks import run_chunk
    from jaxclunk.scenario.crest import hill_crest
    from jaxclunk.solve.options import SolverOptions
    from jaxclunk.metrics.surrogates import Surrogates

    base, names, sur, opt = hill_crest(), ("lash_transmission", "turbine_drag", "brake_release_time"), \
        Surrogates(), SolverOptions()
    program = (solve_lanes, lambda r: lane_inputs(base, names, r, sur, opt),
               lambda o: (o.y1, o.result, o.n_steps, o.n_rejected))
    blob = cloudpickle.dumps((run_chunk, program))
    return {"program_bytes": len(blob), "rows_bytes_per_variant": np.zeros(3).nbytes}


def store_size() -> dict:
    import numpy as np

    from jaxclunk.sweeps.result import SweepResult
    from jaxclunk.sweeps.variants import Variants
    from jaxclunk.scenario.crest import hill_crest
    from jaxclunk.metrics.names import metric_names

    rng = np.random.default_rng(0)
    v = Variants.grid({"lash_transmission": np.linspace(1e-3, 3e-3, 25), "turbine_drag": np.linspace(0.5, 2.5, 20),
                       "brake_release_time": np.linspace(4.3, 4.7, 20)})
    n = len(v)
    metrics = {m: rng.random(n) for m in metric_names(("transmission", "final_drive"))}
    from jaxclunk.sweeps.result import scenario_defaults

    r = SweepResult(v, metrics, np.zeros(n, int), rng.integers(10000, 20000, n), rng.integers(0, 4000, n), 1.0, 0.1,
                    defaults=scenario_defaults(hill_crest()))
    out = {"n_variants": n, "n_metrics": len(metrics)}
    with tempfile.TemporaryDirectory() as tmp:
        save_sweep(r, os.path.join(tmp, "s.nc"))
        save_sweep(r, os.path.join(tmp, "s.zarr"))
        out["netcdf4_bytes_per_variant"] = _dir_size(os.path.join(tmp, "s.nc")) / n
        out["zarr_bytes_per_variant"] = _dir_size(os.path.join(tmp, "s.zarr")) / n
        from jaxclunk.metrics.simulation import simulate

        n_state = int(simulate(hill_crest(t1=0.001)).y1.shape[0])
        _journal(tmp).write(0, [rng.random((256, n_state)), np.zeros(256, np.int64), np.ones(256, np.int64),
                            np.ones(256, np.int64)])
        out["state_size"] = n_state
        out["journal_bytes_per_variant"] = _dir_size(os.path.join(tmp, "s.nc.chunks", "chunk-000000.npz")) / 256
    return out


def _peak_rss_mb() -> float:
    """This process's peak resident memory [MB] since its exec (VmHWM; ru_maxrss would keep
    the forked parent's peak across the exec of a spawned worker)."""
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024


def worker_memory(lanes: list[int]) -> dict:
    import numpy as np

    from jaxclunk.sweeps.variants import Variants
    from jaxclunk.sweeps.engine import sweep
    from jaxclunk.sweeps.distributed import cluster
    from jaxclunk.scenario.crest import hill_crest

    base = hill_crest(t1=0.05)
    out = {}
    for n in lanes:
        with cluster(workers=1) as client:
            rss0 = list(client.run(_peak_rss_mb).values())[0]
            v = Variants.grid({"turbine_drag": np.linspace(0.5, 2.5, n)})
            res = sweep(base, v, chunk=n, client=client)
            rss = list(client.run(_peak_rss_mb).values())[0]
        out[n] = {"rss_start_mb": rss0, "rss_peak_mb": rss, "compile_s": res.compile_time, "ok": bool(res.ok.all())}
        print(n, out[n], file=sys.stderr, flush=True)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", type=int, default=1000, help="0: only the worker memory")
    p.add_argument("--lanes", default="16,64,256")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    results = {}
    if args.tasks:
        results.update(payload=payload(), store=store_size())
        print(json.dumps(results, indent=1), flush=True)
        results["tasks"] = task_overhead(args.tasks)
        print(json.dumps(results["tasks"], indent=1), flush=True)
    results["worker_memory"] = worker_memory([int(x) for x in args.lanes.split(",")])
    print(json.dumps(results["worker_memory"], indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
