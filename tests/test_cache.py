"""The persistent compilation cache (jaxclunk._jax.cache): where it points, and that a solve's
program is written by one process and loaded by the next (no host callbacks in it)."""

import os
import subprocess
import sys

import pytest

from jaxclunk._jax import cache as _cache


@pytest.mark.parametrize(
    "env, expected",
    [
        ({"JAXCLUNK_CACHE_DIR": "off"}, None),
        ({"JAXCLUNK_CACHE_DIR": "/tmp/somewhere"}, "/tmp/somewhere"),
        ({"XDG_CACHE_HOME": "/tmp/xdg"}, "/tmp/xdg/jaxclunk/jax"),
    ],
)
def test_cache_directory(monkeypatch, env, expected):
    monkeypatch.delenv("JAXCLUNK_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    got = _cache.cache_directory()
    assert (None if got is None else str(got)) == expected


SCRIPT = """
import logging, jax
logging.basicConfig(level=logging.WARNING)
logging.getLogger("jax._src.compiler").setLevel(logging.DEBUG)
logging.getLogger("jax._src.compilation_cache").setLevel(logging.DEBUG)
from jaxclunk import simulate
from models import small_driveline
sim = simulate(small_driveline())
assert bool(sim.ok)
"""


def test_solve_program_persists_across_processes(tmp_path):
    """diffrax's check (t1 − t0)·dt0 ≥ 0 on traced times was a host callback, which JAX
    never caches; with the first step given to the controller instead
    (`FirstStepPIDController`) the solve is written by the first process and hit by the
    second. On the 3-inertia driveline: the same `simulate` program for another model,
    compiled in a fraction of the preset's time."""
    env = {**os.environ, "JAXCLUNK_CACHE_DIR": str(tmp_path),
           "PYTHONPATH": os.pathsep.join(filter(None, [os.path.dirname(__file__), os.environ.get("PYTHONPATH")]))}
    logs = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=600, env=env)
        assert proc.returncode == 0, proc.stderr[-2000:]
        logs.append(proc.stderr)
    assert "uses host callbacks" not in logs[0]
    assert "Writing jit_solve_surrogates to persistent compilation cache" in logs[0]
    assert "Persistent compilation cache hit for 'jit_solve_surrogates'" in logs[1]
