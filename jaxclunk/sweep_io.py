"""Save and load sweep results as NetCDF (classic format, via scipy.io.netcdf_file).

NetCDF is the standard self-describing labelled format of the field: every metric is a
variable with named dimensions (the grid axes for a full-factorial grid, `variant`
otherwise), the parameter values are coordinate variables, units and the solver result
codes travel along, and xarray, ncdump or any NetCDF reader opens the file. scipy, already
a dependency, writes the classic format, so no new package is needed.
"""

from __future__ import annotations

import numpy as np

from .batch import SweepResult, Variants


def _var_name(name: str) -> str:
    return name.replace(".", "__")


def save(result: SweepResult, path) -> None:
    from scipy.io import netcdf_file

    v = result.variants
    with netcdf_file(str(path), "w") as nc:
        nc.title = "jaxclunk sweep"
        nc.parameters = ",".join(v.names)
        if v.grid_shape is not None:
            dims = tuple(v.names)
            for name, axis in v.axes.items():
                nc.createDimension(name, axis.size)
                var = nc.createVariable(name, "d", (name,))
                var[:] = axis
            shape = v.grid_shape
        else:
            dims = ("variant",)
            nc.createDimension("variant", len(v))
            for i, name in enumerate(v.names):
                var = nc.createVariable(name, "d", dims)
                var[:] = v.values[:, i]
            shape = (len(v),)
        for name, values in result.metrics.items():
            var = nc.createVariable(_var_name(name), "d", dims)
            var[:] = np.asarray(values).reshape(shape)
            var.metric = name
        for name, values, typ in (
            ("result", result.result, "i"),
            ("n_steps", result.n_steps, "i"),
            ("n_rejected", result.n_rejected, "i"),
        ):
            var = nc.createVariable(name, typ, dims)
            var[:] = np.asarray(values).reshape(shape).astype(np.int32)
        nc.wall_time = float(result.wall_time)
        nc.compile_time = float(result.compile_time)


def load(path) -> SweepResult:
    from scipy.io import netcdf_file

    with netcdf_file(str(path), "r", mmap=False) as nc:
        names = tuple(nc.parameters.decode().split(",") if isinstance(nc.parameters, bytes) else nc.parameters.split(","))
        is_grid = "variant" not in nc.dimensions
        if is_grid:
            axes = {n: np.array(nc.variables[n][:]) for n in names}
            variants = Variants.grid(axes)
        else:
            values = np.stack([np.array(nc.variables[n][:]) for n in names], axis=1)
            variants = Variants(names, values)
        metrics = {}
        for key, var in nc.variables.items():
            metric = getattr(var, "metric", None)
            if metric is not None:
                metrics[metric.decode() if isinstance(metric, bytes) else metric] = np.array(var[:]).ravel()
        return SweepResult(
            variants=variants,
            metrics=metrics,
            result=np.array(nc.variables["result"][:]).ravel().astype(int),
            n_steps=np.array(nc.variables["n_steps"][:]).ravel().astype(int),
            n_rejected=np.array(nc.variables["n_rejected"][:]).ravel().astype(int),
            wall_time=float(nc.wall_time),
            compile_time=float(nc.compile_time),
        )
