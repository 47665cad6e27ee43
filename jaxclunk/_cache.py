"""JAX's persistent compilation cache, switched on for jaxclunk's programs.

A crest solve compiles for ~30 s; with the cache a second process that runs the same
program (same shapes, solver and scenario structure: parameter values and tolerances
are traced, so they do not matter) loads it from disk in a second or two. The
directory is `$JAXCLUNK_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxclunk/jax` (default
`~/.cache/jaxclunk/jax`); `JAXCLUNK_CACHE_DIR=off` leaves the cache alone, and a cache
directory the user has set for JAX already is kept. Sweeps on several workers that
share a file system share the directory. Entries are keyed by the program, so a new
version of jaxclunk writes new ones beside the old (a crest solve's program is 0.5–5 MB;
this session's work left 32 MB): delete the directory to reclaim the space. (JAX's size
cap, `jax_compilation_cache_max_size`, needs the `filelock` package; without it setting
the cap switches the cache off.)"""

from __future__ import annotations

import contextlib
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


@contextlib.contextmanager
def cacheable_checks():
    """Trace with equinox's runtime checks (`eqx.error_if`) lowered as NaN-producing
    selects instead of host callbacks, inside this block only.

    JAX does not write a program that contains a host callback to the persistent cache
    ("uses host callbacks"), and `diffrax.diffeqsolve` adds one whenever t0, t1 are traced
    (its check (t1 − t0)·dt0 ≥ 0). jaxclunk validates t1 > t0 and dt0 > 0 before it
    traces, so that check cannot fire; with it as a select the solve programs are cached.
    This is equinox's `EQX_ON_ERROR=nan`, set for jaxclunk's own traces and restored after,
    so the user's other equinox code keeps raising. (It sets `equinox._errors.EQX_ON_ERROR`,
    which equinox reads when a check is traced; should that name go, nothing is changed
    and the programs are simply not cached.)"""
    try:
        from equinox import _errors
    except ImportError:  # pragma: no cover
        yield
        return
    if not hasattr(_errors, "EQX_ON_ERROR"):  # pragma: no cover
        yield
        return
    previous = _errors.EQX_ON_ERROR
    _errors.EQX_ON_ERROR = "nan"
    try:
        yield
    finally:
        _errors.EQX_ON_ERROR = previous
