"""JAX's persistent compilation cache, switched on for jaxclunk's programs.

Compiling a crest solve cold (tracing and XLA) takes far longer than loading it: with
the cache a second process that runs the same program (same shapes, solver and scenario
structure: parameter values and tolerances are traced, so they do not matter) loads it
from disk. The directory is `$JAXCLUNK_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxclunk/jax` (default
`~/.cache/jaxclunk/jax`); `JAXCLUNK_CACHE_DIR=off` leaves the cache alone, and a cache
directory the user has set for JAX already is kept. Sweeps on several workers that
share a file system share the directory. Entries are keyed by the program, so a new
version of jaxclunk writes new ones beside the old (a crest solve's program takes a few
MB): delete the directory to reclaim the space. JAX does not
cache a program with a host callback; the solves avoid diffrax's one on traced times
(`jaxclunk.solve.options.FirstStepPIDController`), dense output at `ts` still has them. (JAX's size
cap, `jax_compilation_cache_max_size`, needs the `filelock` package; without it setting
the cap switches the cache off.)"""

from __future__ import annotations

import os
from pathlib import Path

import jax


def cache_directory() -> Path | None:
    """The directory jaxclunk gives JAX's compilation cache (None: switched off)."""
    value = os.environ.get("JAXCLUNK_CACHE_DIR")
    if value is not None:
        return None if value.strip().lower() in ("", "0", "off", "none") else Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "jaxclunk" / "jax"


def enable_compilation_cache() -> Path | None:
    """Point JAX's persistent compilation cache at `cache_directory()` unless JAX has one
    configured already; returns the directory in use (None if none)."""
    current = jax.config.jax_compilation_cache_dir
    if current:
        return Path(current)
    path = cache_directory()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:  # read-only home: run without a cache rather than fail
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    return path
