"""Sweeps on a Dask cluster and the resumable store: the cluster changes nothing but
where chunks run; a dead worker or an interrupted run loses no finished chunk.

The tests start their own two-process `LocalCluster` (`jaxclunk.sweeps.distributed.cluster`).
Every comparison uses the same chunk size (2) and one device per chunk, so the cluster's
workers and this process run the same compiled program, and the metrics agree bit for
bit; the short crest ends at 0.5 s (tests/test_same_answer.py compares workers and
other chunk sizes through the rattle).
"""

import os
import signal
import threading
import time

import numpy as np
import pytest

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.sweeps.result import CHUNK_FAILED
from jaxclunk.sweeps.variants import Variants
from jaxclunk.sweeps.chunks import map_chunks
from jaxclunk.sweeps.engine import sweep
from jaxclunk.scenario.crest import short_hill_crest
from jaxclunk.sweeps.io import load_sweep as load
from jaxclunk.sweeps.io import save_sweep, to_xarray

pytest.importorskip("distributed")

T1 = 0.5
#: The CLI's spelling of `short_hill_crest(t1=T1)` and GRID.
CLI_SWEEP = [
    "sweep", "--grid", "lash_transmission=0.0015:0.0025:2", "--grid", "turbine_drag=1.5:2.5:3", "--t1", str(T1),
    "--set", "throttle_tip_out_time=0.3", "--set", "brake_tap_time=0.3", "--set", "brake_release_time=0.78",
    "--chunk", "2", "--quiet",
]


@pytest.fixture(scope="module")
def crest():
    return short_hill_crest(t1=T1)


@pytest.fixture(scope="module")
def grid():
    return Variants.linspace({"lash_transmission": (1.5e-3, 2.5e-3, 2), "turbine_drag": (1.5, 2.5, 3)})


@pytest.fixture(scope="module")
def reference(crest, grid):
    """In-process: three chunks of two variants on one device."""
    import jax

    return sweep(crest, grid, chunk=2, devices=jax.devices()[:1])


@pytest.fixture(scope="module")
def client():
    from jaxclunk.sweeps.distributed import cluster

    with cluster(workers=2) as c:
        yield c


def assert_same_metrics(result, reference):
    assert result.ok.all(), result.failures()
    np.testing.assert_array_equal(result.n_steps, reference.n_steps)
    for name, values in reference.metrics.items():
        np.testing.assert_array_equal(result.metrics[name], values, err_msg=name)


def test_cluster_sweep_equals_in_process(crest, grid, reference, client):
    """Two worker processes solve the three chunks; each compiles (or loads from the
    persistent cache) once, at its first chunk, and a worker's later chunk compiles
    nothing. Neighbouring variants differ by far more than 1e-12 (checked), so a
    misplaced variant would fail."""
    result = sweep(crest, grid, chunk=2, client=client)
    assert_same_metrics(result, reference)
    e = reference.metrics["transmission.impact_energy"]
    assert np.min(np.abs(np.diff(e)) / np.abs(e[1:])) > 1e-6
    workers = result.by_worker()
    assert len(workers) == 2 and sum(w["chunks"] for w in workers.values()) == 3
    for name in workers:
        chunks = [t for t in result.timings if t.worker == name]
        assert chunks[0].compile > 0.5, chunks  # traced and compiled or loaded: seconds
        assert all(t.compile < 0.1 for t in chunks[1:]), chunks  # reused, not traced again
    assert result.compile_time == pytest.approx(sum(t.compile for t in result.timings))


def test_killed_worker_loses_no_variant(crest, grid, reference, client):
    """SIGKILL one worker while it holds a chunk (it is tracing the program again: its
    unpickled program, the batch program and JAX's caches are dropped first; the other
    worker keeps its own): its chunk runs elsewhere and every variant comes back, equal to
    the in-process sweep."""
    pids = client.run(os.getpid)
    victim = sorted(pids)[0]

    def forget():
        import jax

        import jaxclunk.sweeps.lanes
        import jaxclunk.sweeps.distributed

        jaxclunk.sweeps.distributed._PROGRAMS.clear()
        jaxclunk.sweeps.lanes.batch_program.cache_clear()
        jax.clear_caches()

    client.run(forget, workers=[victim])
    box = {}
    thread = threading.Thread(target=lambda: box.setdefault("result", sweep(crest, grid, chunk=2, client=client)))
    thread.start()
    deadline = time.time() + 60
    while not client.processing().get(victim) and time.time() < deadline:
        time.sleep(0.05)
    assert client.processing().get(victim), "the worker to kill started no chunk"
    time.sleep(1.0)  # inside the chunk (tracing and loading take seconds)
    os.kill(pids[victim], signal.SIGKILL)
    thread.join(timeout=300)
    result = box["result"]
    assert_same_metrics(result, reference)
    killed = f"{os.uname().nodename}:{pids[victim]}"
    assert killed not in result.by_worker()  # it finished nothing: its chunk was re-run
    assert sum(w["chunks"] for w in result.by_worker().values()) == 3


