"""Input validation shared by every public constructor and function.

Checks run on concrete values only: a value that is a JAX tracer (inside `jit`, `vmap`
or `grad`) cannot be inspected and is let through, so validation happens where the
user builds a model or scenario, before anything is traced or solved. Values carrying
a batch axis are checked element-wise.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import jax
import numpy as np


def is_concrete(value) -> bool:
    """True when `value` holds numbers we can look at (not a tracer)."""
    leaves = jax.tree_util.tree_leaves(value)
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in leaves)


def _as_array(what: str, value) -> np.ndarray | None:
    if not is_concrete(value):
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r}") from None
    return arr


def check_finite(what: str, value) -> None:
    arr = _as_array(what, value)
    if arr is not None and not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {_show(arr)}")


def check_positive(what: str, value) -> None:
    """value > 0 and finite."""
    arr = _as_array(what, value)
    if arr is None:
        return
    if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(f"{what} must be positive and finite, got {_show(arr)}")


def check_nonnegative(what: str, value) -> None:
    """value >= 0 and finite."""
    arr = _as_array(what, value)
    if arr is None:
        return
    if not np.all(np.isfinite(arr)) or not np.all(arr >= 0):
        raise ValueError(f"{what} must be non-negative and finite, got {_show(arr)}")


def check_sorted(what: str, times, *, axis: int = -1) -> None:
    """Knot times: finite, >= 0 and non-decreasing along `axis` (batch axes allowed)."""
    arr = _as_array(what, times)
    if arr is None:
        return
    if arr.ndim == 0 or arr.shape[axis] < 1:
        raise ValueError(f"{what} must be a non-empty 1-D sequence of times, got {_show(arr)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {_show(arr)}")
    if np.any(arr < 0):
        raise ValueError(f"{what} must not be negative, got {_show(arr)}")
    if np.any(np.diff(arr, axis=axis) < 0):
        raise ValueError(f"{what} must be sorted in time (non-decreasing), got {_show(arr)}")


def _show(arr: np.ndarray) -> str:
    if arr.ndim == 0:
        return repr(float(arr))
    flat = arr.ravel()
    text = np.array2string(flat[:8], precision=6, separator=", ")
    return text if flat.size <= 8 else text[:-1] + ", ...]"


def check_bounds(what: str, bounds: dict) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """{name: (low, high)} with finite low < high → (names, lows, highs)."""
    if not bounds:
        raise ValueError(f"{what}: at least one bounded parameter is required")
    names, low, high = tuple(bounds), [], []
    for name in names:
        try:
            lo, hi = (float(v) for v in bounds[name])
        except (TypeError, ValueError):
            raise ValueError(f"{what} {name}: bounds must be a pair (LOW, HIGH), got {bounds[name]!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo >= hi:
            raise ValueError(f"{what} {name}: LOW ({lo}) must be below HIGH ({hi}), both finite")
        low.append(lo)
        high.append(hi)
    return names, np.asarray(low), np.asarray(high)


def check_writable(what: str, path, *, directory: bool = False) -> Path:
    """`path` as a `Path`, if output can be written there: a file (or a Zarr store, a
    directory ending in ".zarr", written whole beside it) at `path`, or with `directory`
    files inside the directory `path` (a figure folder).
    Missing parent directories are created, as the writers would create them, and a probe
    file is written and removed; ValueError naming `what` and the path otherwise (so that
    an output that cannot be written fails before anything is solved)."""
    path = Path(path)
    if not directory and path.is_dir() and path.suffix != ".zarr":
        raise ValueError(f"{what} {path}: is a directory, a file path is expected")
    if directory and path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path}: is a file, a directory is expected")
    target = path if directory else path.parent
    try:
        target.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=target, prefix=".jaxclunk-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot be written there ({exc.strerror or exc})") from None
    return path


def as_float_array(value):
    """A converter for numeric settings of `equinox.Module`s: a float64 array, so that the
    setting is traced rather than compiled in (programs compiled for one value run any
    other, and a sweep can give each lane its own copy). A JAX array (or tracer) stays a
    JAX array; anything else becomes a NumPy array, so that building a default setting
    (at import, say) starts no XLA backend. What cannot be converted is passed on for
    `__check_init__` to reject by name."""
    import jax.numpy as jnp

    try:
        if isinstance(value, jax.Array):
            return jnp.asarray(value, dtype=float)
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return value
