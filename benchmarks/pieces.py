"""Where a Rodas5P step's time goes: µs per lane per call of each piece of the crest's solve.

    python benchmarks/pieces.py [--lanes 1,256] [--iterations 2000] [--out pieces.json]

`--scenario upshift`: the same pieces for the four-speed gearbox's 2→3 upshift at t = 0.3 s
(inertia phase: 32 dynamic states, 56 accumulators). Each piece runs `--iterations` times inside one jitted `fori_loop` (its input nudged by its
own output every iteration, so nothing is hoisted), `jax.vmap`-ed over `--lanes` copies
of the full-crest augmented state at t = 4.5 s (in the rattle), compiled first, then timed as the
best of 3 calls with `block_until_ready`:

- `vector_field`: the dynamics alone (22 states), `jaxclunk.solve.dynamics.vector_field`;
- `augmented_field`: dynamics + the surrogate rates (the field the solve integrates);
- `jacobian`: `vector_field_jacobian`, the structural Jacobian of the dynamics rows (its first
  column and ∂f/∂t only: XLA drops the rest, so this understates it);
- `jacobian_full`: the same with every entry used (the row sums), what a step pays;
- `factor`: the stage matrix's factorisation (reduced 12×12 matrix, Gauss–Jordan inverse);
- `step`: one whole Rodas5P step (8 stages) of the augmented state.

With one lane the numbers are XLA's per-kernel overhead (a step is a few hundred kernels);
with many, the arithmetic. `jaxclunk._jax.runtime` decides how the CPU client runs the
kernels; `JAXCLUNK_XLA_CPU_POOL=default` measures XLA's own thread pool for comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

import jax
import jax.numpy as jnp

import jaxclunk  # noqa: F401  (float64, runtime set-up)
from jaxclunk.solve import vector_field, vector_field_jacobian
from jaxclunk.solve.state import dynamics_part
from jaxclunk.scenario.crest import hill_crest
from jaxclunk.metrics.surrogates import SurrogateRates
from jaxclunk.solve.smoothed import augmented_field, smoothed_lash_force, smoothed_problem
from jaxclunk.metrics.simulation import simulate
from jaxclunk.solve.options import SolverOptions
from jaxclunk.metrics.surrogates import Surrogates


def state_in_the_rattle(scenario, t: float = 4.5):
    """The augmented state (dynamics and the accumulators so far) at t [s] (4.5 s of the crest)."""
    sim = simulate(scenario, ts=jax.numpy.array([t]))
    return jnp.asarray(sim.ys[0])


def pieces(scenario, extra, t: float = 4.5):
    term, solver, _, _, args = smoothed_problem(scenario, extra, SolverOptions())
    asm = args[1]  # the assembled model, built once per solve as in the solve itself
    n = scenario.model.n_dofs
    force = smoothed_lash_force(scenario, asm)
    t = jnp.asarray(t)

    def field(y):
        return vector_field(scenario, t, dynamics_part(n, y), force, assembled=asm)[0]

    def augmented(y):
        return augmented_field(scenario, extra, t, y, assembled=asm)

    def jacobian(y):
        jac, f_t = vector_field_jacobian(scenario, t, dynamics_part(n, y), force, assembled=asm)
        return jac[:, 0] + f_t

    def jacobian_full(y):  # every entry used: "jacobian" (one column) lets XLA drop most of the work
        jac, f_t = vector_field_jacobian(scenario, t, dynamics_part(n, y), force, assembled=asm)
        return jnp.sum(jac, axis=1) + f_t

    def factor(y):
        (inv, *_), f_t = solver.stage_matrix.factor(lambda t_, y_: term.vf(t_, y_, args), t, y, 1e5, args)
        return inv[:, 0]

    def step(y):
        return solver.step(term, t, t + 1e-6, y, args, None, False)[0]

    return {"vector_field": field, "augmented_field": augmented, "jacobian": jacobian,
            "jacobian_full": jacobian_full, "factor": factor, "step": step}


def time_piece(fn, y0, lanes: int, iterations: int) -> float:
    """µs per lane per call."""
    y = jnp.tile(y0, (lanes, 1))

    @jax.jit
    def loop(y):
        def body(i, y):
            out = jax.vmap(fn)(y)
            return y + 1e-30 * jnp.sum(out, axis=-1, keepdims=True)
        return jax.lax.fori_loop(0, iterations, body, y)

    loop(y).block_until_ready()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        loop(y).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    return best / iterations / lanes * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lanes", default="1,256")
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--out", default=None)
    ap.add_argument("--scenario", choices=("crest", "upshift"), default="crest",
                    help="upshift: the four-speed gearbox's 2->3 upshift at t = 0.3 s (inertia phase)")
    args = ap.parse_args(argv)
    lanes = [int(v) for v in args.lanes.split(",")]
    if any(n < 1 for n in lanes) or args.iterations < 1:
        ap.error("--lanes and --iterations must be positive")
    if args.scenario == "upshift":
        from jaxclunk.scenario.upshift import power_on_upshift

        scenario, t = power_on_upshift(), 0.3
    else:
        scenario, t = hill_crest(), 4.5
    extra = SurrogateRates(scenario, Surrogates())
    y0 = state_in_the_rattle(scenario, t)
    table = {}
    print(f"XLA CPU pool: {os.environ.get('JAXCLUNK_XLA_CPU_POOL', 'single')}; µs per lane per call")
    print(f"{'piece':18s}" + "".join(f"{n:>12d}" for n in lanes))
    for name, fn in pieces(scenario, extra, t).items():
        table[name] = {n: time_piece(fn, y0, n, args.iterations) for n in lanes}
        print(f"{name:18s}" + "".join(f"{table[name][n]:12.2f}" for n in lanes), flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"lanes": lanes, "us_per_lane_call": table,
                       "pool": os.environ.get("JAXCLUNK_XLA_CPU_POOL", "single")}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
