"""One variant, one answer: a variant's metrics, step counts and result codes do not
depend on how a sweep is cut (chunk size, position in its chunk, padding, devices, Dask
workers) and equal what `simulate` gives it alone, bit for bit (`jaxclunk.solve.lanewise`).

The horizons include the brake release, so the rattle (a chaotic phase that turns a
last-bit difference into tens of per cent of the totals) is in: bitwise equality of the
totals is the check, `assert_array_equal`, with no tolerance. The full check of the
issue (the crest to 4.6 s, chunks 1, 2, 3, 6 and 8, two devices, two workers) is slow; the
default run checks the same on the short crest (release at 0.78 s, t1 = 1.0 s), but for
padding and the workers.
"""

import subprocess
import sys

import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.sweeps.variants import Variants
from jaxclunk.sweeps.engine import sweep
from jaxclunk._jax.runtime import rounds_products_twice
from jaxclunk.solve.lanewise import audit
from jaxclunk.scenario.crest import hill_crest, short_hill_crest
from jaxclunk.scenario.parameters import set_parameters
from jaxclunk.metrics.simulation import simulate, solve_surrogates
from jaxclunk.solve.options import SolverOptions
from jaxclunk.metrics.surrogates import Surrogates
from jaxclunk.sweeps.io import load_sweep as load

#: The guarantee is for arithmetic that rounds a·b + c twice (jaxclunk's default on x86-64):
#: where the user's XLA_FLAGS allow FMA, XLA contracts by the kernel's loop shape and a
#: variant's last bits follow its batch (documented, not promised); the audit tests hold anyway.
needs_twice_rounded = pytest.mark.skipif(not rounds_products_twice(),
                                         reason="a·b + c is fused here (FMA allowed): layout-free bits not promised")

GRID = {"lash_transmission": (1.5e-3, 2.5e-3, 3), "turbine_drag": (0.5, 2.0, 2)}
#: The CLI's spelling of the short crest (`short_hill_crest(t1=1.0)`) and of GRID.
SHORT_CLI = ["--t1", "1.0", "--set", "throttle_tip_out_time=0.3", "--set", "brake_tap_time=0.3",
             "--set", "brake_release_time=0.78"]
GRID_CLI = ["--grid", "lash_transmission=0.0015:0.0025:3", "--grid", "turbine_drag=0.5:2:2"]


def alone(base, variants):
    """Each variant solved by `simulate`, as a sweep's arrays."""
    sims = [simulate(set_parameters(base, dict(zip(variants.names, row)))) for row in variants.values]
    metrics = {k: np.array([float(s.surrogates[k]) for s in sims]) for k in sims[0].surrogates}
    return metrics, np.array([int(s.n_steps) for s in sims]), np.array([int(s.result) for s in sims])


def assert_same(result, reference):
    metrics, steps, codes = reference
    np.testing.assert_array_equal(result.n_steps, steps)
    np.testing.assert_array_equal(result.result, codes)
    assert set(result.metrics) == set(metrics)
    for name, values in metrics.items():
        np.testing.assert_array_equal(result.metrics[name], values, err_msg=name)


def cli_sweep(tmp_path, *argv):
    nc = tmp_path / "out.nc"
    proc = subprocess.run([sys.executable, "-m", "jaxclunk", "sweep", *argv, "--quiet", "--out", str(nc)],
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return load(nc), proc.stdout


def check_layouts(base, cli_horizon, chunks, tmp_path, workers=True):
    variants = Variants.linspace(GRID)
    reference = alone(base, variants)
    assert np.all(reference[2] == 0)
    for chunk in chunks:
        assert_same(sweep(base, variants, chunk=chunk, pad=chunk > len(variants)), reference)
    # the CLI's chunks give each device, and each worker, 3 lanes, as the in-process chunks
    # of 3: no program of another lane count to compile
    two, out = cli_sweep(tmp_path, *GRID_CLI, *cli_horizon, "--chunk", "6", "--devices", "2")
    assert "on 2 device(s)" in out
    assert_same(two, reference)
    if workers:
        on_workers, out = cli_sweep(tmp_path, *GRID_CLI, *cli_horizon, "--chunk", "3", "--workers", "2")
        assert "on 2 worker process(es)" in out
        assert_same(on_workers, reference)
    return reference


@needs_twice_rounded
def test_short_crest_same_answer_in_every_layout(tmp_path):
    """Short crest through its rattle: chunks of 1 (the unbatched program) and 3 in
    process, 6 over two devices: every metric and step count of every variant is the one
    `simulate` gives it alone. Left to the slow test below, each 20-45 s: padding (a
    padded lane alone equals it in a batch: tests/test_batch.py) and Dask workers (they
    run the in-process program on unpickled inputs; that they give its bits is checked by
    tests/test_distributed.py before the rattle, where an input one ulp off would still
    show in the last bits)."""
    metrics, _, _ = check_layouts(short_hill_crest(t1=1.0), SHORT_CLI, (1, 3), tmp_path, workers=False)
    assert np.all(metrics["transmission.onsets"] > 1)  # the rattle is in


@pytest.mark.slow
@needs_twice_rounded
def test_crest_same_answer_in_every_layout(tmp_path):
    """The issue's acceptance: the 6-variant grid on the crest to 4.6 s as chunks of 1, 2,
    3, 6 and 8 (padded), over two devices and on two workers, and each variant alone."""
    metrics, _, _ = check_layouts(hill_crest(t1=4.6), ["--t1", "4.6"], (1, 2, 3, 6, 8), tmp_path)
    assert np.all(metrics["transmission.onsets"] > 1)


def test_the_solve_has_no_batch_dependent_arithmetic():
    """The program of one smoothed solve holds none of the operations whose result XLA's
    CPU kernels round by the batch around a lane (contractions, float reductions, atan,
    divisions by a broadcast value: `jaxclunk.solve.lanewise.audit`). Structural, so it holds on
    any CPU and catches a new element or metric that brings one in."""
    import equinox as eqx

    dynamic, static = eqx.partition((short_hill_crest(t1=0.01), Surrogates(), SolverOptions()), eqx.is_array)
    assert audit(lambda d: solve_surrogates(*eqx.combine(d, static)), dynamic) == []


def test_audit_finds_what_a_batch_rounds_otherwise():
    """The audit flags a matrix product, a float sum, atan and a division by a broadcast
    scalar, and passes their lane-wise forms."""
    import jax.numpy as jnp

    from jaxclunk.solve import lanewise

    a, x, s = jnp.ones((3, 3)), jnp.ones(3), jnp.asarray(2.0)
    found = audit(lambda a, x, s: (a @ x, jnp.sum(x), jnp.arctan(x), x / s), a, x, s)
    assert [f.split(" at ")[0] for f in found] == ["dot_general", "reduce_sum", "atan", "div by a broadcast"]
    assert audit(lambda a, x, s: (lanewise.matvec(a, x), lanewise.total(x), x * (1.0 / s)), a, x, s) == []
    np.testing.assert_array_equal(lanewise.matvec(a, x), a @ x)  # exact for these small integers
    np.testing.assert_allclose(lanewise.solve(jnp.array([[0.0, 2.0], [3.0, 1.0]]), jnp.array([4.0, 5.0])),
                               [1.0, 2.0], rtol=1e-15)  # needs the row swap: a₀₀ = 0
