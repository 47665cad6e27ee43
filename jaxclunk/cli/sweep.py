"""`jaxclunk sweep`: a grid or sample of variants solved as batches, in process, across CPU
devices or on a Dask cluster, kept in a resumable store and summarised.
"""

from __future__ import annotations

import sys

from .common import (
    UsageError,
    check_outputs,
    cpu_devices,
    scenario_from_args,
    split_spec,
)


def run(args) -> int:
    import contextlib
    import time

    import numpy as np

    if args.devices is not None and args.devices < 1:
        raise UsageError("jaxclunk sweep: error: --devices must be at least 1")
    if args.chunk < 1:
        raise UsageError("jaxclunk sweep: error: --chunk must be at least 1")
    if args.grid and args.sample:
        raise UsageError("jaxclunk sweep: error: give either --grid axes or --sample bounds, not both")
    if not (args.grid or args.sample or args.replicates):
        raise UsageError("jaxclunk sweep: error: give --grid axes, --sample bounds, or --replicates K with --jitter "
                          "(an ensemble at the scenario's values)")
    if (args.replicates is None) != (not args.jitter):
        raise UsageError("jaxclunk sweep: error: --replicates K and --jitter NAME=H go together (replicates "
                          "without a jitter would repeat one solve)")
    if args.replicates is not None and args.replicates < 2:
        raise UsageError("jaxclunk sweep: error: --replicates must be at least 2")
    if args.threshold is not None and args.replicates is None:
        raise UsageError("jaxclunk sweep: error: --threshold applies to the replicates of an ensemble (--replicates)")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("jaxclunk sweep: error: give --workers (a local cluster) or --scheduler, not both")
    on_cluster = args.workers is not None or args.scheduler is not None
    if on_cluster and args.devices is not None:
        raise UsageError("jaxclunk sweep: error: --devices does not apply with --workers/--scheduler "
                          "(each worker solves on one device)")
    if args.resume and not args.out:
        raise UsageError("jaxclunk sweep: error: --resume needs --out, the store to resume")
    check_outputs("sweep", out=(args.out, False), figure=(args.figure, False))
    # before the first JAX operation (the scenario's arrays): the CPU devices are fixed then
    devices = None if on_cluster else cpu_devices(args.devices)

    from ..scenario import accessor
    from ..sweeps import sweep
    from ..sweeps import Variants

    scenario = scenario_from_args(args)
    variants = None
    if args.grid:
        spec = {}
        for item in args.grid:
            name, (start, stop, n) = split_spec("--grid", item, 3)
            if n != int(n):
                raise UsageError(f"jaxclunk sweep: error: --grid {name}: N must be a whole number")
            spec[name] = (start, stop, int(n))
        variants = Variants.linspace(spec)
    elif args.sample:
        if args.samples is None or args.samples < 1:
            raise UsageError("jaxclunk sweep: error: --sample needs --samples N with N >= 1")
        bounds = dict(split_spec("--sample", item, 2) for item in args.sample)
        variants = Variants.sample(bounds, args.samples, args.method, seed=args.seed)
    for name in () if variants is None else variants.names:
        accessor(scenario, name)
    jitter = parse_jitter_args(args.jitter, scenario)
    from ..solve import SolverOptions

    engine = contextlib.nullcontext()
    if on_cluster:
        from ..sweeps import cluster

        engine = cluster(workers=args.workers, scheduler=args.scheduler)
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        with engine as client:
            result = sweep(scenario, variants, replicates=args.replicates, jitter=jitter, jitter_dist=args.jitter_dist,
                           seed=args.seed, chunk=args.chunk, progress=not args.quiet, sort_by=args.sort_by,
                           options=SolverOptions(solver=args.solver), devices=devices, client=client,
                           out=args.out, resume=args.resume)
    except KeyboardInterrupt:
        if not args.out:
            raise
        from ..sweeps import chunks_kept, journal_path

        print(f"\njaxclunk sweep: interrupted; {chunks_kept(args.out)} finished chunk(s) kept in "
              f"{journal_path(args.out)}: rerun with --resume to solve the rest", file=sys.stderr)
        return 130
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    n = len(result.variants)
    where = (f"on {len(result.by_worker())} worker process(es)" if on_cluster
             else f"CPU {cpu / wall:.0%} on {result.n_devices} device(s)")
    print(f"variants: {n}, failed: {result.n_failed}, wall time: {wall:.1f} s, {n / wall:.3g} variants/s, "
          f"{where}, solver {args.solver}")
    solve = sum(t.solve for t in result.timings)
    print(f"compile {result.compile_time:.1f} s (trace, lowering, XLA compile or persistent-cache load), "
          f"solve {solve:.1f} s, over {len(result.timings)} chunk(s) solved"
          + (f"; {result.n_resumed} chunk(s) read back from the store" if result.n_resumed else ""))
    if on_cluster:
        for worker, row in sorted(result.by_worker().items()):
            print(f"  worker {worker}: {row['chunks']} chunk(s), compile {row['compile']:.1f} s, "
                  f"solve {row['solve']:.1f} s")
    print(f"steps per variant: median {np.median(result.n_steps):.0f}, max {np.max(result.n_steps)}; "
          f"rejected: median {np.median(result.n_rejected):.0f}")
    for c, message in sorted(result.errors.items()):
        print(f"chunk {c}: {message}; its variants are flagged chunk_failed (--resume tries it again)")
    for f in result.failures():
        print(f"failed: {f}")
    if args.metric not in result.metrics:
        raise UsageError(f"jaxclunk sweep: error: unknown metric {args.metric!r}; choose from {sorted(result.metrics)}")
    ok = result.ok
    vals = result.metrics[args.metric][ok]
    if vals.size and result.ensemble is None:
        print(f"{args.metric}: min {vals.min():.4g}, median {np.median(vals):.4g}, max {vals.max():.4g}")
    if result.ensemble is not None:
        print_ensemble(result, args.metric, args.threshold)
    from ..metrics import metric_class
    from ..scenario import get_parameter

    released = float(scenario.t1) > float(get_parameter(scenario, "brake_release_time"))
    chaotic = metric_class(args.metric, scenario) == "chaotic" and released
    if chaotic and result.ensemble is None:
        print(f"note: {args.metric} is a chaotic total of the rattle after the brake release "
              "(its class on this preset): each variant is one solve, one sample of its spread; "
              "neighbouring cells differ by chance as much as by trend")
    if args.out:
        print(f"results written to {args.out}")
    if args.figure:
        from ..plot import plot_sweep_heatmap

        path = plot_sweep_heatmap(result, args.metric, args.figure, chaotic=chaotic)
        print(f"heat map written to {path}")
    return 0


