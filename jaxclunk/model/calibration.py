"""Damping calibration: fit non-negative element damping coefficients to target modal
damping ratios.

Start: with mass-normalised undamped modes φ_r, the modal (light-damping) approximation
ζ_r ≈ φ_rᵀ C φ_r / (2 ω_r) = Σ_e c_e (b_eᵀ φ_r)² / (2 ω_r) is linear in the element
coefficients c_e, solved by non-negative least squares. Refinement: bounded
Gauss–Newton (scipy's trust-region-reflective `least_squares`, c ≥ 0) on the exact
ratios ζ_r = −Re λ_r / |λ_r| of the complex eigen-analysis, with the Jacobian from
`jax.jacfwd`. The fit is not unique when there are more elements than modes.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._jax.validation import check_finite
from .assembly import Model
from .elements import Damper
from .linear import damping_ratios, n_rigid_body_modes, undamped_modes


class Calibration(eqx.Module):
    """`model` with the fitted damping, `damping` {element name: c}, `achieved` ratios,
    `targets`, and `max_error` = max |achieved − target| [-]."""

    model: Model
    damping: dict
    achieved: np.ndarray
    targets: np.ndarray
    max_error: float


def _set_damping(model: Model, names, values) -> Model:
    idx = [model.element_index(n) for n in names]
    return eqx.tree_at(
        lambda m: [m.elements[i].damping for i in idx],
        model,
        [jnp.asarray(v) for v in values] if not isinstance(values, jax.Array) else list(values),
    )


def calibrate_damping(
    model: Model,
    targets,
    elements: list[str] | None = None,
    *,
    turbine_drag: float = 0.0,
    drag_node: str | int = 0,
    tol: float = 1e-6,
) -> Calibration:
    """Fit the damping of `elements` (default: every element with stiffness) so the
    elastic modes' damping ratios equal `targets` (fractions, ascending mode order).

    `turbine_drag` [N m s/rad] is held fixed as an absolute damper on `drag_node`.
    """
    targets = np.asarray(targets, dtype=float)
    n_el = model.n_dofs - n_rigid_body_modes(model)
    if targets.shape != (n_el,):
        raise ValueError(f"calibrate_damping: targets must have shape ({n_el},), got {targets.shape}")
    check_finite("calibrate_damping: targets", targets)
    if np.any(targets <= 0) or np.any(targets >= 1):
        raise ValueError(f"calibrate_damping: targets must lie in (0, 1), got {targets}")
    if elements is None:
        elements = [e.name for e in model.elements if not isinstance(e, Damper)]
    if not elements:
        raise ValueError("calibrate_damping: no elements to fit")
    for name in elements:
        model.element_index(name)  # raises a clear error for unknown names

    fixed = model
    if turbine_drag:
        fixed = model.with_elements(Damper("turbine_drag", drag_node, turbine_drag))

    def ratios(c):
        zeta, _ = damping_ratios(_set_damping(fixed, elements, list(c)))
        return zeta

    # Linear modal estimate, solved by NNLS.
    w2, phi = undamped_modes(fixed)
    nr = n_rigid_body_modes(fixed)
    omega = np.sqrt(np.clip(np.asarray(w2[nr:]), 0, None))
    phi = np.asarray(phi[:, nr:])
    B = np.asarray(fixed.deformation_matrix())
    idx = [fixed.element_index(n) for n in elements]
    modal_x = B[idx] @ phi  # (n_fit, n_modes): element deformation per mode
    A = (modal_x**2).T / (2 * omega[:, None])
    others = [i for i in range(len(fixed.elements)) if i not in idx]
    c_other = np.asarray(fixed.damping_vector())[others]
    base = ((B[others] @ phi) ** 2).T @ c_other / (2 * omega) if others else 0.0
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    import scipy.optimize  # on first use: a slow import every `import jaxclunk` would pay

    c0, _ = scipy.optimize.nnls(A / scale, targets - base)
    c0 = c0 / scale

    jac = jax.jit(jax.jacfwd(ratios))
    fun = jax.jit(ratios)
    res = scipy.optimize.least_squares(
        lambda c: np.asarray(fun(jnp.asarray(c))) - targets,
        c0,
        jac=lambda c: np.asarray(jac(jnp.asarray(c))),
        bounds=(0.0, np.inf),
        x_scale="jac",
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
        max_nfev=200,
    )
    c = np.clip(res.x, 0.0, None)
    fitted = _set_damping(model, elements, [float(v) for v in c])
    achieved = np.asarray(ratios(jnp.asarray(c)))
    err = float(np.max(np.abs(achieved - targets)))
    return Calibration(
        model=fitted,
        damping=dict(zip(elements, (float(v) for v in c))),
        achieved=achieved,
        targets=targets,
        max_error=err,
    )
