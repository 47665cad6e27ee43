"""Torsional finite elements: inertias at the nodes and deformation elements between them.

Every deformation element maps the angles of its nodes θ_local [rad] to one generalised
deformation through a constant vector b,

    x = bᵀ θ_local,        ẋ = bᵀ θ̇_local,

carries a force (or torque) F(x, ẋ) along that deformation, and returns the node torques
τ_local = −b F. For a linear element F = k x + c ẋ, which assembles into the global
stiffness and damping matrices as k b bᵀ and c b bᵀ (the "local coordinate vector →
global coordinate vector" assembly). A gear mesh may carry a clearance (lash), in which
case its force follows a contact law instead (`jaxclunk.model.contact`).

Elements are `equinox.Module` pytrees: every numeric field is a leaf that can be
differentiated or carry a batch axis; names and node references are static.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._jax.validation import check_nonnegative, check_positive

Node = str | int


class Inertia(eqx.Module):
    """A rotating body, one degree of freedom: J θ̈ = Σ τ.

    Attributes: `name` (the DOF name), `inertia` J [kg m²].
    """

    name: str = eqx.field(static=True)
    inertia: ArrayLike

    def __init__(self, name: str, inertia: ArrayLike):
        check_positive(f"inertia {name!r}: inertia", inertia)
        self.name = name
        self.inertia = jnp.asarray(inertia, dtype=float)


class AbstractElement(eqx.Module):
    """A deformation element between nodes (see the module docstring).

    Subclasses provide `nodes`, `b()`, `stiffness` and `damping`; `lash` is None for
    elements without clearance.
    """

    name: eqx.AbstractVar[str]
    nodes: eqx.AbstractVar[tuple[Node, ...]]
    stiffness: eqx.AbstractVar[ArrayLike]
    damping: eqx.AbstractVar[ArrayLike]
    lash: eqx.AbstractVar[ArrayLike | None]

    @abc.abstractmethod
    def b(self):
        """The deformation vector b (x = bᵀ θ_local), one entry per node."""

    @property
    def deformation_unit(self) -> str:
        return "rad"

    @property
    def carries_stiffness(self) -> bool:
        """Whether the element holds its nodes together elastically (a friction element or a
        damper does not: it adds no stiffness and leaves a mechanism free)."""
        return True

    def effective_mass(self, *inertias):
        """m_eff = 1 / Σᵢ bᵢ²/Jᵢ [kg, or kg m² for an angle], the mass of the element's
        two-body (or n-body) impact along its deformation: the inertia that a unit force
        along x sees, with `inertias` Jᵢ [kg m²] of its nodes in order."""
        b = self.b()
        return 1.0 / sum(b[i] ** 2 / inertias[i] for i in range(len(inertias)))


class Shaft(AbstractElement):
    """Torsional spring-damper between two inertias: τ = k (θ_i − θ_j) + c (θ̇_i − θ̇_j).

    `stiffness` k [N m/rad], `damping` c [N m s/rad]; b = (1, −1).
    """

    name: str = eqx.field(static=True)
    nodes: tuple[Node, Node] = eqx.field(static=True)
    stiffness: ArrayLike
    damping: ArrayLike
    lash: None

    def __init__(self, name: str, node_i: Node, node_j: Node, stiffness, damping=0.0):
        check_positive(f"element {name!r}: stiffness", stiffness)
        check_nonnegative(f"element {name!r}: damping", damping)
        self.name = name
        self.nodes = (node_i, node_j)
        self.stiffness = jnp.asarray(stiffness, dtype=float)
        self.damping = jnp.asarray(damping, dtype=float)
        self.lash = None

    def b(self):
        return jnp.array([1.0, -1.0])


def set_contact_properties(element, name: str, stiffness, damping, lash) -> None:
    """Check and set the `name`, `stiffness` k [N/m] (> 0), `damping` c [N s/m] (≥ 0) and
    `lash` δ [m] (> 0, or None) of a mesh along its line of action (`GearMesh`,
    `jaxclunk.model.planetary.PlanetaryMesh`)."""
    check_positive(f"element {name!r}: stiffness", stiffness)
    check_nonnegative(f"element {name!r}: damping", damping)
    if lash is not None:
        check_positive(f"element {name!r}: lash", lash)
    element.name = name
    element.stiffness = jnp.asarray(stiffness, dtype=float)
    element.damping = jnp.asarray(damping, dtype=float)
    element.lash = None if lash is None else jnp.asarray(lash, dtype=float)


class GearMesh(AbstractElement):
    """Gear mesh along the line of action between a driving gear a and a driven gear b.

    Relative displacement x = r_a θ_a − r_b θ_b [m] with base radii r_a and r_b = n r_a
    (n = `ratio`), so b = (r_a, −r_b) and the linear stiffness matrix is k b bᵀ. Mesh
    force F = k x + c ẋ [N] without lash; with a total clearance δ = `lash` [m] the
    force follows the backlash contact law (`jaxclunk.model.contact`), in contact when
    |x| > δ/2.

    `base_radius` r_a [m], `ratio` n [-], `stiffness` k [N/m], `damping` c [N s/m],
    `lash` δ [m] or None.
    """

    name: str = eqx.field(static=True)
    nodes: tuple[Node, Node] = eqx.field(static=True)
    base_radius: ArrayLike
    ratio: ArrayLike
    stiffness: ArrayLike
    damping: ArrayLike
    lash: ArrayLike | None

    def __init__(
        self,
        name: str,
        driving: Node,
        driven: Node,
        *,
        base_radius,
        ratio,
        stiffness,
        damping=0.0,
        lash=None,
    ):
        check_positive(f"element {name!r}: base_radius", base_radius)
        check_positive(f"element {name!r}: ratio", ratio)
        set_contact_properties(self, name, stiffness, damping, lash)
        self.nodes = (driving, driven)
        self.base_radius = jnp.asarray(base_radius, dtype=float)
        self.ratio = jnp.asarray(ratio, dtype=float)

    @property
    def deformation_unit(self) -> str:
        return "m"

    def b(self):
        r_a = self.base_radius
        return jnp.stack([r_a, -self.ratio * r_a])


class Damper(AbstractElement):
    """Viscous damper from one inertia to ground: τ = −c θ̇ (b = (1,), no stiffness).

    `damping` c [N m s/rad]. Used for the turbine dynamic drag in linear analysis.
    """

    @property
    def carries_stiffness(self) -> bool:
        return False

    name: str = eqx.field(static=True)
    nodes: tuple[Node] = eqx.field(static=True)
    damping: ArrayLike
    stiffness: ArrayLike
    lash: None

    def __init__(self, name: str, node: Node, damping):
        check_nonnegative(f"element {name!r}: damping", damping)
        self.name = name
        self.nodes = (node,)
        self.damping = jnp.asarray(damping, dtype=float)
        self.stiffness = jnp.asarray(0.0)
        self.lash = None

    def b(self):
        return jnp.array([1.0])


class Spring(AbstractElement):
    """Torsional spring-damper from one inertia to ground: τ = −k θ − c θ̇ (b = (1,)).

    `stiffness` k [N m/rad], `damping` c [N m s/rad]. Grounds a chain (no rigid-body mode).
    """

    name: str = eqx.field(static=True)
    nodes: tuple[Node] = eqx.field(static=True)
    stiffness: ArrayLike
    damping: ArrayLike
    lash: None

    def __init__(self, name: str, node: Node, stiffness, damping=0.0):
        check_positive(f"element {name!r}: stiffness", stiffness)
        check_nonnegative(f"element {name!r}: damping", damping)
        self.name = name
        self.nodes = (node,)
        self.stiffness = jnp.asarray(stiffness, dtype=float)
        self.damping = jnp.asarray(damping, dtype=float)
        self.lash = None

    def b(self):
        return jnp.array([1.0])
