"""Friction elements: a multi-plate clutch between two members and a band brake that holds a
member to the transmission case.

A friction element is a deformation element whose deformation rate is the slip speed,
v = bᵀ θ̇_local [rad/s] (b = (1, −1) for a clutch, (1,) for a band: the case does not
turn), and whose torque follows a friction law (`jaxclunk.model.friction`) instead of
k x + c ẋ: it adds no stiffness and no damping to the assembled matrices, so a slipping
element leaves its members free, and a locked one is a constraint (`jaxclunk.model.constraints.locked`).

Torque capacity per unit friction coefficient at apply pressure p [Pa]:

    C(p) = n R A p     [N m],

with `piston_area` A [m²], mean `friction_radius` R [m] and `n_faces` n friction faces (two
per friction plate). The band is written in the same terms: A the servo piston's area, R the
drum radius, n its effective number of faces (the band's self-energising wrap, e^{μβ} − 1 for
a wrap angle β, folded into n at the nominal μ).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._jax.validation import check_positive
from .elements import AbstractElement, Node
from .friction import FrictionCoefficient


class AbstractFrictionElement(AbstractElement):
    """A clutch or band (module docstring): `piston_area` A [m²], `friction_radius` R [m],
    `n_faces` n [-], `friction` μ(v)."""

    piston_area: eqx.AbstractVar[ArrayLike]
    friction_radius: eqx.AbstractVar[ArrayLike]
    n_faces: eqx.AbstractVar[ArrayLike]
    friction: eqx.AbstractVar[FrictionCoefficient]

    @property
    def carries_stiffness(self) -> bool:
        return False

    def capacity(self, pressure):
        """C(p) = n R A p [N m] per unit μ at apply pressure `pressure` [Pa] (negative
        pressures give no capacity)."""
        return self.n_faces * self.friction_radius * self.piston_area * jnp.maximum(pressure, 0.0)

    def torque_capacity(self, pressure):
        """μ_s C(p) [N m]: the most torque the element holds stuck at `pressure` [Pa]."""
        return self.friction.static * self.capacity(pressure)


def check_friction_fields(name, piston_area, friction_radius, n_faces, friction) -> None:
    """The checks of a friction element's fields: a positive area, radius and face count (a
    clutch with no capacity), and a valid μ(v)."""
    check_positive(f"element {name!r}: piston_area", piston_area)
    check_positive(f"element {name!r}: friction_radius", friction_radius)
    check_positive(f"element {name!r}: n_faces", n_faces)
    if not isinstance(friction, FrictionCoefficient):
        raise ValueError(f"element {name!r}: friction must be a FrictionCoefficient, got {friction!r}")
    friction.__check_init__()


def _friction_fields(self, name, piston_area, friction_radius, n_faces, friction):
    check_friction_fields(name, piston_area, friction_radius, n_faces, friction)
    self.name = name
    self.piston_area = jnp.asarray(piston_area, dtype=float)
    self.friction_radius = jnp.asarray(friction_radius, dtype=float)
    self.n_faces = jnp.asarray(n_faces, dtype=float)
    self.friction = friction
    self.stiffness = jnp.asarray(0.0)
    self.damping = jnp.asarray(0.0)
    self.lash = None


class Clutch(AbstractFrictionElement):
    """Multi-plate friction clutch between two members: slip v = θ̇_i − θ̇_j [rad/s],
    b = (1, −1); the torque T acts as −T on i and +T on j."""

    name: str = eqx.field(static=True)
    nodes: tuple[Node, Node] = eqx.field(static=True)
    piston_area: ArrayLike
    friction_radius: ArrayLike
    n_faces: ArrayLike
    friction: FrictionCoefficient
    stiffness: ArrayLike
    damping: ArrayLike
    lash: None

    def __init__(self, name: str, node_i: Node, node_j: Node, *, piston_area, friction_radius, n_faces,
                 friction: FrictionCoefficient | None = None):
        _friction_fields(self, name, piston_area, friction_radius, n_faces,
                         FrictionCoefficient() if friction is None else friction)
        self.nodes = (node_i, node_j)

    def b(self):
        return jnp.array([1.0, -1.0])


class BandBrake(AbstractFrictionElement):
    """Band brake holding one member to the transmission case: slip v = θ̇ [rad/s],
    b = (1,); the torque T acts as −T on the member."""

    name: str = eqx.field(static=True)
    nodes: tuple[Node] = eqx.field(static=True)
    piston_area: ArrayLike
    friction_radius: ArrayLike
    n_faces: ArrayLike
    friction: FrictionCoefficient
    stiffness: ArrayLike
    damping: ArrayLike
    lash: None

    def __init__(self, name: str, node: Node, *, piston_area, friction_radius, n_faces,
                 friction: FrictionCoefficient | None = None):
        _friction_fields(self, name, piston_area, friction_radius, n_faces,
                         FrictionCoefficient() if friction is None else friction)
        self.nodes = (node,)

    def b(self):
        return jnp.array([1.0])
