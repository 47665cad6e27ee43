"""Batch benchmark: the default hill crest over a lash × drag × brake-release sweep.

    python benchmarks/batch.py [--sizes 1,64,256,1024] [--t1 5.0] [--baseline-samples 4]
                               [--solvers kvaerno5,tsit5] [--devices 1] [--chunk 256] [--out out.json]

Variants: `jaxclunk.scenario.crest.hill_crest()` (D = 2, default ε) with lash_transmission ×
turbine_drag × brake_release_time on an 8 × 8 × 16 grid (1.0–3.0 mm × 0.5–2.5 N m s/rad
× 4.30–4.70 s) for 1024 variants; a smaller size takes a strided sub-grid (the longest
axis halved until the size fits: 256 = 8 × 8 × 4, 64 = 4 × 4 × 4), 1 the grid point
nearest the default scenario. With --t1 below 5 s the manoeuvre (tip-out, brake tap,
release axis) is moved earlier by 4.7 − t1 s, as the quick crest of tests/test_batch.py.

1. jaxclunk: each (solver, size) runs in its own subprocess (its own peak RSS; XLA
   host devices set by --devices) as `jaxclunk.sweeps.engine.sweep` of the variants, `--chunk`
   variants per vmapped jit program. Compile time: a first sweep of the same variants
   with the horizon set to t0 + 1 ms (t1 is an array leaf, so the program is the same;
   the 1 ms solve takes a few steps); run time: the second, warm sweep of the full
   horizon (its outputs are numpy arrays, so it has blocked until ready). Steps per
   variant (diffrax num_steps, rejected included), batched loop iterations (per chunk
   the slowest member's steps: the vmapped while loop runs until every member is done),
   time per iteration and per member step, peak RSS (ru_maxrss of the subprocess).
2. Baselines in this process, one by one, on a sample of the largest size's variants
   (evenly spaced in variant order), all at jaxclunk's rtol and per-component atol (first
   step dt0), on the same smoothed model:
   - `cvodes`: what a CVODES user runs (benchmarks/cvodes_user.py): SUNDIALS' CVODES
     (BDF, max_order 2) on the 22 dynamic states only, the right-hand side and its
     Jacobian written by the CasADi SX translator (benchmarks/_casadi_model.py, checked
     against jaxclunk's vector_field at random states) and compiled to C with the driver,
     clunk metrics from CVODES' root finding on the flank crossings |x| = δ/2 (onsets,
     impact velocities and energy, time in clearance, first separation; no vehicle jerk);
   - `cvodes-surrogates` (`-jit`: DAE function compiled to C): CasADi's CVODES on the
     22 states plus jaxclunk's 9 surrogate accumulators under error control, metrics
     from the accumulators (the earlier baseline);
   - `scipy`: `solve_ivp(method="Radau")` on jaxclunk's own smoothed field
     (benchmarks/_scipy_reference.py, jitted JAX rhs and Jacobian, compile excluded).
   Their metrics are compared with jaxclunk's for the same variants (the names both report).
3. Table, ratios baseline-per-variant / jaxclunk-amortised, JSON (--out).

The machine is shared: the CPU seconds are printed next to the wall seconds.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

import numpy as np
from _variants import FULL_AXES, PARAMS, axes_for, base_scenario, sample_indices

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

CHECK_METRICS = {  # metric: relative tolerance of the baseline-vs-jaxclunk check
    "transmission.time_in_clearance": 0.05,
    "final_drive.time_in_clearance": 0.05,
    "vehicle.jerk_lp": 0.05,
}


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# --- worker: one (solver, size) in its own process ----------------------------------------
def worker(spec: dict) -> dict:
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    import jaxclunk  # noqa: F401
    from jaxclunk.sweeps.variants import Variants
    from jaxclunk.sweeps.engine import sweep
    from jaxclunk.solve.options import SolverOptions

    t1 = spec["t1"]
    base = base_scenario(t1)
    base = eqx.tree_at(lambda s: s.t1, base, jnp.asarray(float(t1)))
    short = eqx.tree_at(lambda s: s.t1, base, jnp.asarray(float(base.t0) + 1e-3))
    variants = Variants.grid({k: np.asarray(v) for k, v in spec["axes"].items()})
    order = np.arange(len(variants))
    if spec.get("order"):
        order = np.asarray(spec["order"], dtype=int)
        variants = Variants(variants.names, variants.values[order])
    options = SolverOptions(solver=spec["solver"])
    chunk = spec["chunk"]
    n_dev = len(jax.devices())

    c0, t0 = time.process_time(), time.perf_counter()
    warm = sweep(short, variants, chunk=chunk, options=options)
    compile_wall, compile_cpu = time.perf_counter() - t0, time.process_time() - c0
    rss_compile = peak_rss_mb()
    c0, t0 = time.process_time(), time.perf_counter()
    res = sweep(base, variants, chunk=chunk, options=options, progress=bool(spec.get("progress")))
    run_wall, run_cpu = time.perf_counter() - t0, time.process_time() - c0
    n = len(variants)
    eff_chunk = min(chunk, n)
    if eff_chunk % n_dev:
        eff_chunk = int(math.ceil(eff_chunk / n_dev) * n_dev)
    steps = np.asarray(res.n_steps, dtype=int)
    rej = np.asarray(res.n_rejected, dtype=int)
    per_chunk_max = [int(steps[i : i + eff_chunk].max()) for i in range(0, n, eff_chunk)]
    iterations = int(sum(per_chunk_max))
    inv = np.argsort(order)  # back to grid order
    return {
        "solver": spec["solver"],
        "size": n,
        "chunk": eff_chunk,
        "n_chunks": len(per_chunk_max),
        "devices": n_dev,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compile_wall": compile_wall,
        "compile_cpu": compile_cpu,
        "compile_warm_steps_max": int(np.max(warm.n_steps)),
        "run_wall": run_wall,
        "run_cpu": run_cpu,
        "wall": compile_wall + run_wall,
        "per_variant": run_wall / n,
        "per_variant_cpu": run_cpu / n,
        "n_failed": int(res.n_failed),
        "steps_median": float(np.median(steps)),
        "steps_max": int(steps.max()),
        "steps_min": int(steps.min()),
        "rejected_median": float(np.median(rej)),
        "rejected_total": int(rej.sum()),
        "steps_total": int(steps.sum()),
        "iterations": iterations,
        "per_chunk_max_steps": per_chunk_max,
        "time_per_iteration": run_wall / iterations,
        "time_per_member_step": run_wall / steps.sum(),
        "lane_efficiency": float(steps.sum() / (iterations * eff_chunk)),
        "rss_after_compile_mb": rss_compile,
        "peak_rss_mb": peak_rss_mb(),
        "values": np.asarray(variants.values)[inv].tolist(),
        "n_steps": steps[inv].tolist(),
        "n_rejected": rej[inv].tolist(),
        "result": np.asarray(res.result)[inv].tolist(),
        "metrics": {k: np.asarray(v)[inv].tolist() for k, v in res.metrics.items()},
    }


def run_worker(solver, size, args, order=None) -> dict:
    spec = {"solver": solver, "t1": args.t1, "chunk": args.chunk,
            "axes": {k: v.tolist() for k, v in axes_for(size, args.t1).items()}}
    if order is not None:
        spec["order"] = [int(i) for i in order]
    spec["progress"] = bool(args.progress)
    env = dict(os.environ)
    flags = env.get("XLA_FLAGS", "")
    if args.devices > 1:
        flags = (flags + f" --xla_force_host_platform_device_count={args.devices}").strip()
    env["XLA_FLAGS"] = flags
    with tempfile.TemporaryDirectory() as tmp:
        spec_path, out_path = os.path.join(tmp, "spec.json"), os.path.join(tmp, "out.json")
        with open(spec_path, "w") as f:
            json.dump(spec, f)
        start = time.perf_counter()
        # with --progress the worker's stderr (the chunk progress bar) goes to ours
        proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", spec_path, out_path],
                              env=env, stdout=subprocess.PIPE, stderr=None if args.progress else subprocess.PIPE,
                              text=True)
        if proc.returncode != 0:
            err = proc.stderr or ""
            sys.stderr.write(err[-4000:])
            return {"solver": solver, "size": size, "error": err[-2000:] or f"exit status {proc.returncode}"}
        with open(out_path) as f:
            out = json.load(f)
        out["process_wall"] = time.perf_counter() - start
        return out


# --- baselines ----------------------------------------------------------------------------
def run_cvodes(base, values_list, t1) -> dict:
    """The CVODES user's baseline (benchmarks/cvodes_user.py): 22 states, metrics from root
    finding. Build (translate, generate, compile) and one warm-up run are not timed; per
    variant the wall and CPU seconds of the C call."""
    from cvodes_user import CvodesUser

    t0 = time.perf_counter()
    cu = CvodesUser(base, PARAMS)
    rhs_diff = cu.cm.check_rhs(values_list[:3])
    build = time.perf_counter() - t0
    cu.solve(values_list[0])  # warm-up, not recorded
    runs = []
    for vals in values_list:
        run = cu.solve(vals)
        rec = cu.record(run)
        rec["njac"] = rec["njevals"]
        runs.append(rec)
        st = run.stats
        print(f"  CVODES (root finding) {vals}: {run.wall:.3f} s (CPU {run.cpu:.3f}), {st['nsteps']} steps, "
              f"{st['netfails']} error-test failures, {st['n_roots']} roots{'' if run.success else ', FAILED'}",
              flush=True)
    return {"build": build, "compile_library": cu.lib_path, "rhs_max_rel_diff": rhs_diff, "runs": runs,
            "per_variant": float(np.mean([r["wall"] for r in runs])),
            "per_variant_cpu": float(np.mean([r["cpu"] for r in runs]))}


def run_cvodes_surrogates(base, values_list, t1, jit=False) -> dict:
    """The earlier CVODES baseline: CasADi's CVODES on the 22 states plus the 9 surrogate
    accumulators (`CasadiModel`), metrics from the accumulators."""
    from _casadi_model import CasadiModel

    t0 = time.perf_counter()
    cm = CasadiModel(base, PARAMS)
    rhs_diff = cm.check_rhs(values_list[:3])
    integ = cm.integrator(max_order=2, jit=jit)
    build = time.perf_counter() - t0
    runs = []
    for vals in values_list:
        y1, st, wall, cpu = cm.solve(integ, vals)
        runs.append({"values": list(map(float, vals)), "wall": wall, "cpu": cpu,
                     "nsteps": int(st["nsteps"]), "netfails": int(st["netfails"]), "nfevals": int(st["nfevals"]),
                     "njac": int(st.get("n_call_jacF", st.get("nlinsetups", 0))), "nlinsetups": int(st["nlinsetups"]),
                     "nncfails": int(st["nncfails"]), "success": bool(st.get("success", True)),
                     "metrics": cm.metrics(y1), "y1": y1[: cm.n_base].tolist()})
        print(f"  CVODES{' (jit)' if jit else ''} {vals}: {wall:.2f} s, {st['nsteps']} steps, "
              f"{st['netfails']} error-test failures", flush=True)
    return {"build": build, "rhs_max_rel_diff": rhs_diff, "runs": runs,
            "per_variant": float(np.mean([r["wall"] for r in runs])),
            "per_variant_cpu": float(np.mean([r["cpu"] for r in runs]))}


def run_scipy(base, values_list) -> dict:
    from _scipy_reference import ScipyRadauSmoothed
    from jaxclunk.scenario.parameters import set_parameters

    scen = [set_parameters(base, dict(zip(PARAMS, map(float, v)))) for v in values_list]
    b = ScipyRadauSmoothed(scen[0])
    t0 = time.perf_counter()
    b.warm_up(scen[0])
    warm = time.perf_counter() - t0
    runs = []
    for vals, sc in zip(values_list, scen):
        c0 = time.process_time()
        y1, st, wall = b.solve(sc)
        runs.append({"values": list(map(float, vals)), "wall": wall, "cpu": time.process_time() - c0, **st,
                     "metrics": b.metrics(y1, sc), "y1": y1[: b.n_base].tolist()})
        print(f"  scipy Radau {vals}: {wall:.2f} s, {st['n_steps']} steps, {st['nfev']} rhs calls, "
              f"status {st['status']}", flush=True)
    return {"jit_compile": warm, "jit_cache_sizes": [b._f._cached._cache_size() if hasattr(b._f, "_cached") else None],
            "runs": runs, "per_variant": float(np.mean([r["wall"] for r in runs])),
            "per_variant_cpu": float(np.mean([r["cpu"] for r in runs]))}


def compare_metrics(baseline: dict, jax_res: dict) -> list[dict]:
    """Per sampled variant: relative differences of the metrics from jaxclunk's."""
    vals = np.asarray(jax_res["values"])
    out = []
    for run in baseline["runs"]:
        dist = (np.abs(vals - np.asarray(run["values"])) / np.abs(np.asarray(run["values"]))).sum(axis=1)
        i = int(np.argmin(dist))
        if dist[i] > 1e-9:
            continue  # not in this jaxclunk run
        diffs = {}
        for k, v in run["metrics"].items():
            if k not in jax_res["metrics"] or v is None:
                continue  # a metric only one of them reports (root-finding extras, the jerk)
            ref = jax_res["metrics"][k][i]
            diffs[k] = abs(v - ref) / max(abs(ref), 1e-300)
        ok = all(diffs[k] <= tol for k, tol in CHECK_METRICS.items() if k in diffs)
        out.append({"values": run["values"], "rel_diff": diffs, "ok": ok})
    return out


