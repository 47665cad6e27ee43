"""The two-device Rodas5P batch in which a lane used to stall (benchmarks/README.md, issue 10).

    python benchmarks/stalled_lane.py       # ~1 min idle

The 256 lowest-drag variants of batch.py's 1024-variant grid (lash 1-3 mm x drag 0.5, 0.786 x
release 4.30-4.70 s), as batch.py's first chunk, over two XLA host devices, with max_steps
60000 and the state saved every 5 ms after 4.3 s. Prints every lane that did not succeed.

Until 2026-12-15 (git 2748baa) lane 158 (lash 1.286 mm, drag 0.786, release 4.673 s) ended
max_steps_reached, 51,375 of 60,000 steps rejected, stuck at t = 4.75295 s (135.6 s for the
batch). The cause: one step's stages drove the final drive's first-onset accumulator N1 to
-147, its weight exp(-8 N1) overflowed, the candidate held inf, and diffrax's PID controller
scaled the (inf) error by max(|y0|, |y1|) = inf: inf/inf = NaN, a NaN step size, and every
later step of that lane was rejected. `jaxclunk.solver.FirstStepPIDController` now rejects a
non-finite candidate with its smallest factor (and ends a lane whose step no longer advances
t with dt_min_reached): no lane fails, 55.4 s.
"""

import os
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)
os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
import numpy as np
import jaxclunk, jax, jax.numpy as jnp
import equinox as eqx
from jaxclunk.scenario import hill_crest
from jaxclunk.batch import Variants, _in_axes, _mesh, _shard, batched_scenario
from jaxclunk.simulate import _solve, SurrogateRates
from jaxclunk.surrogates import Surrogates
from jaxclunk.solver import SolverOptions
v = Variants.grid({"lash_transmission": np.linspace(1e-3, 3e-3, 8), "turbine_drag": np.linspace(0.5, 2.5, 8)[:2],
                   "brake_release_time": np.linspace(4.3, 4.7, 16)})
order = np.argsort(v.values[:, 1], kind="stable")
vals = v.values[order]
names = v.names
base = hill_crest()
sc = _shard(batched_scenario(base, names, vals), names, _mesh(jax.devices()[:2]))
opts = SolverOptions(max_steps=60000)
ts = jnp.linspace(4.3, 5.0, 141)
@eqx.filter_jit
def run(sc):
    return jax.vmap(lambda s: _solve(s, SurrogateRates(s, Surrogates()), opts, ts), in_axes=(_in_axes(sc, names),))(sc)
t0 = time.perf_counter()
ys, res, ns, nr = run(sc)
ys = np.asarray(ys); res = np.asarray(res)
print(f"{time.perf_counter() - t0:.1f} s", flush=True)
for i in np.flatnonzero(res != 0):
    fin = np.isfinite(ys[i, :-1]).all(axis=1)
    last = np.flatnonzero(fin)[-1] if fin.any() else None
    print("lane", i, vals[i], "result", res[i], "steps", int(ns[i]), "rejected", int(nr[i]))
    print("  last finite save t =", float(ts[last]) if last is not None else None, "next save finite:", fin[last + 1] if last is not None and last + 1 < len(fin) else None)
    row = ys[i, last + 1] if last is not None and last + 1 < len(fin) else None
    print("  next save values (first 8):", None if row is None else row[:8])
