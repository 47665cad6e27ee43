"""Accumulators: states integrated alongside the mechanics, under the same error control.

The solved state is y = [y_base, a] (`jaxclunk.solve.state`): the twist-coordinate
state of `jaxclunk.solve.dynamics` followed by the accumulators a, whose rates
ȧ = rates(scenario, asm, t, y, ẏ_base, aux) depend on the assembled model, the whole
state and the vector field's output (aux = lash deformations x, ẋ, lash forces F and the accelerations). The
online clunk surrogates (`jaxclunk.metrics.surrogates.SurrogateRates`) and the energy
balance's works and dissipations (`jaxclunk.metrics.energy`) are accumulators; the solves
of this layer take any `AbstractAccumulator`.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array

from ..scenario.scenario import Scenario


class AbstractAccumulator(eqx.Module):
    """`atol`: absolute tolerance per accumulated state (its units); `rates`: ȧ;
    `metrics`: the named values of a final state y1; `metric_names`: their names, in
    order, for the lash elements `mesh_names`."""

    atol: eqx.AbstractVar[Array]

    @abc.abstractmethod
    def rates(self, scenario: Scenario, asm, t, y, dy, aux) -> Array:
        """ȧ at time t [s], from the assembled model `asm`
        (`jaxclunk.model.assembled`), the whole state y, the base state's rate dy and the
        vector field's `aux` (x, ẋ, F, accelerations)."""

    def metrics(self, scenario: Scenario, y1) -> dict:
        """{name: value} from the final state y1 (base state, then the accumulators)."""
        return {}

    def metric_names(self, mesh_names) -> tuple[str, ...]:
        """The keys of `metrics`, in its order."""
        return ()


class NoAccumulators(AbstractAccumulator):
    """No states: the dynamics alone."""

    atol: Array = eqx.field(default_factory=lambda: jnp.zeros(0))

    def rates(self, scenario, asm, t, y, dy, aux):
        return jnp.zeros(0, dtype=dy.dtype)
