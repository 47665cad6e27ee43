"""XLA's CPU runtime set up for programs made of many tiny kernels, with one rounding
per operation.

On x86-64, `cap_isa` (run on `import jaxclunk`) caps XLA's CPU code generation at AVX,
which has no fused multiply-add: with FMA, whether a·b + c is rounded once or twice
depends on the shape of the kernel's loop, so a variant's result would depend on its batch.

XLA's CPU client runs the kernels (thunks) of a compiled program on an intra-op thread
pool as wide as the CPUs the process may use, handing independent kernels to other
threads. jaxclunk's programs are loops of very small kernels (a Rodas5P step of the
crest is some hundreds of them, each a fraction of a microsecond of arithmetic), for
which the hand-over costs more than it saves: a solve run in order on the calling
thread takes less wall time, and less CPU time, than with the pool. Batches use several
cores through XLA host devices (`jaxclunk.sweeps.engine`) or worker processes
(`jaxclunk.sweeps.distributed`), not through the pool.

Only a process with one CPU device gets the narrow pool. With several host devices the
pool pays for itself (one lane, and a sweep over the devices, run faster with it than
without), so a process asked for more than one CPU device before the import
(`--xla_force_host_platform_device_count` in XLA_FLAGS, or `jax_num_cpu_devices`) keeps
XLA's pool.

XLA's CPU client sizes its thread pools, when it is created, as max(`PJRT_NPROC`, CPU
devices), where the environment variable `PJRT_NPROC` (then `NPROC`) stands in for the
number of CPUs the process may use. `install()` (run on `import jaxclunk`) sets
`PJRT_NPROC=1`: the pool has one thread per device, one for a single device, and the
process keeps all its CPUs. A client asked for n > 1 devices after the import
(`jax.config.update("jax_num_cpu_devices", n)`, as the command line does) thus gets n
threads, one per device. `install()` changes nothing when the client already exists (JAX
was used before jaxclunk was imported), when `PJRT_NPROC` or `NPROC` is set by the user,
or with `JAXCLUNK_XLA_CPU_POOL=default`. Child processes inherit the variable; beside it
`JAXCLUNK_PJRT_NPROC` records that jaxclunk set it, so that a jaxclunk child decides
anew (its own devices, its own `JAXCLUNK_XLA_CPU_POOL`). Measured on the 2-CPU
machine, a short crest solve: 12 threads and about 160 ms of CPU time with
`PJRT_NPROC=1`, 14 threads and 270-340 ms with XLA's pool.
"""

from __future__ import annotations

import os
import platform
import re

ENV = "JAXCLUNK_XLA_CPU_POOL"


ISA_ENV = "JAXCLUNK_XLA_CPU_ISA"


#: XLA's CPU client sizes its thread pools from this variable (module docstring).
POOL_ENV = "PJRT_NPROC"


#: Set beside `PJRT_NPROC` when jaxclunk set it, to the same value.
MARK_ENV = "JAXCLUNK_PJRT_NPROC"


#: XLA's CPU code generation is capped here on x86-64 unless the user chose a cap.
FMA_FREE_ISA = "AVX"


def requested_cpu_devices() -> int:
    """The number of CPU devices the client will be created with (1 unless asked)."""
    import jax

    n = int(getattr(jax.config, "jax_num_cpu_devices", -1) or -1)
    if n < 1:
        match = re.search(r"--xla_force_host_platform_device_count=(\d+)", os.environ.get("XLA_FLAGS", ""))
        n = int(match.group(1)) if match else 1
    return n


def client_started() -> bool:
    """Whether JAX has created its XLA clients. JAX refuses to change `jax_num_cpu_devices`
    once they exist (a RuntimeError from `jax.config.update`); before, the option is set to
    another value and back."""
    import jax

    current = jax.config.jax_num_cpu_devices
    try:
        jax.config.update("jax_num_cpu_devices", 2 if current == 1 else 1)
    except RuntimeError:
        return True
    jax.config.update("jax_num_cpu_devices", current)
    return False


def narrow_pool() -> bool:
    """Set `PJRT_NPROC=1` for the CPU client JAX will create (module docstring), unless
    `JAXCLUNK_XLA_CPU_POOL=default`, the user set `PJRT_NPROC` or `NPROC`, or more than
    one CPU device is asked for. A `PJRT_NPROC` that a jaxclunk parent process set is
    decided anew. True if the variable is set."""
    inherited = os.environ.get(MARK_ENV)
    if inherited is not None:
        del os.environ[MARK_ENV]
        if os.environ.get(POOL_ENV) == inherited:
            del os.environ[POOL_ENV]
    if os.environ.get(ENV, "single") == "default":
        return False
    if POOL_ENV in os.environ or "NPROC" in os.environ or requested_cpu_devices() > 1:
        return False
    os.environ[POOL_ENV] = os.environ[MARK_ENV] = "1"
    return True


def cap_isa() -> bool:
    """Cap XLA's CPU code generation at AVX (4-wide vectors, no fused multiply-add) on
    x86-64, unless `XLA_FLAGS` already holds an `--xla_cpu_max_isa` or
    `JAXCLUNK_XLA_CPU_ISA=native`. True if the cap was added.

    Why: with FMA (AVX2 and above) LLVM contracts a·b + c into one rounding where the
    vectorised loop of a kernel allows it, and whether it does depends on the shape the
    kernel runs over. A variant's arithmetic, and with it its accepted steps, then
    depends on the batch it is solved in. Without FMA every +, −, ×, ÷ is rounded once,
    in any loop shape: every layout gives the same bits, the same as SSE4.2 (2-wide)
    gives. The price is somewhat more time per step. It must be in `XLA_FLAGS`
    before the CPU client is created, as `install` is."""
    if os.environ.get(ISA_ENV, FMA_FREE_ISA).strip().lower() == "native":
        return False
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    if "--xla_cpu_max_isa" in flags:
        return False
    os.environ["XLA_FLAGS"] = f"{flags} --xla_cpu_max_isa={FMA_FREE_ISA}".strip()
    return True


def install() -> bool:
    """Make the CPU client, when JAX creates it, run kernels in order on the calling
    thread (`narrow_pool`), and cap its instruction set (`cap_isa`): both are read when
    the client is created, so neither is touched once it exists. True if `PJRT_NPROC=1`
    is set for it."""
    if client_started():
        return False
    cap_isa()
    return narrow_pool()


def rounds_products_twice() -> bool:
    """Whether the compiled a·b + c of the default device rounds twice (product, then sum),
    as IEEE arithmetic written out does: False where XLA fuses it into one FMA (an
    x86-64 cap that allows FMA, AArch64). A variant's bits are the same in every sweep
    layout only if True. Probes 4096 lanes of random float64 against numpy."""
    import jax
    import numpy as np

    rng = np.random.default_rng(0)
    a, b, c = (rng.standard_normal((4096, 3)) for _ in range(3))
    got = np.asarray(jax.jit(jax.vmap(lambda a, b, c: a * b + c))(a, b, c))
    return bool(np.array_equal(got, a * b + c))
