"""jaxclunk: differentiable, batched driveline clunk and shuffle simulation.

Importing the package switches JAX to float64 (`jax_enable_x64`): the metrics hinge on
µm-scale mesh deflections riding on angles of ~1000 rad. It also points JAX's
persistent compilation cache at a per-user directory (`jaxclunk._cache`), so a compiled
solve is reused by later processes.
"""

import jax

jax.config.update("jax_enable_x64", True)

from ._cache import enable_compilation_cache  # noqa: E402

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
