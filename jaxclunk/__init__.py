"""jaxclunk: differentiable, batched driveline clunk and shuffle simulation.

Importing the package switches JAX to float64 (`jax_enable_x64`): the metrics hinge on
µm-scale mesh deflections riding on angles of ~1000 rad. It also points JAX's
persistent compilation cache at a per-user directory (`jaxclunk._cache`), so a compiled
solve is reused by later processes. And it has XLA's CPU client, when JAX creates it,
run a program's kernels in order on the calling thread instead of handing them around a
thread pool (`jaxclunk._runtime`: 2× faster for jaxclunk's loops of tiny kernels;
`JAXCLUNK_XLA_CPU_POOL=default` opts out).
"""

import jax

jax.config.update("jax_enable_x64", True)

from ._runtime import install as _install_runtime  # noqa: E402
from ._cache import enable_compilation_cache  # noqa: E402

_install_runtime()

enable_compilation_cache()

from .elements import Damper, GearMesh, Inertia, Shaft, Spring  # noqa: E402
from .model import Model  # noqa: E402
from .presets import at_second_gear  # noqa: E402
from .linear import Modes, modal_analysis, damping_ratios, undamped_modes  # noqa: E402
from .calibration import calibrate_damping  # noqa: E402

__all__ = [
    "Damper",
    "GearMesh",
    "Inertia",
    "Shaft",
    "Spring",
    "Model",
    "at_second_gear",
    "Modes",
    "modal_analysis",
    "damping_ratios",
    "undamped_modes",
    "calibrate_damping",
]
