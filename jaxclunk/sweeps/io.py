"""Sweep results as labelled data: an `xarray.Dataset`, saved as NetCDF4 or Zarr.

`to_xarray` lays a `SweepResult` out the way NetCDF readers expect: a full-factorial
grid keeps its axes as dimensions (the varied parameters, with their values as index
coordinates), samples and lists have one `variant` dimension with the parameter values
as coordinates along it. Every metric is a float variable (NaN where the solve failed)
with its unit and its class as the scenario's preset declares it (`metric_class`: "smooth",
"rough", "chaotic", or "" where it declares none), `result` (diffrax result code, `jaxclunk.sweeps.result.CHUNK_FAILED` = -1 for a
chunk that could not be solved; `ok` flags success), `n_steps` and `n_rejected` are
integer variables. An ensemble (`jaxclunk.sweeps.ensemble`) adds a last `replicate`
dimension (its cells laid out as above, a single cell with no dimension of its own), the
jittered values of each replicate as variables `jittered.<name>` and the unit draws as
`jitter_draw.<name>` [replicate], and its spec as the attribute `ensemble` (JSON).
Attributes: the varied `parameters`, the scenario's scalar
parameters as `default.<name>` (with `unit.<name>`), wall and compile time, and the
store's provenance (`jaxclunk.sweeps.store`). `save_sweep` writes NetCDF4 (HDF5 through h5netcdf) or,
for a path ending in ".zarr", a Zarr store; `load_sweep` reads those and the NetCDF classic
files that older versions of jaxclunk wrote (scipy's `netcdf_file`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..metrics.names import metric_unit
from .ensemble import Ensemble
from .result import ChunkTiming, SweepResult
from .variants import Variants

_INTEGER_VARIABLES = ("result", "n_steps", "n_rejected")


def to_xarray(result: SweepResult):
    """The result as an `xarray.Dataset` (module docstring)."""
    import xarray as xr

    ens = result.ensemble
    v = result.variants if ens is None else ens.cells
    if v.grid_shape is not None:
        dims = tuple(v.names)
        coords = {name: (name, np.asarray(axis, dtype=float), _unit(result, name)) for name, axis in v.axes.items()}
    elif ens is not None and not v.names:
        dims, coords = (), {}
    else:
        dim = "variant" if ens is None else "cell"
        dims = (dim,)
        coords = {dim: np.arange(len(v))}
        coords.update({name: (dim, v.values[:, i], _unit(result, name)) for i, name in enumerate(v.names)})
    shape = result.shape
    data = {}
    if ens is not None:
        dims = (*dims, "replicate")
        coords["replicate"] = np.arange(ens.replicates)
        for j, name in enumerate(ens.jittered):
            data[f"jittered.{name}"] = (dims, result.parameter_grid(name),
                                        {**_unit(result, name), "long_name": f"{name} of each replicate (jittered)"})
            data[f"jitter_draw.{name}"] = (("replicate",), ens.noise[:, j],
                                           {"long_name": f"unit draw of {name}'s jitter, in half-widths"})
    for name, values in result.metrics.items():
        data[name] = (dims, np.asarray(values, dtype=float).reshape(shape),
                      {"units": metric_unit(name), "long_name": name, "metric": name,
                       "metric_class": result.metric_classes.get(name, "")})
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
    if ens is not None:
        attrs["ensemble"] = json.dumps({**ens.spec_json(), "jittered": list(ens.jittered), "cells": list(v.names)})
        attrs["parameters"] = ",".join(v.names)
    for name, value in result.defaults.items():
        attrs[f"default.{name}"] = float(value)
        attrs[f"unit.{name}"] = result.units[name]
    attrs.update(result.attrs)
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _unit(result: SweepResult, name: str) -> dict:
    return {"units": result.units[name]} if name in result.units else {}


def from_xarray(ds) -> SweepResult:
    """The `SweepResult` of a dataset written by `to_xarray` or by the NetCDF classic
    writer of older versions (metrics named with "__" for "."; no defaults or timings)."""
    names = tuple(n for n in str(ds.attrs["parameters"]).split(",") if n)
    ensemble = None
    if "ensemble" in ds.attrs:
        ensemble, ds = _ensemble(ds, names)
        variants = _replicate_variants(ds, ensemble)
    elif "variant" in ds.dims:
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
        ensemble=ensemble,
        units={**{k.split(".", 1)[1]: str(v) for k, v in attrs.items() if k.startswith("unit.")},
               **{n: str(ds[n].attrs["units"]) for n in names if n in ds.variables and "units" in ds[n].attrs}},
        metric_classes={str(var.attrs["metric"]): str(var.attrs.get("metric_class", ""))
                        for var in ds.data_vars.values() if "metric" in var.attrs},
    )


def _ensemble(ds, names):
    """The `Ensemble` of a dataset written by `to_xarray`, and the dataset with its
    dimensions in the written order (cells, then replicate)."""
    spec = json.loads(ds.attrs["ensemble"])
    if "cell" in ds.dims:
        cells = Variants(names, np.stack([np.asarray(ds[n].values, dtype=float) for n in names], axis=1))
        ds = ds.transpose("cell", "replicate")
    elif names:
        ds = ds.transpose(*names, "replicate")
        cells = Variants.grid({n: np.asarray(ds[n].values, dtype=float) for n in names})
    else:
        cells = Variants((), np.zeros((1, 0)))
    jittered = tuple(spec["jittered"])
    noise = np.stack([np.asarray(ds[f"jitter_draw.{n}"].values, dtype=float) for n in jittered], axis=1)
    ensemble = Ensemble(cells, int(spec["replicates"]), jittered, dict(spec["spec"]), spec["distribution"],
                        int(spec["seed"]), noise)
    return ensemble, ds


def _replicate_variants(ds, ensemble) -> Variants:
    """The solved variants of an ensemble dataset: each cell's values, replicate by
    replicate, with the jittered ones as stored."""
    cells, k = ensemble.cells, ensemble.replicates
    names = tuple(cells.names) + tuple(n for n in ensemble.jittered if n not in cells.names)
    cols = []
    for name in names:
        if name in ensemble.jittered:
            cols.append(np.asarray(ds[f"jittered.{name}"].values, dtype=float).ravel())
        else:
            cols.append(np.repeat(cells.values[:, cells.names.index(name)], k))
    return Variants(names, np.stack(cols, axis=1))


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
