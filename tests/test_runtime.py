"""`jaxclunk._jax.runtime`: the CPU client runs a program's kernels on the calling thread
(`PJRT_NPROC=1` set on import, unless the user chose otherwise), and the process keeps
every CPU."""

import os
import platform
import subprocess
import sys

import pytest

SCRIPT = r"""
import os
mask = os.sched_getaffinity(0)
import jaxclunk, jax, jax.numpy as jnp
print("pool", os.environ.get("PJRT_NPROC", "unset"))
jax.devices()
masks = {os.sched_getaffinity(int(t)) == mask for t in os.listdir("/proc/self/task")}
print("masks_kept", masks == {True})
print("y", float(jax.jit(lambda x: jnp.sum(jnp.sin(x)))(jnp.linspace(0.0, 1.0, 8))))
names = [open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task")]
print("threads", sum(not n.startswith("llvm-worker") for n in names))  # compile threads come as needed
"""

#: Variables a run inherits from this process, where importing jaxclunk may have set them.
INHERITED = ("PJRT_NPROC", "JAXCLUNK_PJRT_NPROC")


def _run(env_extra, script=SCRIPT, drop=()):
    """`script` in a fresh Python with `env_extra` added to (and `drop` removed from) the
    environment; its "key value" lines as a dict."""
    env = {**{k: v for k, v in os.environ.items() if k not in drop}, **env_extra}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return dict(line.split() for line in proc.stdout.splitlines() if line.count(" ") == 1)


needs_two_cpus = pytest.mark.skipif(not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
                                    reason="needs a Linux process allowed on at least 2 CPUs")


@needs_two_cpus
def test_kernels_run_on_the_calling_thread_and_every_thread_keeps_all_cpus():
    """Both runs inherit this process's environment, where `import jaxclunk` may have set
    PJRT_NPROC=1 (and its mark): the child decides anew, so the opted-out run gets XLA's pool."""
    out = _run({})
    assert out["pool"] == "1"
    assert out["masks_kept"] == "True"
    off = _run({"JAXCLUNK_XLA_CPU_POOL": "default"})
    assert off["pool"] == "unset"
    assert off["masks_kept"] == "True"
    assert out["y"] == off["y"]
    # XLA's thread pool was created one thread wide: fewer threads than with its own pool
    assert int(out["threads"]) < int(off["threads"])
    # a value of the user's (not jaxclunk's: the mark is inherited, the value differs) is kept
    assert _run({"PJRT_NPROC": "2"})["pool"] == "2"
    assert _run({"NPROC": "2"}, drop=INHERITED)["pool"] == "unset"


@needs_two_cpus
def test_a_client_with_two_cpu_devices_keeps_xlas_pool():
    """Two host devices ran slower with the narrow pool (`jaxclunk._jax.runtime`): left alone."""
    flags = {"XLA_FLAGS": (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()}
    two = _run(flags)
    two_default = _run({**flags, "JAXCLUNK_XLA_CPU_POOL": "default"})
    assert two["pool"] == "unset" and two["masks_kept"] == "True"
    assert int(two["threads"]) == int(two_default["threads"])


STARTED_SCRIPT = r"""
import os
import jax
jax.devices()
import jaxclunk
from jaxclunk._jax.runtime import client_started
print("pool", os.environ.get("PJRT_NPROC", "unset"))
print("flags", repr(os.environ.get("XLA_FLAGS", "")).replace(" ", "_"))
print("started", client_started())
"""


def test_a_client_created_before_the_import_is_left_alone():
    """JAX used before `import jaxclunk`: neither variable is touched (they are read only when
    the client is created, and XLA_FLAGS is part of JAX's cache key)."""
    out = _run({}, STARTED_SCRIPT, drop=INHERITED + ("XLA_FLAGS", "JAXCLUNK_XLA_CPU_ISA"))
    assert out == {"pool": "unset", "flags": "''", "started": "True"}


CAP_SCRIPT = r"""
import os
import jaxclunk
from jaxclunk._jax.runtime import rounds_products_twice
print("flags", repr(os.environ.get("XLA_FLAGS", "")).replace(" ", "_"))
print("twice_rounded", rounds_products_twice())
"""


def _run_cap(env_extra):
    return _run(env_extra, CAP_SCRIPT, drop=("XLA_FLAGS", "JAXCLUNK_XLA_CPU_ISA"))


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="the cap is for x86-64")
def test_cpu_code_generation_is_capped_at_avx_without_fma():
    """Importing jaxclunk adds --xla_cpu_max_isa=AVX to XLA_FLAGS unless the user set a cap
    or JAXCLUNK_XLA_CPU_ISA=native; under it a·b + c is rounded twice, as numpy rounds it,
    in every lane of a batch (exactly: the check is bitwise)."""
    default = _run_cap({})
    assert "--xla_cpu_max_isa=AVX" in default["flags"] and default["twice_rounded"] == "True"
    own = _run_cap({"XLA_FLAGS": "--xla_cpu_max_isa=SSE4_2"})
    assert own["flags"] == "'--xla_cpu_max_isa=SSE4_2'" and own["twice_rounded"] == "True"
    native = _run_cap({"JAXCLUNK_XLA_CPU_ISA": "native"})
    assert "max_isa" not in native["flags"]
