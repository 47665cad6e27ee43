"""Transient benchmark: the default hill-crest scenario, in one process.

    python benchmarks/transient.py [--t1 5.0] [--repeats 2] [--tight-factor 0.01] [--json out.json]

1. jaxclunk smoothed online run, `jaxclunk.metrics.simulation.simulate(s)`: compile time (first
   call minus the median warm call) and warm wall time, steps.
2. jaxclunk exact event-driven reference, `event_driven_solve(s, "exact")`: first-call
   and warm wall time, segments, steps. (2b) The same with every tolerance scaled by
   `--tight-factor` (default 0.01), to tell which exact solution is the more accurate.
3. Baseline: scipy `solve_ivp(method="Radau")` on the same exact model with event
   location and restarts (benchmarks/_scipy_reference.py), jitted JAX rhs and Jacobian
   called from scipy; compile excluded. Its transitions are checked against (2), (2b).
4. Table and same-process ratios. Peak RSS from `resource.getrusage`.

Machines are shared and noisy: compare the ratios measured in one process, not
absolute times across runs.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import sys
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jaxclunk  # noqa: E402,F401  (float64)
from jaxclunk.solve.reference import event_driven_solve  # noqa: E402
from jaxclunk.scenario.crest import hill_crest  # noqa: E402
from jaxclunk.solve.smoothed import mesh_names  # noqa: E402
from jaxclunk.metrics.simulation import simulate  # noqa: E402
from jaxclunk.solve.options import SolverOptions, result_name  # noqa: E402

from _scipy_reference import ScipyRadauExact, summarise_transitions  # noqa: E402


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_state() -> str:
    """HEAD commit, and the jaxclunk/ files modified in the working tree (if any)."""
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "jaxclunk"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    dirty = [line[3:] for line in dirty if line.strip()]
    return head + (f" (modified: {', '.join(dirty)})" if dirty else "")


def timed(fn):
    """(result, wall seconds); the process CPU seconds of the call go to timed.cpu."""
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    timed.cpu = time.process_time() - c
    return out, time.perf_counter() - t


timed.cpu = 0.0


def timed_cpu(fn):
    out, w = timed(fn)
    return out, w, timed.cpu


def bench_smoothed(s, repeats):
    def run():
        out = simulate(s)
        jax.block_until_ready((out.y1, out.result, out.n_steps, out.n_rejected))
        return out

    out, first, first_cpu = timed_cpu(run)
    runs = [timed_cpu(run)[1:] for _ in range(repeats)]
    warm = [r[0] for r in runs]
    w = statistics.median(warm)
    return {
        "first": first,
        "first_cpu": first_cpu,
        "warm": w,
        "warm_all": warm,
        "warm_cpu": statistics.median(r[1] for r in runs),
        "compile": first - w,
        "result": result_name(int(out.result)),
        "n_steps": int(out.n_steps),
        "n_rejected": int(out.n_rejected),
        "surrogates": {k: (float(v) if np.ndim(v) == 0 else np.asarray(v).tolist()) for k, v in _flat(out.surrogates)},
        "rss_mb": peak_rss_mb(),
    }


def _flat(d, prefix=""):
    for k, v in (d or {}).items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def bench_exact(s, repeats, options=None):
    sol, first, first_cpu = timed_cpu(lambda: event_driven_solve(s, "exact", options=options))
    warm, cpu = [], []
    for _ in range(repeats):
        sol, w, c = timed_cpu(lambda: event_driven_solve(s, "exact", options=options))
        warm.append(w)
        cpu.append(c)
    return sol, {
        "first": first,
        "first_cpu": first_cpu,
        "warm": statistics.median(warm),
        "warm_all": warm,
        "warm_cpu": statistics.median(cpu),
        "result": sol.result,
        "n_segments": sol.n_segments,
        "n_steps": sol.n_steps,
        "n_transitions": len(sol.transitions),
        "root_find_failures": sol.root_find_failures,
        "rss_mb": peak_rss_mb(),
    }


def print_exact(r):
    print(f"    first {r['first']:.3f} s, warm {r['warm']:.3f} s (all {[round(x, 3) for x in r['warm_all']]}), "
          f"CPU first/warm {r['first_cpu']:.2f}/{r['warm_cpu']:.2f} s, "
          f"segments {r['n_segments']}, steps {r['n_steps']}, transitions {r['n_transitions']}, {r['result']}, "
          f"root-find failures {r['root_find_failures']}, peak RSS {r['rss_mb']:.0f} MB", flush=True)


def bench_scipy(s, repeats):
    base = ScipyRadauExact(s)
    _, compile_time = timed(base.warm_up)
    runs = [timed_cpu(base.solve) for _ in range(max(repeats, 1))]
    sols = [r[0] for r in runs]
    sol = sols[-1]
    return base, sol, {
        "jit_warmup": compile_time,
        # whole call (start state and modes included, as in the jaxclunk timings) ...
        "warm": statistics.median(r[1] for r in runs),
        "warm_all": [r[1] for r in runs],
        # ... and the integration loop alone
        "loop_wall": statistics.median(x.wall for x in sols),
        "warm_cpu": statistics.median(r[2] for r in runs),
        "per_call_us": base.per_call_cost(),
        "status": sol.status,
        "n_segments": sol.n_segments,
        "n_steps": sol.n_steps,
        "nfev": sol.nfev,
        "rhs_calls": sol.rhs_calls,
        "njev": sol.njev,
        "nlu": sol.nlu,
        "guard_evals": sol.guard_evals,
        "n_events": len(sol.transitions),
        "cache_sizes": base.cache_sizes(),
        "rss_mb": peak_rss_mb(),
    }


TRACK_TOLS = (1e-6, 1e-5)  # s


def compare(a, b, names):
    """Agreement of two transition lists (objects with .t .mesh .before .after .velocity).

    Per mesh: first separation, onsets, separations, and how far the two mesh histories
    track each other: the number of leading transitions of that mesh with the same
    (before, after) modes and |Δt| <= tol, for each tol in TRACK_TOLS, and the time of
    the last one. Per mesh, because near-simultaneous transitions on the two meshes
    (µs apart) may swap order between two accurate solutions.
    """
    sa = summarise_transitions(a, names)
    sb = summarise_transitions(b, names)
    track = {}
    for name in names:
        ta = [x for x in a if x.mesh == name]
        tb = [x for x in b if x.mesh == name]
        per = {}
        for tol in TRACK_TOLS:
            n, last, dv = 0, None, 0.0
            for x, y in zip(ta, tb):
                if (x.before, x.after) != (y.before, y.after) or abs(x.t - y.t) > tol:
                    break
                n += 1
                last = x.t
                dv = max(dv, abs(x.velocity - y.velocity))
            first_diff = None
            if n < max(len(ta), len(tb)):
                first_diff = {
                    "index": n,
                    "a": _desc(ta[n]) if n < len(ta) else None,
                    "b": _desc(tb[n]) if n < len(tb) else None,
                }
            per[f"{tol:g}"] = {"n": n, "t_last": last, "max_dvelocity": dv, "first_difference": first_diff}
        track[name] = per
    agree = all(
        track[name][f"{TRACK_TOLS[-1]:g}"]["n"] == sa[name]["n_transitions"] == sb[name]["n_transitions"]
        for name in names
    )
    return {"a": sa, "b": sb, "n_a": len(a), "n_b": len(b), "track": track, "agree": agree}


def _desc(tr):
    return {"t": tr.t, "mesh": tr.mesh, "before": tr.before, "after": tr.after, "velocity": tr.velocity}


def print_comparison(label_a, label_b, c, names):
    print(f"\n[check] transitions: {label_a} (A) vs {label_b} (B)")
    tols = [f"{t:g}" for t in TRACK_TOLS]
    print(f"    {'mesh':<14}{'first separation A [s]':>24}{'B [s]':>16}{'B − A [s]':>11}{'onsets A/B':>12}"
          f"{'>5cm/s A/B':>12}{'peak ẋ A/B [m/s]':>18}{'transitions A/B':>17}   "
          + "   ".join(f"tracked |Δt|<={t} s" for t in tols))
    for name in names:
        a, b = c["a"][name], c["b"][name]
        fa, fb = a["first_separation"], b["first_separation"]
        d = "" if fa is None or fb is None else f"{fb - fa:+.1e}"
        tr = c["track"][name]
        cells = []
        for t in tols:
            x = tr[t]
            cells.append(f"{x['n']:>4} to t={'-' if x['t_last'] is None else format(x['t_last'], '.5f')}")
        print(f"    {name:<14}{'none' if fa is None else f'{fa:.10f}':>24}{'none' if fb is None else f'{fb:.10f}':>16}"
              f"{d:>11}{str(a['n_onsets']) + '/' + str(b['n_onsets']):>12}"
              f"{str(a['n_onsets_strong']) + '/' + str(b['n_onsets_strong']):>12}"
              f"{a['peak_onset_velocity']:>9.4f}/{b['peak_onset_velocity']:.4f}"
              f"{str(a['n_transitions']) + '/' + str(b['n_transitions']):>17}   " + "   ".join(f"{x:>22}" for x in cells))
    def f(x):
        return "none" if x is None else f"t={x['t']:.7f} {x['before']:+d}->{x['after']:+d} ẋ={x['velocity']:+.4f}"

    for name in names:
        fd = c["track"][name][tols[-1]]["first_difference"]
        if fd is not None:
            print(f"    {name}: first transition off by > {tols[-1]} s, #{fd['index']}: A {f(fd['a'])} | B {f(fd['b'])}")
    print(f"    identical histories (all transitions within {tols[-1]} s): {c['agree']}", flush=True)


def final_deflections(s, y):
    from jaxclunk.model.assembled import assemble
    from jaxclunk.solve import deformations, unflatten

    m = s.model
    st = unflatten(m.n_dofs, jax.numpy.asarray(y))
    x, _ = deformations(assemble(m), st.q, st.qd)
    return np.asarray(x)[np.array(m.lash_elements)].tolist()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t1", type=float, default=5.0, help="horizon [s] (default 5.0)")
    ap.add_argument("--repeats", type=int, default=2, help="warm repeats per method (median)")
    ap.add_argument("--json", default=None, help="write all numbers to this JSON file")
    ap.add_argument("--tight-factor", type=float, default=0.01,
                    help="also run the jaxclunk exact reference with every tolerance scaled by this factor, "
                         "as an accuracy check of the two exact solutions (0: skip; default 0.01)")
    ap.add_argument("--skip", default="", help="comma list of phases to skip: smoothed,exact,scipy")
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))

    s = hill_crest(turbine_drag=2.0, t1=args.t1)
    names = mesh_names(s)
    info = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join(["python", "benchmarks/transient.py", *sys.argv[1:]]),
        "t1": args.t1,
        "repeats": args.repeats,
        "nproc": os.cpu_count(),
        "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu": cpu_model(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
    }
    info["git"] = git_state()
    import diffrax
    import scipy

    info["diffrax"] = diffrax.__version__
    info["scipy"] = scipy.__version__
    print(f"# transient benchmark  {info['date']}")
    print(f"# {info['cpu']}  nproc={info['nproc']}  python {info['python']}  jax {info['jax']} "
          f"diffrax {info['diffrax']}  scipy {info['scipy']}  backend {info['backend']}  git {info['git']}")
    print(f"# hill_crest(turbine_drag=2.0, t1={args.t1}), repeats={args.repeats}", flush=True)
    results = {"info": info}

    def save():
        if args.json:
            with open(args.json, "w") as f:
                json.dump(results, f, indent=2, default=float)

    if "smoothed" not in skip:
        print("\n[1] jaxclunk smoothed simulate ...", flush=True)
        r = bench_smoothed(s, args.repeats)
        results["smoothed"] = r
        print(f"    first {r['first']:.3f} s, warm {r['warm']:.3f} s (all {[round(x, 3) for x in r['warm_all']]}), "
              f"compile {r['compile']:.3f} s, CPU first/warm {r['first_cpu']:.2f}/{r['warm_cpu']:.2f} s, steps {r['n_steps']} (+{r['n_rejected']} rejected), {r['result']}, "
              f"peak RSS {r['rss_mb']:.0f} MB", flush=True)
        save()

    sols = {}
    if "exact" not in skip:
        print("\n[2] jaxclunk exact event-driven reference ...", flush=True)
        sols["exact"], r = bench_exact(s, args.repeats)
        results["exact"] = r
        print_exact(r)
        save()
        if args.tight_factor > 0:
            opts = SolverOptions().scaled(args.tight_factor)
            print(f"\n[2b] jaxclunk exact reference, tolerances x{args.tight_factor:g} "
                  f"(rtol {opts.rtol:g}, atol_angle {opts.atol_angle:g}): accuracy check ...", flush=True)
            sols["exact_tight"], r = bench_exact(s, args.repeats, opts)
            results["exact_tight"] = r
            print_exact(r)
            save()

    if "scipy" not in skip:
        print("\n[3] scipy solve_ivp Radau, exact model, events + restarts ...", flush=True)
        base, sols["scipy"], r = bench_scipy(s, args.repeats)
        results["scipy"] = r
        print(f"    jit warm-up {r['jit_warmup']:.3f} s (excluded); wall {r['warm']:.3f} s "
              f"(all {[round(x, 3) for x in r['warm_all']]}; integration loop alone {r['loop_wall']:.3f} s), "
              f"CPU {r['warm_cpu']:.2f} s, "
              f"segments {r['n_segments']}, steps {r['n_steps']}, "
              f"RHS calls {r['nfev']} (wrapper count {r['rhs_calls']}), Jacobians {r['njev']}, LU {r['nlu']}, "
              f"guard evals {r['guard_evals']}, events {r['n_events']}, {r['status']}, "
              f"jit caches {r['cache_sizes']}, peak RSS {r['rss_mb']:.0f} MB", flush=True)
        pc = r["per_call_us"]
        est = (r["nfev"] * pc["rhs"] + r["njev"] * pc["jac"] + r["guard_evals"] * pc["guards"]) / 1e6
        r["est_time_in_jax_calls"] = est
        print(f"    per call from numpy: rhs {pc['rhs']:.1f} µs, jac {pc['jac']:.1f} µs, guards {pc['guards']:.1f} µs; "
              f"rhs inside one XLA loop {pc['rhs_in_xla_loop']:.2f} µs/eval "
              f"=> ~{est:.1f} s of the {r['warm']:.1f} s are jitted-function calls", flush=True)
        save()

    labels = {
        "exact": "jaxclunk exact reference",
        "exact_tight": f"jaxclunk exact reference x{args.tight_factor:g} tolerances",
        "scipy": "scipy Radau",
    }
    transitions = {
        "exact": lambda: sols["exact"].transitions,
        "exact_tight": lambda: sols["exact_tight"].transitions,
        "scipy": lambda: sols["scipy"].transitions,
    }
    results["comparisons"] = {}
    for a, b in (("exact", "scipy"), ("exact_tight", "scipy"), ("exact", "exact_tight")):
        if a in sols and b in sols:
            c = compare(transitions[a](), transitions[b](), names)
            results["comparisons"][f"{a}_vs_{b}"] = c
            print_comparison(labels[a], labels[b], c, names)
    results["transitions"] = {k: [_desc(x) for x in transitions[k]()] for k in sols}
    finals = {}
    for k in sols:
        if k == "scipy":
            finals[k] = final_deflections(s, sols[k].y_final)
        elif np.all(np.isfinite(sols[k].ys[-1])):
            finals[k] = final_deflections(s, sols[k].ys[-1])
    if finals:
        results["final_mesh_deflection_m"] = finals
        print("\n    final mesh deflections [m] (" + ", ".join(names) + "): "
              + "; ".join(f"{k} {[f'{v:.9e}' for v in vals]}" for k, vals in finals.items()))
    save()

    print("\n| method | first call [s] | compile [s] | warm wall [s] | warm CPU [s] | steps | segments | RHS calls | events |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    if "smoothed" in results:
        r = results["smoothed"]
        print(f"| jaxclunk smoothed `simulate` (Kvaerno5) | {r['first']:.2f} | {r['compile']:.2f} | {r['warm']:.2f} "
              f"| {r['warm_cpu']:.2f} | {r['n_steps']} | 1 | – | – |")
    if "exact" in results:
        r = results["exact"]
        print(f"| jaxclunk exact `event_driven_solve` (Kvaerno5) | {r['first']:.2f} | {r['first'] - r['warm']:.2f} "
              f"| {r['warm']:.2f} | {r['warm_cpu']:.2f} | {r['n_steps']} | {r['n_segments']} | – | {r['n_transitions']} |")
    if "exact_tight" in results:
        r = results["exact_tight"]
        print(f"| jaxclunk exact, tolerances x{args.tight_factor:g} | {r['first']:.2f} | {r['first'] - r['warm']:.2f} "
              f"| {r['warm']:.2f} | {r['warm_cpu']:.2f} | {r['n_steps']} | {r['n_segments']} | – | {r['n_transitions']} |")
    if "scipy" in results:
        r = results["scipy"]
        print(f"| scipy `solve_ivp` Radau, exact, jitted JAX rhs+jac | – | {r['jit_warmup']:.2f} (jit, excl.) "
              f"| {r['warm']:.2f} | {r['warm_cpu']:.2f} | {r['n_steps']} | {r['n_segments']} | {r['nfev']} | {r['n_events']} |")
    ratios = {}
    if "scipy" in results:
        if "exact" in results:
            ratios["scipy_radau / jaxclunk_exact (warm)"] = results["scipy"]["warm"] / results["exact"]["warm"]
            ratios["scipy_radau / jaxclunk_exact (warm CPU)"] = results["scipy"]["warm_cpu"] / results["exact"]["warm_cpu"]
            ratios["scipy_radau / jaxclunk_exact (first call)"] = results["scipy"]["warm"] / results["exact"]["first"]
        if "exact_tight" in results:
            ratios[f"scipy_radau / jaxclunk_exact x{args.tight_factor:g} tol (warm)"] = (
                results["scipy"]["warm"] / results["exact_tight"]["warm"])
            ratios[f"scipy_radau / jaxclunk_exact x{args.tight_factor:g} tol (warm CPU)"] = (
                results["scipy"]["warm_cpu"] / results["exact_tight"]["warm_cpu"])
        if "smoothed" in results:
            ratios["scipy_radau / jaxclunk_smoothed (warm)"] = results["scipy"]["warm"] / results["smoothed"]["warm"]
            ratios["scipy_radau / jaxclunk_smoothed (warm CPU)"] = results["scipy"]["warm_cpu"] / results["smoothed"]["warm_cpu"]
    if "exact" in results and "smoothed" in results:
        ratios["jaxclunk_exact / jaxclunk_smoothed (warm)"] = results["exact"]["warm"] / results["smoothed"]["warm"]
    results["ratios"] = ratios
    print()
    for k, v in ratios.items():
        print(f"    {k:<52} {v:7.2f}")
    results["peak_rss_mb"] = peak_rss_mb()
    print(f"\n    peak RSS of the process: {results['peak_rss_mb']:.0f} MB")
    save()
    if args.json:
        print(f"    wrote {args.json}")


if __name__ == "__main__":
    main()
