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
    """Normalised (peak = +1) undamped mode shapes of the first `n_modes` elastic modes
    against the DOFs of `model`, one panel per mode."""
    from ..model.linear import normalised_shapes

    shapes = np.asarray(normalised_shapes(modes.mode_shapes))
    freqs = np.asarray(modes.frequencies_hz)
    n_modes = min(n_modes, shapes.shape[1])
    dofs = [d.replace("_", " ") for d in model.dof_names]
    fig, axes = plt.subplots(n_modes, 1, figsize=(9, 1.0 + 1.9 * n_modes), sharex=True, constrained_layout=True)
    axes = np.atleast_1d(axes)
    pos = np.arange(len(dofs))
    for r in range(n_modes):
        ax = axes[r]
        ax.bar(pos, shapes[:, r], color=["tab:blue" if v >= 0 else "tab:red" for v in shapes[:, r]], width=0.6)
        ax.plot(pos, shapes[:, r], color="k", lw=0.8, marker="o", ms=3)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylim(-1.15, 1.15)
        ax.set_ylabel("shape [-]")
        desc = f" — {descriptions[r]}" if descriptions is not None else ""
        ax.set_title(f"mode {r + 1}: {freqs[r]:.2f} Hz{desc}", fontsize=10, loc="left")
        ax.grid(True, axis="y", alpha=0.3)
    axes[-1].set_xticks(pos)
    axes[-1].set_xticklabels(dofs, rotation=30, ha="right")
    axes[-1].set_xlabel("degree of freedom (engine → vehicle)")
    fig.suptitle("Undamped mode shapes (angles, each scaled to peak +1)", fontsize=12)
    path = out_path(out_dir, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [str(path)]
