"""A persistent cache of traced programs (`jax.export`), for one-shot top-level solves.

JAX's compilation cache (`jaxclunk._jax.cache`) keeps compiled executables, but finding one
takes the program first: tracing a crest solve (diffrax's loop around an 8-stage
Rosenbrock step of the augmented field) costs seconds in every process, more than the
solve itself. `cached_program(fn)` wraps a jit-compiled function of pytrees (an
`equinox.filter_jit` function returning a tuple of arrays): the first call for a given
key traces it with `jax.export` and stores the serialized program in
`program_directory()`; a later process deserializes it (milliseconds) and calls it, and
the compilation cache supplies the executable.

The key hashes the function's qualified name, jaxclunk's source files, the versions of
the JAX stack, the x64 flag and `EQX_ON_ERROR`, the arguments' tree structure with every
non-array leaf (its repr; a function by its qualified name) and every array's shape and
dtype: non-array leaves are compiled in, as by `equinox.filter_jit`. Called with
tracers (inside jit, vmap or grad), with the cache off, or where the program cannot be
exported or JAX's serialization is missing (it needs the `flatbuffers` package), the
function runs as it is. Each source change writes new entries beside the old: delete the
directory to reclaim the space.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import tempfile
from pathlib import Path

import equinox as eqx
import jax

from .cache import cache_directory

_PACKAGES = ("jax", "jaxlib", "diffrax", "equinox", "optimistix", "lineax")


_loaded: dict = {}  # key -> jax.export.Exported, per process


def program_directory() -> Path | None:
    """Where exported programs are kept: `<compilation cache directory>-exported`
    (None when the cache is off)."""
    path = cache_directory()
    return None if path is None else path.with_name(path.name + "-exported")


@functools.cache
def _environment() -> bytes:
    h = hashlib.sha256()
    root = Path(__file__).parent
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    for name in _PACKAGES:
        try:
            h.update(f"{name}={importlib.metadata.version(name)}".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{name}=none".encode())
    h.update(f"x64={jax.config.jax_enable_x64} eqx={os.environ.get('EQX_ON_ERROR', '')}".encode())
    h.update(jax.default_backend().encode())
    return h.digest()


def _describe(leaf) -> str:
    if isinstance(leaf, jax.Array) or eqx.is_array(leaf):
        return f"array{leaf.shape}{leaf.dtype}{getattr(leaf, 'weak_type', False)}"
    if callable(leaf) and hasattr(leaf, "__qualname__"):
        return f"{getattr(leaf, '__module__', '')}.{leaf.__qualname__}"
    return repr(leaf)


def _key(fn, args) -> str:
    leaves, treedef = jax.tree.flatten(args)
    h = hashlib.sha256(_environment())
    h.update(f"{fn.__module__}.{fn.__qualname__}".encode())
    h.update(str(treedef).encode())
    for leaf in leaves:
        h.update(_describe(leaf).encode())
    return h.hexdigest()[:32]


def _load_or_export(key: str, fn, args, arrays, static):
    path = program_directory() / f"{key}.jaxexport"
    try:
        exported = jax.export.deserialize(bytearray(path.read_bytes()))
    except (OSError, ValueError, TypeError, ImportError):
        exported = None
    if exported is None:
        treedef = jax.tree.structure(arrays)

        def flat(*leaves):
            return fn(*eqx.combine(jax.tree.unflatten(treedef, leaves), static))

        exported = jax.export.export(jax.jit(flat))(*jax.tree.leaves(arrays))
        try:
            data = exported.serialize()
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as tmp:
                tmp.write(data)
            os.chmod(tmp.name, 0o644)
            os.replace(tmp.name, path)  # atomic: concurrent processes never see a part
        except (OSError, ImportError):
            pass  # no serialization here: keep the program for this process only
    return exported


def cached_program(fn):
    """`fn(*args)` through the cache of exported programs (module docstring)."""

    @functools.wraps(fn)
    def wrapper(*args):
        arrays, static = eqx.partition(args, eqx.is_array)
        leaves = jax.tree.leaves(arrays)
        if program_directory() is None or any(isinstance(x, jax.core.Tracer) for x in leaves):
            return fn(*args)
        key = _key(fn, args)
        if key not in _loaded:
            try:
                _loaded[key] = _load_or_export(key, fn, args, arrays, static)
            except Exception:  # not exportable (e.g. a host callback): run it as it is
                _loaded[key] = None
        exported = _loaded[key]
        return fn(*args) if exported is None else exported.call(*leaves)

    return wrapper
