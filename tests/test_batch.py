"""Batch sweeps: batching changes nothing but speed; bad input and failed members are
reported per variant."""

import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.sweeps.variants import Variants
from jaxclunk.sweeps.engine import sweep
from jaxclunk.scenario.crest import short_hill_crest
from jaxclunk.solve.options import SolverOptions, result_code
from jaxclunk.sweeps.io import save_sweep


@pytest.fixture(scope="module")
def short_crest():
    """The crest manoeuvre moved to the first second (tip-out 0.3 s, release 0.78 s)."""
    return short_hill_crest()


@pytest.fixture(scope="module")
def grid():
    return Variants.grid({"lash_transmission": [1.5e-3, 2.5e-3], "turbine_drag": [1.5, 2.5]})


@pytest.fixture(scope="module")
def batched(short_crest, grid):
    """Two chunks of two variants."""
    return sweep(short_crest, grid, chunk=2)


def test_grid_layout(grid):
    assert grid.grid_shape == (2, 2)
    assert grid.values.shape == (4, 2)
    np.testing.assert_allclose(grid.values[1], [1.5e-3, 2.5])  # C order: last axis fastest


def test_batched_equals_one_by_one(short_crest, grid, batched):
    """Each variant solved alone, padded with copies of itself, gives bit for bit the
    metrics it gets inside the batch, through the rattle after the brake release: the
    other variants of a batch change nothing (tests/test_same_answer.py has every layout)."""
    assert batched.ok.all(), batched.failures()
    for i in range(len(grid)):
        alone = sweep(short_crest, Variants(grid.names, grid.values[i : i + 1]), chunk=2, pad=True)
        assert alone.ok.all()
        for name, values in batched.metrics.items():
            np.testing.assert_array_equal(alone.metrics[name][0], values[i], err_msg=name)
        assert alone.n_steps[0] == batched.n_steps[i]


def test_metric_grid_shape_and_physics(batched):
    """Grid axes (lash, drag): higher turbine drag damps the rattle after the release, so
    the transmission spends less time in clearance and has fewer onsets at either lash
    (measured: 0.0296 → 0.0143 s, 6.1 → 2.1 onsets, D = 1.5 → 2.5). The lash itself moves
    the time in clearance by < 1 % here: not monotone enough to assert."""
    tic = batched.metric_grid("transmission.time_in_clearance")
    onsets = batched.metric_grid("transmission.onsets")
    assert tic.shape == (2, 2)
    assert np.all(np.isfinite(tic))
    # single solves of chaotic totals: 0.7 against the measured ratio 0.48, and onsets 2.1
    # against 6.1, leave the trend room for a solve's chaotic spread (tens of per cent)
    assert np.all(tic[:, 1] < 0.7 * tic[:, 0])
    assert np.all(onsets[:, 1] < onsets[:, 0])


def test_failed_member_is_flagged_not_crashing(short_crest, grid, batched):
    """max_steps between the step counts of two members: the member that needs more steps
    fails with 'max_steps_reached' and is flagged, the other finishes (same compiled
    chunk shape as the `batched` fixture, so only the max_steps change recompiles)."""
    steps = dict(zip(map(tuple, grid.values), batched.n_steps))
    lo, hi = sorted(steps, key=steps.get)[0], sorted(steps, key=steps.get)[-1]
    assert steps[hi] > steps[lo]
    limit = int((steps[lo] + steps[hi]) // 2)
    v = Variants(grid.names, [lo, hi])
    res = sweep(short_crest, v, chunk=2, options=SolverOptions(max_steps=limit))
    assert res.ok[0] and not res.ok[1]
    assert res.result[1] == result_code("max_steps_reached")
    assert np.isnan(res.metrics["transmission.impact_energy"][1])
    np.testing.assert_allclose(
        res.metrics["transmission.impact_energy"][0],
        batched.metrics["transmission.impact_energy"][list(steps).index(lo)],
        rtol=1e-9,
    )
    assert res.n_failed == 1 and res.failures()[0]["result"] == "max_steps_reached"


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


def test_unwritable_output_is_refused_before_solving(short_crest, tmp_path):
    """`sweep(out=...)` where nothing can be written (/proc) or where a directory stands:
    a ValueError naming the path, raised before any solve (the call returns at once)."""
    import time

    v = Variants.grid({"turbine_drag": [1.5, 2.5]})
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"sweep: out /proc/x\.nc: cannot be written"):
        sweep(short_crest, v, out="/proc/x.nc")
    with pytest.raises(ValueError, match="is a directory"):
        sweep(short_crest, v, out=tmp_path)
    assert time.perf_counter() - start < 5.0  # no compile (seconds) and no solve happened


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
    with pytest.raises(ValueError, match="devices must name at least one device"):
        sweep(short_crest, v, devices=[])


def test_samples_within_bounds():
    for method in ("sobol", "lhs", "random"):
        v = Variants.sample({"turbine_drag": (0.5, 2.0), "lash_final_drive": (3e-3, 5e-3)}, 16, method)
        assert v.values.shape == (16, 2)
        assert np.all((v.values[:, 0] >= 0.5) & (v.values[:, 0] <= 2.0))
        assert np.all((v.values[:, 1] >= 3e-3) & (v.values[:, 1] <= 5e-3))


def test_netcdf_roundtrip_keeps_grid(batched, tmp_path):
    from jaxclunk.sweeps.io import load_sweep as load

    path = tmp_path / "sweep.nc"
    save_sweep(batched, path)
    back = load(path)
    assert back.variants.grid_shape == (2, 2)
    assert back.variants.names == batched.variants.names
    np.testing.assert_array_equal(back.result, batched.result)
    np.testing.assert_array_equal(back.n_steps, batched.n_steps)
    for name, values in batched.metrics.items():
        np.testing.assert_allclose(back.metrics[name], values, rtol=0, atol=0)


