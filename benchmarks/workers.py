"""Both cores, two ways: one process splitting each chunk over two XLA CPU devices
against a two-process Dask `LocalCluster` (one device and one thread per worker).

    python benchmarks/workers.py [--size 256] [--t1 5.0] [--chunk 256] [--worker-chunk 64]
                                 [--configs inproc-2dev,inproc-1dev,workers-2] [--out out.json]

Variants: the lash × drag × brake-release crest sub-grid of `benchmarks/batch.py`
(`axes_for(size)`, default 256 = 8 × 8 × 4, the full 5 s horizon), `--sort-by
turbine_drag`. Each configuration runs in its own subprocess and calls
`jaxclunk.sweeps.engine.sweep` twice on the same variants: the first run compiles (or loads the
program from the persistent cache; `JAXCLUNK_CACHE_DIR` is taken from the environment),
the second is warm. Reported per run: wall time, CPU time of the process and every child
it has (the workers; psutil, sampled before and after), CPU use = CPU / wall, the
compile time jaxclunk measured (trace, lowering, XLA compile or cache load, summed over
processes; `SweepResult.compile_time`) and the solve time. `sweep` returns numpy arrays,
so every run has blocked until its results were ready.

- `inproc-2dev`: `jaxclunk sweep` today: `--chunk` variants per chunk split over two
  devices (`jax_num_cpu_devices` = 2);
- `inproc-1dev`: the same on one device (one core);
- `workers-2`: `cluster(workers=2)`, `--worker-chunk` variants per chunk (a chunk is a
  task; with 64, each worker solves 2 of the 4 chunks of 256 variants).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def _tree_cpu() -> float:
    import psutil

    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    for child in me.children(recursive=True):
        try:
            total += sum(child.cpu_times()[:2])
        except psutil.Error:
            pass
    return total


def run_config(config: str, size: int, t1: float, chunk: int, worker_chunk: int) -> dict:
    """One configuration, in this (fresh) process."""
    import jax

    if config == "inproc-2dev":
        jax.config.update("jax_num_cpu_devices", 2)
    import contextlib

    import numpy as np

    from _variants import axes_for, base_scenario
    from jaxclunk.sweeps.variants import Variants
    from jaxclunk.sweeps.engine import sweep

    base = base_scenario(t1)
    variants = Variants.grid({k: np.asarray(v) for k, v in axes_for(size, t1).items()})
    kwargs = {"chunk": chunk, "sort_by": "turbine_drag"}
    engine = contextlib.nullcontext()
    if config == "inproc-1dev":
        kwargs["devices"] = jax.devices()[:1]
    elif config == "workers-2":
        from jaxclunk.sweeps.distributed import cluster

        engine = cluster(workers=2)
        kwargs["chunk"] = worker_chunk
    runs = []
    with engine as client:
        for label in ("first", "warm"):
            cpu0, t0 = _tree_cpu(), time.perf_counter()
            res = sweep(base, variants, client=client, **kwargs)
            wall, cpu = time.perf_counter() - t0, _tree_cpu() - cpu0
            runs.append({
                "run": label, "wall": wall, "cpu": cpu, "cpu_use": cpu / wall,
                "compile": res.compile_time, "solve": sum(t.solve for t in res.timings),
                "by_worker": res.by_worker(), "failed": res.n_failed,
                "median_steps": float(np.median(res.n_steps)),
                "impact_energy_sum": float(np.nansum(res.metrics["transmission.impact_energy"])),
            })
            print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    return {"config": config, "size": size, "t1": t1, "chunk": kwargs["chunk"],
            "devices": 2 if config == "inproc-2dev" else 1, "runs": runs}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--t1", type=float, default=5.0)
    p.add_argument("--chunk", type=int, default=256)
    p.add_argument("--worker-chunk", type=int, default=64)
    p.add_argument("--configs", default="inproc-2dev,inproc-1dev,workers-2")
    p.add_argument("--out", default=None)
    p.add_argument("--one", default=None, help=argparse.SUPPRESS)  # internal: run one config here
    args = p.parse_args()
    if args.one:
        print(json.dumps(run_config(args.one, args.size, args.t1, args.chunk, args.worker_chunk)))
        return 0
    results = []
    for config in args.configs.split(","):
        cmd = [sys.executable, __file__, "--one", config, "--size", str(args.size), "--t1", str(args.t1),
               "--chunk", str(args.chunk), "--worker-chunk", str(args.worker_chunk)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode:
            sys.stderr.write(proc.stderr[-3000:])
            return 1
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    print(f"{'config':<12} {'chunk':>5} {'run':<5} {'wall [s]':>9} {'CPU [s]':>8} {'CPU use':>8} "
          f"{'compile [s]':>11} {'solve [s]':>9}")
    for r in results:
        for run in r["runs"]:
            print(f"{r['config']:<12} {r['chunk']:>5} {run['run']:<5} {run['wall']:9.1f} {run['cpu']:8.1f} "
                  f"{run['cpu_use']:8.0%} {run['compile']:11.1f} {run['solve']:9.1f}")
    sums = {r["config"]: r["runs"][-1]["impact_energy_sum"] for r in results}
    print("sum of transmission.impact_energy over the variants (warm run):", sums)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
