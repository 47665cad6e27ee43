"""The public API: `import jaxclunk as jc` gives what a study needs, each name the object
its module defines (re-exported, not wrapped)."""

import importlib
import subprocess
import sys

import pytest

import jaxclunk as jc

#: name -> the module that defines it
PUBLIC = {
    "Inertia": "model.elements", "Shaft": "model.elements", "GearMesh": "model.elements",
    "Spring": "model.elements", "Damper": "model.elements", "Model": "model.assembly",
    "at_second_gear": "model.presets", "modal_analysis": "model.linear", "calibrate_damping": "model.calibration",
    "Scenario": "scenario.scenario", "hill_crest": "scenario.crest", "short_hill_crest": "scenario.crest",
    "tip_in": "scenario.tipin", "tip_in_bands": "scenario.tipin", "SCENARIOS": "scenario.registry",
    "scenario_by_name": "scenario.registry",
    "set_parameters": "scenario.parameters", "get_parameter": "scenario.parameters",
    "parameter_unit": "scenario.parameters", "tolerance_bands": "scenario.tolerances",
    "band_table": "scenario.tolerances",
    "SolverOptions": "solve.options", "Surrogates": "metrics.surrogates", "simulate": "metrics.simulation",
    "Simulation": "metrics.simulation", "measure": "metrics.measure", "energy_balance": "metrics.energy",
    "sweep": "sweeps.engine", "Variants": "sweeps.variants", "SweepResult": "sweeps.result",
    "to_xarray": "sweeps.io", "save_sweep": "sweeps.io", "load_sweep": "sweeps.io",
    "metric_names": "metrics.names", "metric_unit": "metrics.names", "metric_class": "metrics.names",
    "check_writable": "_jax.validation",
    "Smoothing": "sensitivity.smoothing", "gradient": "sensitivity.derivatives",
    "gradients": "sensitivity.derivatives", "sensitivity_map": "sensitivity.maps",
    "sobol_indices": "sensitivity.sobol", "optimise": "sensitivity.design",
    "shaped_release": "scenario.crest", "response_metrics": "metrics.response",
    "time_to_fraction": "metrics.response", "centroid_lag": "metrics.response",
    "vehicle_acceleration": "metrics.response", "vehicle_speed": "metrics.response",
    "axle_torque": "metrics.response",
    "equivalent_inertia": "metrics.response",
}


def test_public_names_are_the_modules_objects():
    for module in set(PUBLIC.values()):  # submodules imported first: their names must not shadow the API's
        importlib.import_module(f"jaxclunk.{module}")
    for name, module in PUBLIC.items():
        assert getattr(jc, name) is getattr(importlib.import_module(f"jaxclunk.{module}"), name), name


def test_public_api_builds_a_scenario_and_rejects_bad_input():
    s = jc.set_parameters(jc.hill_crest(t1=1.0), {"turbine_drag": 0.5})
    assert isinstance(s, jc.Scenario) and float(jc.get_parameter(s, "turbine_drag")) == 0.5
    grid = jc.Variants.linspace({"lash_transmission": (1.5e-3, 2.5e-3, 3)})
    assert grid.values.shape == (3, 1)
    with pytest.raises(ValueError, match="lash"):
        jc.set_parameters(s, {"lash_transmission": -1e-4})


def test_import_leaves_xlas_client_to_the_caller():
    """`import jaxclunk` (the whole API, eagerly) starts no JAX backend: the CLI sets the
    CPU device count after it (JAX refuses that once a backend exists)."""
    script = ("import jax, jaxclunk as jc\n"
              "from jaxclunk._jax.runtime import client_started\n"
              "assert not client_started(), 'backend started by the import'\n"
              "jax.config.update('jax_num_cpu_devices', 2)\n"
              "assert jax.device_count() == 2, jax.devices()\n"
              "assert client_started()\n"
              "assert jc.sweep.__module__ == 'jaxclunk.sweeps.engine'\n"
              "print('ok')\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]
