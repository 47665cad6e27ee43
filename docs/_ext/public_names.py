"""Griffe extension for the API pages: a public name re-exported from a submodule of the same name.

`jaxclunk/__init__.py` has `from .simulate import simulate as simulate`. At run time
`jaxclunk.simulate` is then the function, but griffe lets the submodule `jaxclunk/simulate.py`
take the package member's place (its docs call this "member-submodule name shadowing"), so
`::: jaxclunk.simulate` would document the module. This extension puts the re-exported object
back under the package's name and points the package's other aliases into that submodule
(e.g. `jaxclunk.Simulation`) at their objects directly. Where no submodule shadows a
re-exported name it changes nothing, so it keeps working however the package is laid out.
"""

from __future__ import annotations

from typing import Any

import griffe


class PublicNames(griffe.Extension):
    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        for name, member in list(pkg.members.items()):
            if member.is_alias or not member.is_module:
                continue
            # shadowed: the package's __init__ imported `name` from the submodule `name`
            if pkg.imports.get(name) != f"{member.path}.{name}" or name not in member.members:
                continue
            prefix = member.path + "."
            for other in list(pkg.members.values()):
                if other.is_alias and other.target_path.startswith(prefix):
                    other.target = member.get_member(other.target_path[len(prefix):])
            del pkg.members[name]
            pkg.set_member(name, griffe.Alias(name, member.members[name], parent=pkg))

    # the name of the same hook in griffe < 1.14 (the operation is idempotent)
    on_package_loaded = on_package
