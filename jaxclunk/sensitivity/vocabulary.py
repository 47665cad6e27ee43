"""The vocabulary of a sensitivity request: which parameters may be differentiated, which
metrics, and the checks that name a bad request before anything is solved.
"""

from __future__ import annotations

import numpy as np

from ..metrics.names import metric_names
from ..scenario.parameters import get_parameter, leaf_positions, scalar_parameters
from ..scenario.scenario import Scenario

MODES = ("reverse", "forward")


#: Scenario attributes a user may ask about that have no derivative: structure, not value.
NON_DIFFERENTIABLE = {
    "t0": "the start of the horizon fixes the initial state rule, not a model value",
    "t1": "the horizon decides which events are inside the metric window",
    "engine_node": "a node name (structure)",
    "brake_nodes": "node names (structure)",
    "wheel_node": "a node name (structure)",
    "solver": "a solver choice, not a value",
}


def default_parameters(scenario: Scenario, *, nonzero: bool = False) -> tuple[str, ...]:
    """Every scalar parameter the CLI's `--set` accepts for `scenario`, each leaf once
    (`jaxclunk.scenario.parameters.scalar_parameters`). `nonzero`: leave out those that
    are 0 at the scenario's point, where a relative jitter is none."""
    out = scalar_parameters(scenario)
    if nonzero:
        out = tuple(name for name in out if float(get_parameter(scenario, name)) != 0.0)
    return out


def check_request(scenario: Scenario, metric, parameters, surrogates=None) -> tuple[tuple[str, ...], np.ndarray]:
    """Validate a gradient request before anything is traced: the metric (a name or a
    sequence of names) is a surrogate, every parameter is a known, scalar,
    differentiable parameter, listed once. Returns (names, values at the scenario's point)."""
    known = metric_names(scenario, surrogates)
    for m in metrics_arg(metric)[0]:
        if m not in known:
            raise ValueError(f"sensitivity: unknown metric {m!r}; differentiable metrics: {', '.join(known)}")
    names = (parameters,) if isinstance(parameters, str) else tuple(parameters)
    if not names:
        raise ValueError("sensitivity: no parameters given")
    if len(set(names)) != len(names):
        raise ValueError(f"sensitivity: a parameter is listed twice in {names}")
    values = []
    for name in names:
        if name in NON_DIFFERENTIABLE:
            raise ValueError(f"sensitivity: parameter {name!r} is not differentiable: {NON_DIFFERENTIABLE[name]}")
        value = get_parameter(scenario, name)  # unknown names raise with the valid list
        if np.ndim(value) != 0:
            raise ValueError(f"sensitivity: parameter {name!r} is not a scalar (shape {np.shape(value)})")
        values.append(float(value))
    leaves = {}
    for name, leaf in zip(names, leaf_positions(scenario, names)):
        if leaf in leaves:
            raise ValueError(f"sensitivity: {name!r} and {leaves[leaf]!r} are the same parameter")
        leaves[leaf] = name
    return names, np.asarray(values)


def check_chunk(chunk) -> None:
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"sensitivity: chunk size must be a positive integer, got {chunk!r}")


def one_metric(metric) -> str:
    if not isinstance(metric, str):
        raise ValueError(f"sensitivity: one metric name is expected here, got {metric!r}")
    return metric


def computed_metrics(scenario, metrics, mode, surrogates) -> tuple[str, ...]:
    """Forward mode costs the same for any number of outputs: it computes every metric
    (one compiled program serves them all); reverse mode only those asked for."""
    return metric_names(scenario, surrogates) if mode == "forward" else tuple(metrics)


def metrics_arg(metric) -> tuple[tuple[str, ...], bool]:
    single = isinstance(metric, str)
    metrics = (metric,) if single else tuple(metric)
    if not metrics:
        raise ValueError("sensitivity: no metric given")
    return metrics, single
