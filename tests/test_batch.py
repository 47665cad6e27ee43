"""Batch sweeps: batching changes nothing but speed; bad input and failed members are
reported per variant."""

import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.batch import Variants, sweep
from jaxclunk.scenario import hill_crest, set_parameters
from jaxclunk.solver import SolverOptions, result_code


@pytest.fixture(scope="module")
def short_crest():
    """The crest manoeuvre moved to the first second (tip-out 0.3 s, release 0.78 s)."""
    return set_parameters(
        hill_crest(t1=1.0),
        {"throttle_tip_out_time": 0.3, "brake_tap_time": 0.3, "brake_release_time": 0.78},
    )


@pytest.fixture(scope="module")
def grid():
    return Variants.grid({"lash_transmission": [1.5e-3, 2.5e-3], "turbine_drag": [1.5, 2.5]})


@pytest.fixture(scope="module")
def batched(short_crest, grid):
    return sweep(short_crest, grid, chunk=4)


def test_grid_layout(grid):
    assert grid.grid_shape == (2, 2)
    assert grid.values.shape == (4, 2)
    np.testing.assert_allclose(grid.values[1], [1.5e-3, 2.5])  # C order: last axis fastest


def test_batched_equals_one_by_one(short_crest, grid, batched):
    """Each variant solved alone (the same compiled chunk, padded with copies of itself)
    gives the metrics it gets inside the batch, to 1e-9 relative: the other variants of
    a batch change nothing."""
    assert batched.ok.all(), batched.failures()
    for i in range(len(grid)):
        alone = sweep(short_crest, Variants(grid.names, grid.values[i : i + 1]), chunk=4, pad=True)
        assert alone.ok.all()
        for name, values in batched.metrics.items():
            np.testing.assert_allclose(alone.metrics[name][0], values[i], rtol=1e-9, atol=1e-300, err_msg=name)
        assert alone.n_steps[0] == batched.n_steps[i]


def test_metric_grid_shape_and_physics(batched):
    """Larger lash means more time in clearance for the transmission mesh at either drag."""
    tic = batched.metric_grid("transmission.time_in_clearance")
    assert tic.shape == (2, 2)
    assert np.all(np.isfinite(tic))
    assert np.all(tic[1] > tic[0])


def test_failed_member_is_flagged_not_crashing(short_crest):
    """max_steps too small for the rattling low-drag member only: it fails, the others finish."""
    v = Variants(("turbine_drag",), [[2.0], [0.3]])
    probe = sweep(short_crest, v, chunk=2)
    limit = int((probe.n_steps[0] + probe.n_steps[1]) // 2)
    assert probe.n_steps[1] > probe.n_steps[0]
    res = sweep(short_crest, v, chunk=2, options=SolverOptions(max_steps=limit))
    assert res.ok[0] and not res.ok[1]
    assert res.result[1] == result_code("max_steps_reached")
    assert np.isnan(res.metrics["transmission.impact_energy"][1])
    assert np.isfinite(res.metrics["transmission.impact_energy"][0])
    assert res.failures()[0]["result"] == "max_steps_reached"


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: Variants.linspace({"turbine_drag": (0.5, 2.0, 0)}), "N must be at least 1"),
        (lambda: Variants.linspace({"turbine_drag": (2.0, 0.5, 3)}), "STOP"),
        (lambda: Variants.sample({"turbine_drag": (2.0, 0.5)}, 8), "LOW"),
        (lambda: Variants.sample({"turbine_drag": (0.5, 2.0)}, 8, method="grid"), "method"),
        (lambda: Variants(("turbine_drag",), np.zeros((0, 1))), "at least one variant"),
    ],
)
def test_bad_variants(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_bad_sweep_arguments(short_crest):
    v = Variants(("turbine_drag",), [[1.0]])
    with pytest.raises(ValueError, match="chunk size"):
        sweep(short_crest, v, chunk=0)
    with pytest.raises(ValueError, match="unknown scenario parameter 'no_such'"):
        sweep(short_crest, Variants(("no_such",), [[1.0]]))
    # knot order is validated per variant, before anything is solved
    bad = Variants(("brake_release_time",), [[0.9], [0.35]])
    with pytest.raises(ValueError, match="brake: knot times"):
        sweep(short_crest, bad)


def test_samples_within_bounds():
    for method in ("sobol", "lhs", "random"):
        v = Variants.sample({"turbine_drag": (0.5, 2.0), "lash_final_drive": (3e-3, 5e-3)}, 16, method)
        assert v.values.shape == (16, 2)
        assert np.all((v.values[:, 0] >= 0.5) & (v.values[:, 0] <= 2.0))
        assert np.all((v.values[:, 1] >= 3e-3) & (v.values[:, 1] <= 5e-3))