def test_chunk_failing_twice_is_flagged_and_the_rest_completes(client, tmp_path):
    """A chunk whose task raises is run once more, then reported; the other chunks'
    rows come back (the task function here is a stand-in: no solve)."""
    attempts = tmp_path / "attempts"

    def solve(rows):
        if np.any(rows == 13.0):
            with open(attempts, "a") as f:
                f.write("x")
            raise RuntimeError("bad chunk")
        return (rows * 2.0, np.full(rows.shape[0], 7, dtype=np.int64))

    values = np.arange(10.0, 16.0).reshape(-1, 1)  # chunks [10, 11], [12, 13], [14, 15]
    run = map_chunks(solve, np.asarray, values, 2, client=client)
    assert attempts.read_text() == "xx"
    np.testing.assert_array_equal(run.failed, [False, False, True, True, False, False])
    assert list(run.errors) == [1] and "failed twice" in run.errors[1] and "bad chunk" in run.errors[1]
    np.testing.assert_array_equal(run.outputs[0][:, 0], [20, 22, np.nan, np.nan, 28, 30])
    np.testing.assert_array_equal(run.outputs[1], [7, 7, -1, -1, 7, 7])
    assert CHUNK_FAILED == -1


def test_cli_interrupted_then_resumed(tmp_path, capsys, monkeypatch, reference):
    """Ctrl-C after the first chunk keeps it in OUT.chunks/; `--resume` solves only the
    two missing chunks, leaves the kept chunk's file and values untouched, and gives
    the uninterrupted sweep's metrics. A resume of another grid or scenario is refused
    with one line and changes nothing."""
    from jaxclunk.sweeps import chunks as batch
    from jaxclunk.sweeps import store
    from jaxclunk.cli import main

    out = tmp_path / "s.nc"
    write = store.ChunkStore.write

    def write_then_interrupt(self, c, arrays):
        write(self, c, arrays)
        raise KeyboardInterrupt

    monkeypatch.setattr(store.ChunkStore, "write", write_then_interrupt)
    assert main(CLI_SWEEP + ["--out", str(out)]) == 130
    assert "1 finished chunk(s) kept" in capsys.readouterr().err
    monkeypatch.setattr(store.ChunkStore, "write", write)
    journal = store.journal_path(out)
    kept = {p.name: p.read_bytes() for p in journal.iterdir()}
    assert sorted(kept) == ["chunk-000000.npz", "manifest.json"] and not out.exists()

    for argv in (CLI_SWEEP[:4] + ["turbine_drag=1.5:2.5:4"] + CLI_SWEEP[5:],  # another grid
                 CLI_SWEEP + ["--drag", "1.0"],                               # another scenario
                 CLI_SWEEP):                                                  # no --resume
        assert main(argv + ["--out", str(out)] + (["--resume"] if argv is not CLI_SWEEP else [])) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and ("different sweep" in err or "--resume" in err), err
        assert {p.name: p.read_bytes() for p in journal.iterdir()} == kept

    calls = []
    run_chunk = batch.run_chunk
    monkeypatch.setattr(batch, "run_chunk", lambda *a: calls.append(a[3].copy()) or run_chunk(*a))
    assert main(CLI_SWEEP + ["--out", str(out), "--resume"]) == 0
    assert "1 chunk(s) read back from the store" in capsys.readouterr().out
    assert len(calls) == 2  # the missing chunks only, not chunk 0 (its rows: the first two variants)
    assert not any(np.array_equal(rows, reference.variants.values[:2]) for rows in calls)
    result = load(out)
    assert_same_metrics(result, reference)
    with np.load(__import__("io").BytesIO(kept["chunk-000000.npz"])) as z:
        np.testing.assert_array_equal(result.n_steps[:2], z["arr_2"])
        np.testing.assert_array_equal(result.result[:2], z["arr_1"])
    assert not journal.exists()
    # a completed store of another scenario is refused too
    assert main(CLI_SWEEP + ["--drag", "1.0", "--out", str(out), "--resume"]) == 2
    assert "different sweep" in capsys.readouterr().err


