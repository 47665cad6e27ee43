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
without), so a client asked for more than one CPU device (`jax_num_cpu_devices`, or
`--xla_force_host_platform_device_count` in XLA_FLAGS) keeps XLA's pool.

XLA sizes that pool from the process's CPU affinity when the CPU client is created.
`install()` (run on `import jaxclunk`) wraps JAX's CPU backend factory so that the client
is created with the affinity narrowed to one CPU, then gives every thread its original
mask back: the pool has one thread, and everything else keeps all CPUs. It changes
nothing when the client already exists (JAX was used before jaxclunk was imported), on
a platform without `sched_setaffinity`, on a one-CPU process, or for other backends (a
GPU client is created as before). `JAXCLUNK_XLA_CPU_POOL=default` leaves XLA's pool
alone. The hook uses JAX's backend registry (`jax._src.xla_bridge`), which is not public
API: if it is not there, nothing happens.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import re

ENV = "JAXCLUNK_XLA_CPU_POOL"


ISA_ENV = "JAXCLUNK_XLA_CPU_ISA"


#: XLA's CPU code generation is capped here on x86-64 unless the user chose a cap.
FMA_FREE_ISA = "AVX"


def _restore_affinity(mask) -> None:
    """Give every thread of this process the CPU mask `mask`."""
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), mask)
        except (OSError, ValueError):  # a thread that has exited meanwhile
            pass


def requested_cpu_devices() -> int:
    """The number of CPU devices the client will be created with (1 unless asked)."""
    import jax

    n = int(getattr(jax.config, "jax_num_cpu_devices", -1) or -1)
    if n < 1:
        match = re.search(r"--xla_force_host_platform_device_count=(\d+)", os.environ.get("XLA_FLAGS", ""))
        n = int(match.group(1)) if match else 1
    return n


def _single_thread_pool(factory):
    def create(*args, **kwargs):
        mask = os.sched_getaffinity(0)
        if len(mask) <= 1 or requested_cpu_devices() > 1:
            return factory(*args, **kwargs)
        os.sched_setaffinity(0, {min(mask)})
        try:
            return factory(*args, **kwargs)
        finally:
            _restore_affinity(mask)

    create.jaxclunk_single_thread_pool = True
    return create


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
    thread (module docstring), and cap its instruction set (`cap_isa`). True if the
    thread-pool hook is in place."""
    try:
        from jax._src import xla_bridge
    except ImportError:
        xla_bridge = None
    backends = getattr(xla_bridge, "_backends", None)
    if not backends:  # XLA reads its flags when the first client is created
        cap_isa()
    if os.environ.get(ENV, "single") == "default":
        return False
    if not (hasattr(os, "sched_setaffinity") and os.path.isdir("/proc/self/task")):
        return False
    if xla_bridge is None:
        return False
    factories = getattr(xla_bridge, "_backend_factories", None)
    if not isinstance(factories, dict) or "cpu" not in factories or backends:
        return False
    registration = factories["cpu"]
    if getattr(registration.factory, "jaxclunk_single_thread_pool", False):
        return True
    try:
        factories["cpu"] = dataclasses.replace(registration, factory=_single_thread_pool(registration.factory))
    except (TypeError, ValueError):
        return False
    return True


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