def test_cli_sweep_sorted_by_cost_equals_the_batch(tmp_path, capsys, batched):
    """`jaxclunk sweep --sort-by turbine_drag` (chunks by drag instead of by lash) gives
    the batch's metrics in grid order, bit for bit, prints its summary with the note that
    a chaotic total is shown from single solves, and writes the NetCDF file and the heat map."""
    from jaxclunk.cli import main
    from jaxclunk.sweeps.io import load_sweep as load

    nc = tmp_path / "s.nc"
    png = tmp_path / "map.png"
    rc = main([
        "sweep", "--grid", "lash_transmission=0.0015:0.0025:2", "--grid", "turbine_drag=1.5:2.5:2",
        "--t1", "1.0", "--set", "throttle_tip_out_time=0.3", "--set", "brake_tap_time=0.3",
        "--set", "brake_release_time=0.78", "--chunk", "2", "--sort-by", "turbine_drag", "--quiet",
        "--metric", "transmission.time_in_clearance", "--out", str(nc), "--figure", str(png),
    ])
    out = capsys.readouterr().out
    assert rc == 0
    assert "variants: 4, failed: 0" in out and "variants/s" in out
    assert "is a chaotic total" in out
    assert png.stat().st_size > 1000
    back = load(nc)
    np.testing.assert_array_equal(back.variants.values, batched.variants.values)
    np.testing.assert_array_equal(back.n_steps, batched.n_steps)
    for name, values in batched.metrics.items():
        np.testing.assert_array_equal(back.metrics[name], values, err_msg=name)
    import xarray as xr

    with xr.open_dataset(nc) as ds:
        assert ds["transmission.impact_energy"].attrs["metric_class"] == "chaotic"
        assert ds["transmission.first_reengagement_velocity"].attrs["metric_class"] == "smooth"


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "--grid", "turbine_drag=1:2:0"],
        ["sweep", "--grid", "turbine_drag=2:1:3"],
        ["sweep", "--grid", "turbine_drag=1:2"],
        ["sweep", "--sample", "turbine_drag=2:1", "--samples", "4"],
        ["sweep", "--sample", "turbine_drag=1:2"],
        ["sweep", "--grid", "no_such=1:2:2"],
        ["sweep", "--grid", "turbine_drag=1:2:2", "--chunk", "0"],
        ["sweep", "--grid", "turbine_drag=1:2:2", "--sort-by", "lash_transmission"],
        ["sweep"],
        # outputs that cannot be written: refused before anything is traced
        ["sweep", "--grid", "turbine_drag=1:2:2", "--out", "/proc/x.nc"],
        ["sweep", "--grid", "turbine_drag=1:2:2", "--figure", "/proc/x.png"],
        ["sweep", "--grid", "turbine_drag=1:2:2", "--out", "/proc/x.zarr", "--resume"],
        ["simulate", "--out", "/proc/figures"],
        ["sensitivity", "--map", "turbine_drag=1:2:3", "--map", "lash_transmission=0.001:0.002:3",
         "--figure", "/proc/map.png"],
    ],
)
def test_cli_sweep_bad_arguments(argv, capsys):
    from jaxclunk.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_sweep_devices_policy():
    """Which devices a chunk is split over (`sweep_devices`), with stand-in device objects:
    all for a Rosenbrock solver, the first for Kvaerno5, never more than the lanes, one
    device where the split would pass MAX_LANES_PER_DEVICE (where the sharded program hung)
    and a clear error when such a split is asked for explicitly."""
    from unittest import mock

    from jaxclunk.sweeps import lanes as batch

    two = ["cpu0", "cpu1"]
    with mock.patch.object(batch.jax, "devices", lambda *a: two):
        assert batch.sweep_devices(None, "rodas5p", 256) == two
        assert batch.sweep_devices(None, "kvaerno5", 256) == ["cpu0"]
        assert batch.sweep_devices(None, "rodas5p", 1) == ["cpu0"]
        assert batch.sweep_devices(None, "rodas5p", 2 * batch.MAX_LANES_PER_DEVICE) == two
        assert batch.sweep_devices(None, "rodas5p", 2 * batch.MAX_LANES_PER_DEVICE + 2) == ["cpu0"]
    assert batch.sweep_devices(two, "kvaerno5", 256) == two  # explicit devices are kept
    with pytest.raises(ValueError, match="lanes per device"):
        batch.sweep_devices(two, "rodas5p", 512)
    with pytest.raises(ValueError, match="at least one device"):
        batch.sweep_devices([], "rodas5p", 4)


def test_sorted_chunks_are_dealt_to_the_devices_round_robin():
    """With `sort_by` over two devices, each chunk's rows (in cost order) go to the devices
    alternately: device 0 gets the 1st, 3rd, ... cheapest, device 1 the 2nd, 4th, ..., so
    neither waits for a dearer half (256 crest variants: 22.1 s against 30.4 s). Every
    row is solved once; the last, partial chunk is dealt as well."""
    from jaxclunk.sweeps.chunks import deal

    order = np.array([7, 3, 9, 1, 0, 8, 2, 6, 5, 4])
    dealt = deal(order, 4, 2)
    assert sorted(dealt) == sorted(order)
    # chunk [7, 3, 9, 1] -> device 0 (first half) gets 7, 9; device 1 gets 3, 1
    np.testing.assert_array_equal(dealt, [7, 9, 3, 1, 0, 2, 8, 6, 5, 4])
    np.testing.assert_array_equal(deal(order, 5, 1), order)
