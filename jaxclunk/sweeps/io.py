"""Sweep results as labelled data: an `xarray.Dataset`, saved as NetCDF4 or Zarr.

`to_xarray` lays a `SweepResult` out the way NetCDF readers expect: a full-factorial
grid keeps its axes as dimensions (the varied parameters, with their values as index
coordinates), samples and lists have one `variant` dimension with the parameter values
as coordinates along it. Every metric is a float variable (NaN where the solve failed)
with its unit and its class on the default crest (`metric_class`: "smooth", "rough" or
"chaotic", `jaxclunk.metrics.names.METRIC_CLASSES`), `result` (diffrax result code, `jaxclunk.sweeps.result.CHUNK_FAILED` = -1 for a
chunk that could not be solved; `ok` flags success), `n_steps` and `n_rejected` are
integer variables. Attributes: the varied `parameters`, the scenario's scalar
parameters as `default.<name>` (with `unit.<name>`), wall and compile time, and the
store's provenance (`jaxclunk.sweeps.store`). `save_sweep` writes NetCDF4 (HDF5 through h5netcdf) or,
for a path ending in ".zarr", a Zarr store; `load_sweep` reads those and the NetCDF classic
files that older versions of jaxclunk wrote (scipy's `netcdf_file`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..metrics.names import metric_class, metric_unit
from ..scenario.parameters import PARAMETERS
from .result import ChunkTiming, SweepResult
from .variants import Variants

_INTEGER_VARIABLES = ("result", "n_steps", "n_rejected")


def to_xarray(result: SweepResult):
    """The result as an `xarray.Dataset` (module docstring)."""
    import xarray as xr

    v = result.variants
    if v.grid_shape is not None:
        dims, shape = tuple(v.names), v.grid_shape
        coords = {name: (name, np.asarray(axis, dtype=float), _unit(name)) for name, axis in v.axes.items()}
    else:
        dims, shape = ("variant",), (len(v),)
        coords = {"variant": np.arange(len(v))}
        coords.update({name: ("variant", v.values[:, i], _unit(name)) for i, name in enumerate(v.names)})
    data = {}
    for name, values in result.metrics.items():
        data[name] = (dims, np.asarray(values, dtype=float).reshape(shape),
                      {"units": metric_unit(name), "long_name": name, "metric": name,
                       "metric_class": metric_class(name)})
    labels = {"result": "diffrax result code (0: successful, -1: chunk failed)",
              "n_steps": "solver steps, rejected included", "n_rejected": "rejected steps"}
    for name in _INTEGER_VARIABLES:
        data[name] = (dims, np.asarray(getattr(result, name)).astype(np.int32).reshape(shape),
                      {"long_name": labels[name]})
    data["ok"] = (dims, result.ok.reshape(shape).astype(np.int8), {"long_name": "1 where the solve succeeded"})
    attrs = {
        "title": "jaxclunk sweep",
        "parameters": ",".join(v.names),
        "wall_time": float(result.wall_time),
        "compile_time": float(result.compile_time),
        "n_devices": int(result.n_devices),
        "n_resumed": int(result.n_resumed),
        "timings": json.dumps([[t.index, t.worker, t.compile, t.solve] for t in result.timings]),
        "chunk_errors": json.dumps({str(c): m for c, m in result.errors.items()}),
    }
    for name, value in result.defaults.items():
        attrs[f"default.{name}"] = float(value)
        attrs[f"unit.{name}"] = PARAMETERS[name][1]
    attrs.update(result.attrs)
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _unit(name: str) -> dict:
    return {"units": PARAMETERS[name][1]} if name in PARAMETERS else {}


def from_xarray(ds) -> SweepResult:
    """The `SweepResult` of a dataset written by `to_xarray` or by the NetCDF classic
    writer of older versions (metrics named with "__" for "."; no defaults or timings)."""
    names = tuple(str(ds.attrs["parameters"]).split(","))
    if "variant" in ds.dims:
        variants = Variants(names, np.stack([np.asarray(ds[n].values, dtype=float) for n in names], axis=1))
    else:
        ds = ds.transpose(*names)
        variants = Variants.grid({n: np.asarray(ds[n].values, dtype=float) for n in names})
    metrics = {str(var.attrs["metric"]): np.asarray(var.values, dtype=float).ravel()
               for var in ds.data_vars.values() if "metric" in var.attrs}
    ints = {k: np.asarray(ds[k].values).ravel().astype(int) for k in _INTEGER_VARIABLES}
    attrs = dict(ds.attrs)
    defaults = {k.split(".", 1)[1]: float(v) for k, v in attrs.items() if k.startswith("default.")}
    timings = tuple(ChunkTiming(int(i), str(w), float(c), float(s)) for i, w, c, s in json.loads(attrs.get("timings", "[]")))
    provenance = {k: v for k, v in attrs.items() if k.startswith("jaxclunk.")}
    return SweepResult(
        variants=variants,
        metrics=metrics,
        **ints,
        wall_time=float(attrs.get("wall_time", np.nan)),
        compile_time=float(attrs.get("compile_time", np.nan)),
        n_devices=int(attrs.get("n_devices", 1)),
        timings=timings,
        defaults=defaults,
        attrs=provenance,
        n_resumed=int(attrs.get("n_resumed", 0)),
        errors={int(c): m for c, m in json.loads(attrs.get("chunk_errors", "{}")).items()},
    )


def is_zarr(path) -> bool:
    """A path that names (or will name) a Zarr store: a ".zarr" suffix or a directory."""
    path = Path(path)
    return path.suffix == ".zarr" or path.is_dir()


def save_sweep(result: SweepResult, path, format: str | None = None) -> None:
    """Write `result` to `path`: `format` "netcdf" (NetCDF4, h5netcdf) or "zarr"; by
    default Zarr for a ".zarr" path, NetCDF4 otherwise. An existing file or store at
    `path` is replaced."""
    import shutil

    if format is None:
        format = "zarr" if is_zarr(path) else "netcdf"
    if format not in ("netcdf", "zarr"):
        raise ValueError(f"save_sweep: format must be 'netcdf' or 'zarr', got {format!r}")
    ds = to_xarray(result)
    path = Path(path)
    if format == "zarr":
        if path.is_dir():
            shutil.rmtree(path)
        ds.to_zarr(path, mode="w", zarr_format=2, consolidated=True)
    else:
        ds.to_netcdf(path, engine="h5netcdf", mode="w")


def load_sweep(path) -> SweepResult:
    """Read a result written by `save_sweep` (NetCDF4 or Zarr) or by the older classic writer."""
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise ValueError(f"load_sweep: no sweep result at {path}")
    opened = xr.open_zarr(path) if path.is_dir() else xr.open_dataset(path)
    with opened as ds:
        return from_xarray(ds.load())
