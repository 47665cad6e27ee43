"""Reproduce the lane that stalls in a two-device Rodas5P batch (benchmarks/README.md, issue 10).

    python benchmarks/stalled_lane.py       # ~2 min idle (11 min under load)

The 256 lowest-drag variants of batch.py's 1024-variant grid (lash 1-3 mm x drag 0.5, 0.786 x
release 4.30-4.70 s), as batch.py's first chunk, over two XLA host devices, with max_steps
60000 and the state saved every 5 ms after 4.3 s. Measured 2026-12-15 (git fee986f): lane 158
(lash 1.286 mm, drag 0.786, release 4.673 s) ends max_steps_reached with 51,375 of 60,000
steps rejected; its last finite save is t = 4.755 s. The same variant solved alone takes
14.9k steps. Uses jaxclunk.batch's private helpers to get the saved states.
"""

import os
import time
os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
import numpy as np
import jaxclunk, jax, jax.numpy as jnp
import equinox as eqx
from jaxclunk.scenario import hill_crest
from jaxclunk.batch import Variants, _in_axes, _shard, batched_scenario
from jaxclunk.simulate import _solve, SurrogateRates
from jaxclunk.surrogates import Surrogates
from jaxclunk.solver import SolverOptions
v = Variants.grid({"lash_transmission": np.linspace(1e-3, 3e-3, 8), "turbine_drag": np.linspace(0.5, 2.5, 8)[:2],
                   "brake_release_time": np.linspace(4.3, 4.7, 16)})
order = np.argsort(v.values[:, 1], kind="stable")
vals = v.values[order]
names = v.names
base = hill_crest()
sc = _shard(batched_scenario(base, names, vals), names, jax.devices()[:2])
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