def test_xarray_outputs_keep_grid_and_values(reference, tmp_path):
    """`to_xarray`, NetCDF4 (read by xarray.open_dataset) and Zarr (xarray.open_zarr):
    grid dimensions with the parameter values as coordinates, every metric, the result
    codes and step counts bit for bit, units and the scenario's defaults as attributes."""
    import xarray as xr

    ds = to_xarray(reference)
    assert dict(ds.sizes) == {"lash_transmission": 2, "turbine_drag": 3}
    np.testing.assert_array_equal(ds["turbine_drag"].values, [1.5, 2.0, 2.5])
    assert ds["transmission.impact_energy"].attrs["units"] == "J"
    assert ds["turbine_drag"].attrs["units"] == "N m s/rad"
    assert ds.attrs["default.brake_release_time"] == 0.78 and ds.attrs["unit.brake_release_time"] == "s"
    save_sweep(reference, tmp_path / "s.nc")
    save_sweep(reference, tmp_path / "s.zarr")
    with open(tmp_path / "s.nc", "rb") as f:
        assert f.read(4) == b"\x89HDF"  # NetCDF4 is HDF5
    for opened in (xr.open_dataset(tmp_path / "s.nc"), xr.open_zarr(tmp_path / "s.zarr")):
        with opened as back:
            assert back["vehicle.jerk_lp"].dims == ("lash_transmission", "turbine_drag")
            for name, values in reference.metrics.items():
                np.testing.assert_array_equal(back[name].values.ravel(), values, err_msg=name)
            np.testing.assert_array_equal(back["n_steps"].values.ravel(), reference.n_steps)
    for path in (tmp_path / "s.nc", tmp_path / "s.zarr"):
        again = load(path)
        assert again.variants.grid_shape == (2, 3) and again.defaults == reference.defaults
        np.testing.assert_array_equal(again.result, reference.result)
        for name, values in reference.metrics.items():
            np.testing.assert_array_equal(again.metrics[name], values, err_msg=name)


def test_samples_have_a_variant_dimension(tmp_path):
    from jaxclunk.sweeps.result import SweepResult

    v = Variants.sample({"turbine_drag": (0.5, 2.0), "lash_final_drive": (3e-3, 5e-3)}, 4)
    r = SweepResult(v, {"vehicle.jerk_lp": np.array([1.0, 2.0, np.nan, 4.0])}, np.array([0, 0, CHUNK_FAILED, 0]),
                    np.array([5, 6, -1, 8]), np.zeros(4, int), 1.0, 0.5)
    ds = to_xarray(r)
    assert dict(ds.sizes) == {"variant": 4} and ds["turbine_drag"].dims == ("variant",)
    np.testing.assert_array_equal(ds["ok"].values, [1, 1, 0, 1])
    save_sweep(r, tmp_path / "v.zarr")
    back = load(tmp_path / "v.zarr")
    np.testing.assert_array_equal(back.variants.values, v.values)
    assert back.failures()[0]["result"] == "chunk_failed"


def test_files_of_the_classic_writer_still_load():
    """tests/data/*_classic.nc were written by the earlier scipy NetCDF classic writer."""
    here = os.path.join(os.path.dirname(__file__), "data")
    grid = load(os.path.join(here, "sweep_classic.nc"))
    assert grid.variants.names == ("lash_transmission", "turbine_drag") and grid.variants.grid_shape == (2, 3)
    np.testing.assert_array_equal(grid.variants.axes["turbine_drag"], [0.5, 1.5, 2.5])
    np.testing.assert_array_equal(grid.metrics["transmission.impact_energy"],
                                  [0, 1.25e-3, 2.5e-3, 3.75e-3, np.nan, 6.25e-3])
    np.testing.assert_array_equal(grid.result, [0, 0, 0, 0, 8, 0])
    np.testing.assert_array_equal(grid.n_steps, [100, 110, 120, 130, 140, 150])
    assert grid.wall_time == 12.5 and grid.compile_time == 3.25
    samples = load(os.path.join(here, "samples_classic.nc"))
    np.testing.assert_array_equal(samples.variants.values, [[0.7], [1.9]])
    np.testing.assert_array_equal(samples.metrics["vehicle.jerk_lp"], [3.0, 4.0])


def test_compile_clock_counts_compiling_not_running():
    """A new program's first call spends measurable time compiling; the second call of
    the same program none, although it runs as long."""
    import jax
    import jax.numpy as jnp

    from jaxclunk._jax.compile_clock import CompileClock

    f = jax.jit(lambda x: jnp.linalg.matrix_power(x + 0.123456, 37).sum())
    x = jnp.eye(8) * 0.5
    with CompileClock() as first:
        t0 = time.perf_counter()
        jax.block_until_ready(f(x))
        wall = time.perf_counter() - t0
    with CompileClock() as second:
        jax.block_until_ready(f(x))
    assert 0.005 < first.seconds <= wall
    assert second.seconds == 0.0


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--workers", "0"], "--workers: must be at least 1"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
        (["--workers", "2", "--devices", "2"], "--devices does not apply"),
        (["--resume"], "--resume needs --out"),
    ],
)
def test_cli_cluster_bad_arguments(extra, match, capsys):
    from jaxclunk.cli import main

    assert main(CLI_SWEEP + extra) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and match in err, err


def test_unreachable_scheduler_fails_fast_with_one_line(capsys):
    from jaxclunk.cli import main

    t0 = time.perf_counter()
    assert main(CLI_SWEEP + ["--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert time.perf_counter() - t0 < 30
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "not reached within" in err, err
