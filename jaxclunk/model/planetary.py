"""Planetary gear meshes: a gear meshing with a planet that rides on a carrier.

One degree of freedom per gear (the source's planetary model): the sun, the ring, the
carrier and each planet type are inertias of their own, and the planets of one type
(equally spaced, in phase) are lumped into one DOF. A mesh acts along its line of action,
with its own stiffness, damping and lash, exactly as a `GearMesh` does; what differs is
that the planet's axis moves with the carrier.

In the carrier's frame the gear turns by θ_a − θ_c and the planet by θ_p − θ_c about their
fixed centres, so the relative displacement along the line of action is

    external mesh (sun–planet, planet–planet):   x = r_a (θ_a − θ_c) + r_p (θ_p − θ_c),
    internal mesh (ring–planet):                 x = r_a (θ_a − θ_c) − r_p (θ_p − θ_c),

i.e. b = (r_a, ±r_p, −(r_a ± r_p)) over the nodes (gear, planet, carrier), with r the base
radii [m]. x = 0 for every mesh of a set gives the Willis equation: for a simple set of sun
s and ring r, (ω_s − ω_c)/(ω_r − ω_c) = −r_r/r_s = −z_r/z_s. A Ravigneaux (compound) set is
two suns, two planet types meshing with each other, one ring and one carrier, assembled
from the same element (`jaxclunk.model.gearbox`).

The stiffness k [N/m] and damping c [N s/m] of a lumped mesh are those of its N planets in
parallel (N times one mesh's); its lash δ [m] is the total clearance along the line of
action, and the contact law is the one of every lash element (`jaxclunk.model.contact`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._jax.validation import check_positive
from .elements import AbstractElement, Node, set_contact_properties


class PlanetaryMesh(AbstractElement):
    """Mesh of a gear (sun, ring or planet) with a planet on a carrier (module docstring).

    Nodes (gear, planet, carrier). `gear_radius` r_a and `planet_radius` r_p: base radii
    [m]; `internal` (static): True for a ring (internal teeth), False for an external mesh;
    `stiffness` k [N/m], `damping` c [N s/m], `lash` δ [m] or None.
    """

    name: str = eqx.field(static=True)
    nodes: tuple[Node, Node, Node] = eqx.field(static=True)
    internal: bool = eqx.field(static=True)
    gear_radius: ArrayLike
    planet_radius: ArrayLike
    stiffness: ArrayLike
    damping: ArrayLike
    lash: ArrayLike | None

    def __init__(self, name: str, gear: Node, planet: Node, carrier: Node, *, gear_radius, planet_radius,
                 stiffness, damping=0.0, lash=None, internal: bool = False):
        check_positive(f"element {name!r}: gear_radius", gear_radius)
        check_positive(f"element {name!r}: planet_radius", planet_radius)
        if not isinstance(internal, bool):
            raise ValueError(f"element {name!r}: internal must be True or False, got {internal!r}")
        if internal:
            import numpy as np

            from .._jax.validation import is_concrete

            if is_concrete((gear_radius, planet_radius)) and np.any(
                    np.asarray(gear_radius, dtype=float) <= np.asarray(planet_radius, dtype=float)):
                raise ValueError(f"element {name!r}: a ring (internal mesh) must be larger than its planet, got "
                                 f"gear_radius = {gear_radius} m, planet_radius = {planet_radius} m")
        set_contact_properties(self, name, stiffness, damping, lash)
        self.nodes = (gear, planet, carrier)
        self.internal = internal
        self.gear_radius = jnp.asarray(gear_radius, dtype=float)
        self.planet_radius = jnp.asarray(planet_radius, dtype=float)

    @property
    def deformation_unit(self) -> str:
        return "m"

    def b(self):
        sign = -1.0 if self.internal else 1.0
        r_a, r_p = self.gear_radius, self.planet_radius
        return jnp.stack([r_a, sign * r_p, -(r_a + sign * r_p)])