def machine_info() -> dict:
    import diffrax
    import jax
    import scipy

    info = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "python": platform.python_version(), "jax": jax.__version__, "diffrax": diffrax.__version__,
            "scipy": scipy.__version__, "nproc": os.cpu_count(), "load_avg": os.getloadavg()}
    try:
        import casadi

        info["casadi"] = casadi.__version__
    except ImportError:
        pass
    try:
        with open("/proc/cpuinfo") as f:
            info["cpu"] = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "jaxclunk"], cwd=HERE, capture_output=True,
                               text=True).stdout.split("\n")
        dirty = [line[3:] for line in dirty if line.strip()]
        info["git"] = head + (f" (modified: {', '.join(dirty)})" if dirty else "")
    except OSError:
        pass
    return info


def print_table(results, baselines):
    print("\n| solver | variants | chunk × n | compile [s] | run [s] | wall [s] | s/variant | CPU s/variant "
          "| steps median / max / min | rejected median | loop iterations | ms/iteration | µs/member-step "
          "| lane use | peak RSS [MB] |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in results:
        if "error" in r:
            print(f"| {r['solver']} | {r['size']} | failed | | | | | | | | | | | | |")
            continue
        print(f"| {r['solver']} | {r['size']} | {r['chunk']} × {r['n_chunks']} | {r['compile_wall']:.1f} | "
              f"{r['run_wall']:.1f} | {r['wall']:.1f} | {r['per_variant']:.3f} | {r['per_variant_cpu']:.3f} | "
              f"{r['steps_median']:.0f} / {r['steps_max']} / {r['steps_min']} | {r['rejected_median']:.0f} | "
              f"{r['iterations']} | {1e3 * r['time_per_iteration']:.2f} | {1e6 * r['time_per_member_step']:.1f} | "
              f"{r['lane_efficiency']:.2f} | {r['peak_rss_mb']:.0f} |")
    for name, b in baselines.items():
        steps = [r.get("nsteps", r.get("n_steps")) for r in b["runs"]]
        print(f"| {name} (one by one, {len(b['runs'])} variants) | {len(b['runs'])} | – | – | "
              f"{sum(r['wall'] for r in b['runs']):.1f} | | {b['per_variant']:.3f} | {b['per_variant_cpu']:.3f} | "
              f"{np.median(steps):.0f} / {max(steps)} / {min(steps)} | | | | "
              f"{1e6 * sum(r['wall'] for r in b['runs']) / sum(steps):.1f} | | |")


def print_ratios(results, baselines):
    lines = []
    for r in results:
        if "error" in r:
            continue
        for name, b in baselines.items():
            lines.append(f"{name} per variant / jaxclunk {r['solver']} amortised at {r['size']}: "
                         f"wall {b['per_variant'] / r['per_variant']:.2f}, CPU {b['per_variant_cpu'] / r['per_variant_cpu']:.2f}")
    print("\nRatios (> 1: jaxclunk faster)")
    for line in lines:
        print("  " + line)
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1,64,256,1024")
    ap.add_argument("--t1", type=float, default=5.0)
    ap.add_argument("--baseline-samples", type=int, default=4)
    ap.add_argument("--scipy-samples", type=int, default=None, help="variants for scipy (default: --baseline-samples)")
    ap.add_argument("--solvers", default="kvaerno5,tsit5")
    ap.add_argument("--tsit5-sizes", default=None, help="sizes for tsit5 (default: --sizes)")
    ap.add_argument("--devices", type=int, default=1,
                    help="XLA host devices of the jaxclunk subprocesses (2 helps Tsit5 1.47x; Kvaerno5 stalls on 2)")
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--baselines", default="cvodes,scipy",
                    help="comma list of cvodes (22 states, root finding), cvodes-surrogates, cvodes-surrogates-jit "
                         "(31 states, CasADi), scipy, or none")
    ap.add_argument("--sort-by", default=None, choices=PARAMS,
                    help="solve the variants in the order of this parameter (chunks of similar cost: turbine_drag "
                         "drives Kvaerno5's step count); results are reported in grid order")
    ap.add_argument("--progress", action="store_true", help="show the chunk progress of each jaxclunk run")
    ap.add_argument("--out", default=None)
    ap.add_argument("--worker", nargs=2, metavar=("SPEC", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        with open(args.worker[0]) as f:
            spec = json.load(f)
        out = worker(spec)
        with open(args.worker[1], "w") as f:
            json.dump(out, f)
        return 0

    sizes = [int(v) for v in args.sizes.split(",") if v]
    solvers = [v for v in args.solvers.split(",") if v]
    tsit_sizes = [int(v) for v in args.tsit5_sizes.split(",")] if args.tsit5_sizes else sizes
    info = machine_info()
    info["command"] = " ".join([os.path.basename(sys.argv[0])] + (argv if argv is not None else sys.argv[1:]))
    print(json.dumps(info), flush=True)
    report = {"info": info, "axes": {k: v.tolist() for k, v in FULL_AXES.items()}, "jaxclunk": [], "baselines": {},
              "checks": {}}

    def save():
        if args.out:
            with open(args.out, "w") as f:
                json.dump(report, f, indent=1)

    import jaxclunk  # noqa: F401
    from jaxclunk.sweeps.variants import Variants

    largest = max(sizes)
    # sample from the smallest size that has enough variants: the strided sub-grids are
    # nested (64 ⊂ 256 ⊂ 1024), so every larger jaxclunk run contains the sample too
    pick = min([n for n in sizes if n >= args.baseline_samples] or [largest])
    grid_s = Variants.grid(axes_for(pick, args.t1))
    sample = [grid_s.values[i] for i in sample_indices(len(grid_s), args.baseline_samples)]
    n_scipy = args.baseline_samples if args.scipy_samples is None else args.scipy_samples
    scipy_sample = [sample[i] for i in sample_indices(len(sample), n_scipy)] if n_scipy else []
    base = base_scenario(args.t1)

    for name in ([] if args.baselines == "none" else args.baselines.split(",")):
        print(f"baseline {name}, one by one ...", flush=True)
        if name == "scipy":
            if scipy_sample:
                report["baselines"]["scipy Radau"] = run_scipy(base, scipy_sample)
        elif name == "cvodes":
            key = "CVODES BDF2, root finding"
            report["baselines"][key] = run_cvodes(base, sample, args.t1)
            print(f"  rhs vs jaxclunk vector field: max rel diff {report['baselines'][key]['rhs_max_rel_diff']:.1e}")
        elif name in ("cvodes-surrogates", "cvodes-surrogates-jit", "cvodes-jit"):
            jit = name != "cvodes-surrogates"  # cvodes-jit: the earlier name of cvodes-surrogates-jit
            key = "CVODES BDF2 + surrogates" + (" (C-compiled rhs)" if jit else "")
            report["baselines"][key] = run_cvodes_surrogates(base, sample, args.t1, jit=jit)
            print(f"  rhs vs jaxclunk vector field: max rel diff {report['baselines'][key]['rhs_max_rel_diff']:.1e}")
        else:
            raise SystemExit(f"batch.py: unknown baseline {name!r}")
        save()

    for solver in solvers:
        for size in (tsit_sizes if solver == "tsit5" else sizes):
            order = None
            if args.sort_by:
                g = Variants.grid(axes_for(size, args.t1))
                order = np.argsort(g.values[:, PARAMS.index(args.sort_by)], kind="stable")
            print(f"jaxclunk {solver}, {size} variants ...", flush=True)
            r = run_worker(solver, size, args, order)
            report["jaxclunk"].append(r)
            save()
            if "error" not in r:
                print(f"  compile {r['compile_wall']:.1f} s, run {r['run_wall']:.1f} s ({r['per_variant']:.3f} s/variant, "
                      f"CPU {r['per_variant_cpu']:.3f}), steps median {r['steps_median']:.0f} max {r['steps_max']}, "
                      f"failed {r['n_failed']}, peak RSS {r['peak_rss_mb']:.0f} MB", flush=True)
            for bname, b in report["baselines"].items():
                if "error" not in r:
                    print(f"  {bname} per variant / this: wall {b['per_variant'] / r['per_variant']:.2f}, "
                          f"CPU {b['per_variant_cpu'] / r['per_variant_cpu']:.2f}", flush=True)

    ref = next((r for r in sorted(report["jaxclunk"], key=lambda r: -r.get("size", 0))
                if "error" not in r and r["solver"] == solvers[0] and r["size"] >= pick), None)
    if ref is not None:
        for name, b in report["baselines"].items():
            report["checks"][name] = compare_metrics(b, ref)
            print(f"\n{name} vs jaxclunk {ref['solver']} ({ref['size']}-batch), relative differences:")
            for c in report["checks"][name]:
                worst = {k: f"{c['rel_diff'][k]:.1e}" for k in c["rel_diff"]}
                print(f"  {c['values']}: {'ok' if c['ok'] else 'MISMATCH'} {worst}")
    tsit = [r for r in report["jaxclunk"] if r.get("solver") == "tsit5" and "error" not in r]
    if ref is not None and tsit:
        t = max(tsit, key=lambda r: r["size"])
        diffs = {k: float(np.nanmax(np.abs(np.asarray(t["metrics"][k]) - np.asarray(ref["metrics"][k])[
            [int(np.argmin(np.abs(np.asarray(ref["values"]) - v).sum(axis=1))) for v in t["values"]]]) /
            np.maximum(np.abs(np.asarray(t["metrics"][k])), 1e-300))) for k in CHECK_METRICS}
        report["checks"]["tsit5 vs kvaerno5"] = diffs
        print(f"\ntsit5 ({t['size']}) vs {ref['solver']}: max relative differences {diffs}")
    print_table(report["jaxclunk"], report["baselines"])
    report["ratios"] = print_ratios(report["jaxclunk"], report["baselines"])
    report["parent_peak_rss_mb"] = peak_rss_mb()
    save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
