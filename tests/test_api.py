"""The public API: `import jaxclunk as jc` gives what a study needs, each name the object
its module defines (re-exported, not wrapped)."""

import importlib
import subprocess
import sys

import pytest

import jaxclunk as jc

#: name -> the module that defines it
PUBLIC = {
    "Inertia": "elements", "Shaft": "elements", "GearMesh": "elements", "Spring": "elements", "Damper": "elements",
    "Model": "model", "at_second_gear": "presets", "modal_analysis": "linear", "calibrate_damping": "calibration",
    "Scenario": "scenario", "hill_crest": "scenario", "short_hill_crest": "scenario", "set_parameters": "scenario",
    "get_parameter": "scenario", "SolverOptions": "solver", "Surrogates": "surrogates", "simulate": "simulate",
    "Simulation": "simulate", "measure": "metrics", "sweep": "batch", "Variants": "batch", "SweepResult": "batch",
    "Smoothing": "smoothing", "gradient": "sensitivity", "gradients": "sensitivity", "sensitivity_map": "sensitivity",
    "sobol_indices": "global_sensitivity", "optimise": "design", "energy_balance": "energy",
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
    """`import jaxclunk` starts no JAX backend (the CLI sets the CPU device count after it);
    the first use of a solver name imports its module; unknown names are AttributeErrors."""
    script = ("import jaxclunk as jc\n"
              "from jax._src import xla_bridge\n"
              "assert not xla_bridge._backends, 'backend started by the import'\n"
              "assert 'simulate' in dir(jc) and jc.simulate.__module__ == 'jaxclunk.simulate'\n"
              "try:\n    jc.no_such_name\nexcept AttributeError:\n    print('ok')\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]