def parse_jitter_args(items, scenario):
    """--jitter items → `sweep`'s jitter: {name: half-width or "R%"}, "bands" for every
    banded parameter; NAME=bands takes that parameter's tolerance band."""
    if not items:
        return None
    if "bands" in items:
        if len(items) > 1:
            raise UsageError("jaxclunk sweep: error: --jitter bands jitters every banded parameter; give it alone")
        return "bands"
    from ..scenario import tolerance_bands

    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name or not text:
            raise UsageError(f"jaxclunk sweep: error: --jitter expects NAME=H, NAME=R% or NAME=bands, got {item!r}")
        if name in out:
            raise UsageError(f"jaxclunk sweep: error: --jitter {name} is given twice")
        if text == "bands":
            out[name] = tolerance_bands(scenario, [name])[name]
        elif text.endswith("%"):
            out[name] = text
        else:
            try:
                out[name] = float(text)
            except ValueError:
                raise UsageError(f"jaxclunk sweep: error: --jitter {name}: {text!r} is not a number, a percentage "
                                  "or 'bands'") from None
    return out


#: Cells listed by the summary of an ensemble before it stops.
SUMMARY_CELLS = 40


def print_ensemble(result, metric, threshold) -> None:
    """Per cell: mean ± s.e., the 5/50/95 % quantiles, P(metric > threshold), and whether
    the cell differs from the reference cell (paired over the common random numbers)."""
    from ..metrics import metric_unit

    ens = result.ensemble
    ref = result.statistics(metric)[metric]
    thr = float(ref.mean.flat[ref.reference]) if threshold is None else threshold
    st = result.statistics(metric, thresholds={metric: thr})[metric]
    unit = metric_unit(metric)
    print(f"ensemble: {ens.replicates} replicates per cell, {ens.distribution} jitter of {ens.describe()} "
          f"(common random numbers, seed {ens.seed})")
    print(f"{metric} [{unit}] per cell: mean ± s.e., quantiles 5/50/95 %, P(> {thr:.4g}"
          + (" = the reference cell's mean" if threshold is None else "") + "); "
          "* differs from the reference cell (paired t, 5 %)")
    rows = st.rows(ens.cells)
    for row in rows[:SUMMARY_CELLS]:
        where = ", ".join(f"{n}={row[n]:.4g}" for n in ens.cells.names) or "the scenario's values"
        mark = " (reference)" if row["reference"] else " *" if row["differs"] else ""
        print(f"  {where}: {row['mean']:.4g} ± {row['standard_error']:.2g}, {row['q5']:.4g}/{row['q50']:.4g}/"
              f"{row['q95']:.4g}, P {row['exceedance']:.2f}, n {row['n']}{mark}")
    if len(rows) > SUMMARY_CELLS:
        print(f"  ... {len(rows) - SUMMARY_CELLS} more cell(s): result.statistics() or --out for all")
