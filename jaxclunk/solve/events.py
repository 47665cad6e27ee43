"""What an event-driven solve returns (`jaxclunk.solve.reference`, `jaxclunk.solve.crossings`):
the located contact and friction transitions and the dense samples, and the padded sample
grids that let samples of many lengths share one compiled program.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.contact import GAP


@dataclasses.dataclass
class Transition:
    """One contact change: `t` [s], `mesh`, `before`/`after` modes, `velocity` ẋ [m/s]."""

    t: float
    mesh: str
    before: int
    after: int
    velocity: float

    @property
    def is_onset(self) -> bool:
        return self.before == GAP and self.after != GAP

    @property
    def is_separation(self) -> bool:
        return self.after == GAP


@dataclasses.dataclass
class FrictionHistory:
    """The exact friction law along an event-driven solve: element `names`, their `modes`
    at each dense sample (n_samples, n_friction) and every mode change (`transitions`, a
    `Transition` with the element's name and its slip speed [rad/s])."""

    names: tuple
    modes: np.ndarray
    transitions: list


@dataclasses.dataclass
class EventSolution:
    """Result of an event-driven solve: dense samples `ts`, `ys` (base state), the
    contact `modes` at each sample (n_samples, n_lash), every `transitions`, the diffrax
    `result` name of the last segment, `n_segments`, `n_steps`, and `law`."""

    ts: np.ndarray
    ys: np.ndarray
    modes: np.ndarray
    transitions: list
    mode_time: dict  # mesh -> {mode: total time [s]}
    result: str
    n_segments: int
    n_steps: int
    law: str
    mesh_names: tuple
    root_find_failures: int = 0
    surrogates: dict | None = None  # online metrics accumulated in the same solve (`jaxclunk.solve.crossings`)
    info: dict = dataclasses.field(default_factory=dict)  # method-specific diagnostics
    friction: FrictionHistory | None = None  # the exact friction law's modes and transitions

    @property
    def ok(self) -> bool:
        return self.result == "successful"


def sample_grid(t0: float, t1: float, sample_dt: float) -> np.ndarray:
    """The dense sample times [s]: t0, t0 + sample_dt, ... up to and including t1."""
    return np.arange(t0, t1 + 0.5 * sample_dt, sample_dt).clip(t0, t1)


def bucket_size(n: int) -> int:
    """The smallest size ≥ n of the form {4, 5, 6, 7}·2ᵏ (≥ 64). Array lengths are shapes
    of a compiled program: padded to these, lengths of one bucket run one program (few
    compiled shapes, at most 25 % padding)."""
    size = 64
    while size < n:
        size *= 2
    for quarter in (4, 5, 6, 7):
        if quarter * size // 8 >= n:
            return max(64, quarter * size // 8)
    return size


def padded(a: np.ndarray, size: int | None = None) -> np.ndarray:
    """`a` with its last row repeated up to `size` rows (default `bucket_size(len(a))`):
    padded sample times (4601 and 5001 samples: both 5120) run one compiled segment; the
    padding is sampled at the last time, and only by a segment that reaches it."""
    size = bucket_size(len(a)) if size is None else size
    return np.concatenate([a, np.repeat(a[-1:], size - a.shape[0], axis=0)])
