"""Cost of the gradient of one clunk surrogate w.r.t. 8 parameters, relative to one
forward solve: reverse mode (diffrax recursive checkpointing) vs forward mode
(jax.jacfwd through diffrax.ForwardMode), one point and a vmapped batch of points.

    python benchmarks/gradients.py [--t1 5.0] [--batch 8] [--checkpoints N] [--params all] [--out FILE]

Each case runs in a subprocess of its own so that its peak memory (ru_maxrss) is its
own; inside it the compiled function runs once to compile (reported separately) and
then `--repeat` times warm (`block_until_ready`), and the best warm time is reported.
Ratios are against the forward solve measured in the same run, at the same tolerances
(`jaxclunk.sensitivity.derivatives.GRADIENT_OPTIONS`, what every gradient runs at by default).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

PARAMETERS = (
    "lash_transmission",
    "lash_final_drive",
    "turbine_drag",
    "brake_release_time",
    "brake_release_duration",
    "brake_tap_level",
    "throttle_tip_out_time",
    "element.left_driveshaft.stiffness",
)
METRIC = "transmission.impact_energy"


def _worker(case: str, t1: float, batch: int, repeat: int, checkpoints, params: str = "8") -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclunk.scenario.crest import hill_crest, short_hill_crest
    import dataclasses

    from jaxclunk.sensitivity.derivatives import _options
    from jaxclunk.sensitivity.kernels import GRADIENT_OPTIONS, jacobian_at, jacobian_batch
    from jaxclunk.sensitivity.vocabulary import check_request, default_parameters
    from jaxclunk.metrics.surrogates import SurrogateRates
    from jaxclunk.solve.smoothed import integrate
    from jaxclunk.metrics.surrogates import Surrogates

    scenario = hill_crest(t1=t1) if t1 > 1.5 else short_hill_crest(t1=t1)
    names, p0 = check_request(scenario, METRIC, default_parameters(scenario) if params == "all" else PARAMETERS)
    surrogates = Surrogates()
    base = dataclasses.replace(GRADIENT_OPTIONS, checkpoints=checkpoints)  # solves and gradients alike
    rng = np.random.default_rng(0)
    ps = jnp.asarray(p0 * (1 + 0.05 * rng.uniform(-1, 1, (batch, len(p0)))))

    if case == "solve":
        fn = lambda: integrate(scenario, SurrogateRates(scenario, surrogates), base, None)  # noqa: E731
    elif case == "solve_batch":
        from jaxclunk.sweeps.lanes import lane_inputs, solve_lanes

        inputs = lane_inputs(scenario, names, np.asarray(ps), surrogates, base)
        fn = lambda: solve_lanes(inputs)  # noqa: E731
    else:
        mode, _, kind = case.partition("_")
        options = _options(base, mode)
        if kind == "batch":
            fn = lambda: jacobian_batch(scenario, names, (METRIC,), surrogates, options, ps)  # noqa: E731
        else:
            fn = lambda: jacobian_at(scenario, names, (METRIC,), surrogates, options, jnp.asarray(p0))  # noqa: E731
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t
    warm = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = jax.block_until_ready(fn())
        warm.append(time.perf_counter() - t)
    steps = np.asarray(out[2] if case.startswith("solve") else out[3])
    return {
        "case": case,
        "n_params": len(names),
        "warm_s": min(warm),
        "compile_s": max(first - min(warm), 0.0),
        "steps_median": float(np.median(steps)),
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t1", type=float, default=5.0, help="horizon [s]; ≤ 1.5 uses the short crest")
    ap.add_argument("--batch", type=int, default=8, help="points in the batched cases")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--checkpoints", type=int, default=None, help="reverse-mode checkpoints (None: diffrax's)")
    ap.add_argument("--cases", default="solve,reverse,forward,solve_batch,reverse_batch,forward_batch")
    ap.add_argument("--params", choices=["8", "all"], default="8",
                    help="the 8 parameters above (default) or every scalar parameter of the scenario (58)")
    ap.add_argument("--out", default=None, help="JSON file for the numbers")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(_worker(args.worker, args.t1, args.batch, args.repeat, args.checkpoints, args.params)))
        return 0
    rows = []
    for case in args.cases.split(","):
        cmd = [sys.executable, __file__, "--worker", case, "--t1", str(args.t1), "--batch", str(args.batch),
               "--repeat", str(args.repeat), "--params", args.params]
        if args.checkpoints:
            cmd += ["--checkpoints", str(args.checkpoints)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode:
            print(f"{case}: failed\n{proc.stderr[-2000:]}", file=sys.stderr)
            continue
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        print(f"{case:>14}: warm {rows[-1]['warm_s']:8.2f} s, compile {rows[-1]['compile_s']:7.1f} s, "
              f"steps {rows[-1]['steps_median']:8.0f}, peak RSS {rows[-1]['peak_rss_mib']:7.0f} MiB", flush=True)
    by = {r["case"]: r for r in rows}
    n_params = rows[0]["n_params"] if rows else len(PARAMETERS)
    print(f"\n{METRIC}, {n_params} parameters, t1 = {args.t1} s, batch {args.batch}")
    for kind, ref in (("", "solve"), ("_batch", "solve_batch")):
        for mode in ("reverse", "forward"):
            case = mode + kind
            if case in by and ref in by:
                print(f"  {case:>14} / {ref:<12} = {by[case]['warm_s'] / by[ref]['warm_s']:5.2f}x")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "rows": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
