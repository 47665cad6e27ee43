"""The torsional model: elements (inertias, shafts, gear meshes with lash, springs, dampers),
their assembly into a `Model`, the contact laws of the lash, the second-gear preset, linear
(modal) analysis and damping calibration.
"""

from .elements import (
    AbstractElement as AbstractElement,
    Inertia as Inertia,
    Shaft as Shaft,
    GearMesh as GearMesh,
    Spring as Spring,
    Damper as Damper,
)
from .assembly import Model as Model
from .presets import (
    at_second_gear as at_second_gear,
    DOF_NAMES as DOF_NAMES,
    MESHES as MESHES,
    PUBLISHED_FREQUENCIES_HZ as PUBLISHED_FREQUENCIES_HZ,
    TARGET_DAMPING_RATIOS as TARGET_DAMPING_RATIOS,
    MODE_DESCRIPTIONS as MODE_DESCRIPTIONS,
)
from .linear import (
    Modes as Modes,
    modal_analysis as modal_analysis,
    damping_ratios as damping_ratios,
    undamped_modes as undamped_modes,
    normalised_shapes as normalised_shapes,
)
from .calibration import calibrate_damping as calibrate_damping
