"""The benchmark's variants: the 1024-variant crest grid (lash, turbine drag, brake
release time), sub-grids of it by size, and the base scenario for a horizon. Shared by
batch.py, cvodes_user.py and workers.py (a leaf module: it imports none of them)."""

from __future__ import annotations

import math

import numpy as np

PARAMS = ("lash_transmission", "turbine_drag", "brake_release_time")
FULL_AXES = {
    "lash_transmission": np.linspace(1.0e-3, 3.0e-3, 8),
    "turbine_drag": np.linspace(0.5, 2.5, 8),
    "brake_release_time": np.linspace(4.30, 4.70, 16),
}
DEFAULT = {"lash_transmission": 2.0e-3, "turbine_drag": 2.0, "brake_release_time": 4.48}
def shift_for(t1: float) -> float:
    """How much earlier the manoeuvre runs for a horizon t1 < 5 s (0 for the full crest)."""
    return 0.0 if t1 >= 5.0 else 4.7 - t1


def base_scenario(t1: float):
    import jaxclunk  # noqa: F401
    from jaxclunk.scenario.crest import hill_crest
    from jaxclunk.scenario.parameters import set_parameters

    s = hill_crest(t1=t1)
    d = shift_for(t1)
    if d:
        s = set_parameters(s, {"throttle_tip_out_time": 4.0 - d, "brake_tap_time": 4.0 - d})
    return s


def axes_for(size: int, t1: float) -> dict:
    """The sub-grid of `size` variants (strided), release times moved by `shift_for`."""
    counts = [len(v) for v in FULL_AXES.values()]
    if size > math.prod(counts) or size & (size - 1):
        raise SystemExit(f"batch.py: sizes must be powers of two up to {math.prod(counts)}, got {size}")
    while math.prod(counts) > size:
        big = max(counts)
        i = max(k for k, c in enumerate(counts) if c == big)  # ties: the later axis
        counts[i] //= 2
    out = {}
    for (name, full), c in zip(FULL_AXES.items(), counts):
        if c == 1:
            idx = [int(np.argmin(np.abs(full - DEFAULT[name])))]
        else:
            idx = np.round(np.linspace(0, len(full) - 1, c)).astype(int)
        vals = np.asarray(full)[idx]
        if name == "brake_release_time":
            vals = vals - shift_for(t1)
        out[name] = vals
    return out


def sample_indices(n: int, k: int) -> list[int]:
    k = min(k, n)
    return sorted(set(np.round(np.linspace(0, n - 1, k)).astype(int).tolist()))
