"""The names a preset declares for its scenarios: the engine knows no preset, it asks the
scenario.

A `Vocabulary` (a static field of `jaxclunk.scenario.scenario.Scenario`) holds

* `meshes`: short names of lash elements, (label, element name) pairs: the metrics of
  the 10-DOF preset's `transmission_mesh` read `transmission.*`; a lash element without a
  label is named by its element name;
* `parameters`: named parameters of the preset, (name, parameter) pairs, where a
  parameter is an (accessor, unit, description) triple as in
  `jaxclunk.scenario.parameters.PARAMETERS` or a `Composite` (a shift's knots);
* `metric_classes`: (metric, class) pairs, how each metric varies with the parameters as
  measured on that preset ("smooth", "rough" or "chaotic", `jaxclunk.metrics.names`);
  a scenario whose metrics were not measured so declares none.

A driveline built from the element library has the empty vocabulary: its lash elements
go by their element names, its parameters by the generic and dotted names.
"""

from __future__ import annotations

import equinox as eqx


class Vocabulary(eqx.Module):
    """The preset names of a scenario (module docstring)."""

    meshes: tuple = ()
    parameters: tuple = ()
    metric_classes: tuple = ()

    def __check_init__(self):
        for field in ("meshes", "parameters", "metric_classes"):
            pairs = getattr(self, field)
            if not isinstance(pairs, tuple) or any(not (isinstance(p, tuple) and len(p) == 2) for p in pairs):
                raise ValueError(f"vocabulary: {field} must be a tuple of (name, value) pairs")

    def mesh_label(self, element_name: str) -> str:
        """The short name of the lash element `element_name` (itself if it has none)."""
        return {element: label for label, element in self.meshes}.get(element_name, element_name)

    def mesh_element(self, label: str) -> str:
        """The element name of the lash element labelled `label`."""
        return dict(self.meshes)[label]

    def parameter(self, name: str):
        """The parameter `name` of the preset, or None."""
        return dict(self.parameters).get(name)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.parameters)

    def metric_class(self, name: str) -> str:
        """The class of metric `name` measured on the preset: by full name, else by its
        last part; "" if the preset declares none."""
        classes = dict(self.metric_classes)
        return classes.get(name, classes.get(name.rsplit(".", 1)[-1], ""))

    def __repr__(self) -> str:  # by names only: stable across processes (program cache keys)
        return (f"Vocabulary(meshes={self.meshes!r}, parameters={self.parameter_names!r}, "
                f"metric_classes={self.metric_classes!r})")

    def extended(self, *, meshes=(), parameters=(), metric_classes=()) -> "Vocabulary":
        """A vocabulary with more names."""
        return Vocabulary(self.meshes + tuple(meshes), self.parameters + tuple(parameters),
                          self.metric_classes + tuple(metric_classes))
