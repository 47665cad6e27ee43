"""Figure of the driveline's mode shapes (the modal analysis of `jaxclunk.model.linear`).
"""

from __future__ import annotations

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .layout import (
    DPI,
    out_path,
)


# --- linear modes ----------------------------------------------------------------------
def plot_mode_shapes(model, modes, out_dir, *, n_modes: int = 5, descriptions=None,
                     name: str = "mode_shapes") -> list[str]:
    """Undamped mode shapes of the first `n_modes` elastic modes against the DOFs of
    `model`, one panel per mode, each DOF's modal angle referred to the speed of the last DOF
    (the wheel hubs and vehicle of the preset): divided by its speed ratio in the rigid-body
    mode (`Model.rigid_body_mode`, 1 at the last DOF), so that a rigid motion reads 1 at
    every DOF whatever the gear ratios between them; each mode then scaled to peak +1."""
    from ..model.linear import normalised_shapes

    shapes = np.asarray(modes.mode_shapes)
    rho = np.asarray(model.rigid_body_mode(), dtype=float)
    if shapes.ndim != 2 or shapes.shape[0] != rho.shape[0]:
        raise ValueError(f"plot_mode_shapes: modes must have one row per DOF of model ({rho.shape[0]}), "
                         f"got mode shapes of shape {shapes.shape}")
    if np.any(np.abs(rho) < 1e-12):
        raise ValueError("plot_mode_shapes: model has a DOF that does not move in the rigid-body mode, "
                         "so its angle cannot be referred to the last DOF's shaft")
    shapes = np.asarray(normalised_shapes(shapes / rho[:, None]))
    freqs = np.asarray(modes.frequencies_hz)
    n_modes = min(n_modes, shapes.shape[1])
    dofs = [d.replace("_", " ") for d in model.dof_names]
    ref = ", ".join(d for d, r in zip(dofs, rho) if abs(r - 1.0) < 1e-9)  # the DOFs at speed ratio 1
    fig, axes = plt.subplots(n_modes, 1, figsize=(9, 1.0 + 1.9 * n_modes), sharex=True, constrained_layout=True)
    axes = np.atleast_1d(axes)
    pos = np.arange(len(dofs))
    for r in range(n_modes):
        ax = axes[r]
        ax.bar(pos, shapes[:, r], color=["tab:blue" if v >= 0 else "tab:red" for v in shapes[:, r]], width=0.6)
        ax.plot(pos, shapes[:, r], color="k", lw=0.8, marker="o", ms=3)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylim(-1.15, 1.15)
        ax.set_ylabel("θᵢ / ρᵢ [-]")
        desc = f" — {descriptions[r]}" if descriptions is not None else ""
        ax.set_title(f"mode {r + 1}: {freqs[r]:.2f} Hz{desc}", fontsize=10, loc="left")
        ax.grid(True, axis="y", alpha=0.3)
    axes[-1].set_xticks(pos)
    axes[-1].set_xticklabels(dofs, rotation=30, ha="right")
    axes[-1].set_xlabel("degree of freedom (engine → vehicle)")
    fig.suptitle(f"Undamped mode shapes, each angle θᵢ referred to the speed of the {ref}: θᵢ / ρᵢ\n"
                 f"(ρᵢ the speed ratio of DOF i in the rigid-body mode, so a rigid motion reads 1 everywhere; "
                 f"each mode scaled to peak +1)", fontsize=10)
    path = out_path(out_dir, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [str(path)]
