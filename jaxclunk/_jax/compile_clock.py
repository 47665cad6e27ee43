"""How long a call spent compiling: tracing, lowering and XLA compilation (or loading
the program from the persistent compilation cache), measured from JAX's own events.

JAX reports each trace (`/jax/core/compile/jaxpr_trace_duration`), lowering to MLIR
(`.../jaxpr_to_mlir_module_duration`) and backend compile (`.../backend_compile_duration`,
which spans `compile_or_get_cached`, so a persistent-cache hit counts its load time) as a
time span. `CompileClock` collects the spans recorded while it is open and reports the
length of their union [s] (nested traces of inner `jit`s are counted once). Whatever
else the call did (running the program, Python dispatch) is the rest of its wall time.
"""

from __future__ import annotations

import threading

import jax.monitoring

_EVENTS = frozenset(
    {
        "/jax/core/compile/jaxpr_trace_duration",
        "/jax/core/compile/jaxpr_to_mlir_module_duration",
        "/jax/core/compile/backend_compile_duration",
    }
)


class CompileClock:
    """Context manager: `seconds` is the time the calls made inside it spent compiling
    (union of JAX's compile-event spans recorded by this thread)."""

    def __init__(self):
        self.spans: list[tuple[float, float]] = []
        self._thread = threading.get_ident()

    def _listener(self, event, start, end, **_):
        if event in _EVENTS and threading.get_ident() == self._thread:
            self.spans.append((start, end))

    def __enter__(self):
        self._thread = threading.get_ident()
        jax.monitoring.register_event_time_span_listener(self._listener)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_time_span_listener(self._listener)
        return False

    @property
    def seconds(self) -> float:
        total, reach = 0.0, -float("inf")
        for start, end in sorted(self.spans):
            if end > reach:
                total += end - max(start, reach)
                reach = end
        return total
