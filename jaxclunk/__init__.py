"""jaxclunk: differentiable, batched driveline clunk and shuffle simulation.

Importing the package switches JAX to float64 (`jax_enable_x64`): the metrics hinge on
µm-scale mesh deflections riding on angles of ~1000 rad. It also points JAX's
persistent compilation cache at a per-user directory (`jaxclunk._cache`), so a compiled
solve is reused by later processes. And it has XLA's CPU client, when JAX creates it,
run a program's kernels in order on the calling thread instead of handing them around a
thread pool (`jaxclunk._runtime`: 2× faster for jaxclunk's loops of tiny kernels;
`JAXCLUNK_XLA_CPU_POOL=default` opts out).
"""

from typing import TYPE_CHECKING

import jax

jax.config.update("jax_enable_x64", True)

from ._runtime import install as _install_runtime  # noqa: E402
from ._cache import enable_compilation_cache  # noqa: E402

_install_runtime()

enable_compilation_cache()

from .elements import Damper as Damper, GearMesh as GearMesh, Inertia as Inertia, Shaft as Shaft  # noqa: E402
from .elements import Spring as Spring  # noqa: E402
from .model import Model as Model  # noqa: E402
from .presets import at_second_gear as at_second_gear  # noqa: E402
from .linear import Modes as Modes, damping_ratios as damping_ratios, modal_analysis as modal_analysis  # noqa: E402
from .linear import undamped_modes as undamped_modes  # noqa: E402
from .calibration import calibrate_damping as calibrate_damping  # noqa: E402
# eager, as its name is also its module's: once `jaxclunk.simulate` (the module) is imported,
# the package attribute would be the module, and `__getattr__` never asked
from .simulate import Simulation as Simulation, simulate as simulate  # noqa: E402

#: The rest of the public API, {name: module}, imported on first use (`jc.sweep`):
#: the solver modules build their default `SolverOptions` (arrays) when imported, which
#: starts XLA's CPU client, and the CLI must set the device count (`--devices`) before.
_LAZY = {
    "Scenario": "scenario", "hill_crest": "scenario", "short_hill_crest": "scenario", "get_parameter": "scenario",
    "set_parameter": "scenario", "set_parameters": "scenario",
    "SolverOptions": "solver", "Surrogates": "surrogates",
    "measure": "metrics", "SweepResult": "batch", "Variants": "batch", "sweep": "batch", "Smoothing": "smoothing",
    "gradient": "sensitivity", "gradients": "sensitivity", "sensitivity_map": "sensitivity",
    "sobol_indices": "global_sensitivity", "optimise": "design", "energy_balance": "energy",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxclunk' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # for type checkers and editors: the same names, eagerly
    from .batch import SweepResult as SweepResult, Variants as Variants, sweep as sweep
    from .design import optimise as optimise
    from .energy import energy_balance as energy_balance
    from .global_sensitivity import sobol_indices as sobol_indices
    from .metrics import measure as measure
    from .scenario import Scenario as Scenario, get_parameter as get_parameter, hill_crest as hill_crest
    from .scenario import set_parameter as set_parameter, set_parameters as set_parameters
    from .scenario import short_hill_crest as short_hill_crest
    from .sensitivity import gradient as gradient, gradients as gradients, sensitivity_map as sensitivity_map
    from .smoothing import Smoothing as Smoothing
    from .solver import SolverOptions as SolverOptions
    from .surrogates import Surrogates as Surrogates
