"""Contact changes of the smoothed model from one solve, located on its dense output.

The smoothed law is smooth across the flanks, so its contact modes are geometric: per
lash element POS_CONTACT where x > δ/2, NEG_CONTACT where x < −δ/2, GAP otherwise, and a
contact change is a root of one of the guards

    g₊(t) = x(t) − δ/2,    g₋(t) = −x(t) − δ/2      (> 0: in contact on that flank).

Nothing in the dynamics changes there, so the solve need not stop (the event-driven loop
of `jaxclunk.solve.reference` restarts one solve per contact change). Instead:

1. One `diffeqsolve` of `jaxclunk.solve.smoothed.smoothed_problem` — the term, solver, controller and
   tolerances of `simulate`, with its accumulators, so that one solve also gives the
   online surrogates — saves the base state at t0 and after every accepted step (the
   accumulators only at t1).
2. Every accepted step is taken again from its saved start, with the same solver over the
   same [t₀, t₁], on the dynamics alone (all steps at once, `jax.vmap`; the accumulators
   never feed back, see `_retake_steps`). A step is a function of (t₀, t₁, y₀), so this
   rebuilds the solve's own dense interpolant on it; `interpolant_mismatch` reports the
   largest deviation of a re-taken end state from the saved one, in units of the error
   tolerance (atol + rtol |y|).
3. The dense output is linear in the states it is built from, so it is projected onto
   the lash deformations (x, ẋ) first. On each step and lash element `flank_crossings`
   splits x(t) at its extrema (roots of dx/dt of the interpolant, bracketed by the sign
   of dx/dt at `PIECES` + 1 equally spaced points of the step) into monotone pieces. On a
   monotone piece each guard has at most one root; where it changes sign, bisection
   locates the root to the resolution of t. The guards' signs at the step's ends come
   from the saved states, so a crossing belongs to exactly one step. A grazing contact
   — into and out of a flank within one step, both ends on the same side — gives two
   roots in one step; these are counted (`double_crossings`), and an interval between
   two such roots shorter than the step is what the event-driven loop, which compares
   the guards only at step ends, does not see.
4. The roots in time order give the transitions (time, modes before and after, ẋ), the
   time spent in each mode, and the same interpolants the dense samples every
   `sample_dt`: an `EventSolution`, so `jaxclunk.metrics.exact.clunk_metrics` and the figures
   take it unchanged.

Limit: two extrema of x within one of the `PIECES` parts of a step (x oscillating
within a fraction of a step the solver accepted) are not split, and a grazing contact
between them is missed.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._jax.exported import cached_program
from ..model.contact import GAP, NEG_CONTACT, POS_CONTACT
from ..scenario.scenario import Scenario
from .accumulators import NoAccumulators
from ..model.assembled import assemble
from .dynamics import deformations
from .options import SolverOptions, code_of, result_name
from .reference import REFERENCE_OPTIONS, EventSolution, Transition, bucket_size, padded, sample_grid
from .smoothed import lash_properties, mesh_names, smoothed_diffeqsolve, smoothed_problem
from .state import base_size, dynamics_part, unflatten

#: Parts of a step in which dx/dt is checked for a sign change (an extremum of x).
PIECES = 4


#: Bisection iterations: the bracket shrinks by 2⁻⁶⁰, to below the resolution of t.
BISECTIONS = 60


def _bisect(pred, lo, hi, pred_lo, iterations: int = BISECTIONS):
    """The point where the boolean `pred` (elementwise on arrays of t) switches from its
    value `pred_lo` at `lo` on [lo, hi]; `hi` where it does not switch."""

    def body(_, bracket):
        a, b = bracket
        mid = 0.5 * (a + b)
        same = pred(mid) == pred_lo
        return jnp.where(same, mid, a), jnp.where(same, b, mid)

    a, b = jax.lax.fori_loop(0, iterations, body, (lo, hi))
    return 0.5 * (a + b)


def flank_crossings(x_of, t_start, t_end, half, contact_start=None, contact_end=None, pieces: int = PIECES):
    """Every crossing of x(t) = +`half` and x(t) = −`half` on [t_start, t_end].

    `x_of(t)`: x at a scalar time t, differentiable in t (a step's interpolant);
    `contact_start`, `contact_end`: the guards' signs (g₊ > 0, g₋ > 0), shape (2,), at the
    ends, if known more exactly than from `x_of` (the saved step states). Returns
    (times, onset), each of shape (2·pieces, 2): column 0 the positive flank, column 1
    the negative one, one row per monotone piece of x; `times` [s] is NaN where the piece
    holds no crossing, `onset` is True where the guard becomes positive (x enters contact).
    """
    theta = jnp.arange(pieces + 1) / pieces
    grid = (t_start + (t_end - t_start) * theta).at[-1].set(t_end)
    x_vec = jax.vmap(x_of)

    def rising(t):
        shape = t.shape
        t = t.reshape(-1)
        return (jax.vmap(lambda s: jax.jvp(x_of, (s,), (jnp.ones_like(s),))[1])(t) > 0).reshape(shape)

    up = rising(grid)
    extremum = _bisect(rising, grid[:-1], grid[1:], up[:-1])
    extremum = jnp.where(up[:-1] != up[1:], extremum, grid[1:])
    ends = jnp.concatenate([jnp.stack([grid[:-1], extremum], axis=1).reshape(-1), grid[-1:]])
    side = jnp.array([1.0, -1.0])

    def in_contact(t):  # t: (..., 2), column k on flank k
        return side * x_vec(t.reshape(-1)).reshape(t.shape) - half > 0

    contact = in_contact(jnp.broadcast_to(ends[:, None], (ends.shape[0], 2)))
    if contact_start is not None:
        contact = contact.at[0].set(contact_start)
    if contact_end is not None:
        contact = contact.at[-1].set(contact_end)
    lo = jnp.broadcast_to(ends[:-1, None], contact[1:].shape)
    hi = jnp.broadcast_to(ends[1:, None], contact[1:].shape)
    roots = _bisect(in_contact, lo, hi, contact[:-1])
    changed = contact[:-1] != contact[1:]
    return jnp.where(changed, roots, jnp.nan), contact[1:]


def _lash_state(asm, y):
    """[x, ẋ] of the lash elements (2 n_lash) from a state y (base state first), with
    the assembled model `asm`."""
    s = unflatten(asm.n_dofs, y)
    x, xd = deformations(asm, s.q, s.qd)
    return jnp.concatenate([asm.at_lash(x), asm.at_lash(xd)])


def _as_in_diffeqsolve(solver, controller):
    """The solver as `diffrax.diffeqsolve` runs it: an implicit solver's root finder takes
    the step-size controller's rtol, atol and norm. The implicit solvers of `SolverOptions`
    are built with diffrax's default root finder, which leaves all three to the controller
    (`diffrax.with_stepsize_controller_tols`); diffeqsolve puts them in place of the
    placeholders, and so does this. A tolerance the root finder was given (a number, or a
    callable norm) is kept, as diffeqsolve keeps it."""
    if not isinstance(solver, diffrax.AbstractImplicitSolver):
        return solver
    finder = solver.root_finder
    given = {"rtol": _is_number(finder.rtol), "atol": _is_number(finder.atol), "norm": callable(finder.norm)}
    names = [n for n in ("rtol", "atol", "norm") if not given[n]]
    return eqx.tree_at(lambda s: tuple(getattr(s.root_finder, n) for n in names), solver,
                       tuple(getattr(controller, n) for n in names))


def _is_number(value) -> bool:
    """A tolerance given as a number or an array (not diffrax's placeholder for the controller's)."""
    return isinstance(value, (int, float, np.generic, np.ndarray, jax.Array))


def _base_state(t, y, args):
    scenario, _ = args
    return dynamics_part(scenario.model.n_dofs, y)


def _geometric_modes(x, half):
    """The smoothed law's contact modes at lash deformations x: POS_CONTACT where
    x > δ/2, NEG_CONTACT where x < −δ/2, GAP otherwise."""
    return jnp.where(x > half, POS_CONTACT, jnp.where(x < -half, NEG_CONTACT, GAP))


@cached_program
@eqx.filter_jit
def _solve_steps(scenario: Scenario, extra, options: SolverOptions):
    """The smoothed solve, saving the base state at t0 and after every accepted step:
    (step times, step states, modes at t0, `extra.metrics` at t1, result code, steps,
    accepted steps)."""
    saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(t0=True, steps=True, fn=_base_state), diffrax.SubSaveAt(t1=True)])
    sol = smoothed_diffeqsolve(scenario, extra, options, saveat)
    asm = assemble(scenario.model)
    x0 = _lash_state(asm, sol.ys[0][0])[: len(scenario.model.lash_elements)]
    modes0 = _geometric_modes(x0, 0.5 * asm.lash)
    return (sol.ts[0], sol.ys[0], modes0, extra.metrics(scenario, sol.ys[1][0]), code_of(sol.result),
            sol.stats["num_steps"], sol.stats["num_accepted_steps"])


@cached_program
@eqx.filter_jit
def _retake_steps(scenario: Scenario, options: SolverOptions, t_start, t_end, y_start, y_end, sample_step, sample_t):
    """Steps k re-taken from the base states (t_start[k], y_start[k]) to t_end[k]: their
    crossings (times, onset, ẋ: shape (n, n_lash, 2·PIECES, 2)), the largest deviation of
    each re-taken end state from `y_end` in tolerance units, and the base state at the
    sample times `sample_t`, each in the step `sample_step`.

    The dynamics alone are re-taken: the accumulators never feed back, so a Rosenbrock
    step's base components do not depend on them (its stage matrix is block-triangular,
    `jaxclunk.solve.stage_matrix`); an implicit Runge–Kutta step's Newton iterations stop on a
    test that includes them, so its re-taken step agrees to within that test."""
    term, solver, controller, _, args = smoothed_problem(scenario, NoAccumulators(), options)
    asm = args[1]
    solver = _as_in_diffeqsolve(solver, controller)
    n_lash = len(scenario.model.lash_elements)
    half = 0.5 * lash_properties(scenario, asm)[0]

    def retake(t0, t1, y0):
        state = solver.init(term, t0, t1, y0, args)
        y1, _, info, _, _ = solver.step(term, t0, t1, y0, args, state, False)
        return y1, info

    y1, info = jax.vmap(retake)(t_start, t_end, y_start)
    scale = controller.atol + controller.rtol * jnp.abs(y_end)
    mismatch = jnp.max(jnp.abs(y1 - y_end) / scale, axis=1)
    # the dense output is linear in its data: project it onto [x, ẋ]
    P = jax.jacfwd(lambda y: _lash_state(asm, y))(y_start[0])
    lash_info = jax.tree.map(lambda a: a @ P.T, info)

    def interpolant(data, t0, t1):
        return solver.interpolation_cls(t0=t0, t1=t1, **data)

    def step_crossings(data, t0, t1, z0, z1):
        interp = interpolant(data, t0, t1)

        def one(j):
            ends = [jnp.stack([_geometric_modes(z[j], half[j]) == mode for mode in (POS_CONTACT, NEG_CONTACT)])
                    for z in (z0, z1)]
            times, onset = flank_crossings(lambda t: interp.evaluate(t)[j], t0, t1, half[j], *ends)
            xd = jax.vmap(lambda t: interp.evaluate(t)[n_lash + j])(jnp.nan_to_num(times).reshape(-1))
            return times, onset, xd.reshape(times.shape)

        return [jnp.stack(v) for v in zip(*(one(j) for j in range(n_lash)))]

    z_start = y_start @ P.T
    z_end = y_end @ P.T
    times, onset, velocity = jax.vmap(step_crossings)(lash_info, t_start, t_end, z_start, z_end)

    def sample(k, t):
        data = jax.tree.map(lambda a: a[k], info)
        return interpolant(data, t_start[k], t_end[k]).evaluate(t)

    samples = jax.vmap(sample)(sample_step, sample_t)
    return times, onset, velocity, mismatch, samples


def _in_order(values: dict, names) -> dict:
    """`values` as floats, keys in the order of `names` first (a program's output dict
    comes back with its keys sorted)."""
    rank = {name: i for i, name in enumerate(names)}
    return {k: float(values[k]) for k in sorted(values, key=lambda k: (rank.get(k, len(rank)), k))}


def _mode_change(flank: int, onset: bool) -> tuple[int, int]:
    contact = POS_CONTACT if flank == 0 else NEG_CONTACT
    return (GAP, contact) if onset else (contact, GAP)


def crossing_solve(
    scenario: Scenario,
    *,
    options: SolverOptions | None = None,
    sample_dt: float = 1e-4,
    extra=None,
) -> EventSolution:
    """The smoothed model of `scenario` in one solve, its |x| = δ/2 crossings located
    on the solver's dense output (module docstring), as an `EventSolution` (law
    "smoothed", one segment).

    `options`: solver and tolerances of the solve (default
    `jaxclunk.solve.reference.REFERENCE_OPTIONS`, as the event-driven loop); `sample_dt` [s]:
    interval of the dense samples; `extra`: accumulators integrated with the state under
    error control, with `metrics(scenario, y1)` of the final state (e.g.
    `jaxclunk.metrics.surrogates.SurrogateRates`: one solve gives the clunk metrics and the online
    surrogates), reported as the solution's `surrogates`. Diagnostics in
    `info`: `double_crossings` (grazing contacts within one step), `interpolant_mismatch`,
    `mode_inconsistencies` (a crossing that does not follow from the previous mode: 0
    unless a crossing was missed), `n_accepted`.
    """
    options = REFERENCE_OPTIONS if options is None else options
    if not isinstance(options, SolverOptions):
        raise ValueError(f"crossing_solve: options must be a SolverOptions, got {type(options).__name__}")
    if not (isinstance(sample_dt, (int, float)) and np.isfinite(sample_dt) and sample_dt > 0):
        raise ValueError(f"crossing_solve: sample_dt must be a positive number of seconds, got {sample_dt!r}")
    extra = NoAccumulators() if extra is None else extra
    m = scenario.model
    names = mesh_names(scenario)
    n_base = base_size(m.n_dofs)
    t0, t1 = float(scenario.t0), float(scenario.t1)
    grid = sample_grid(t0, t1, sample_dt)

    step_ts, step_ys, modes, accumulated, code, n_steps, n_accepted = _solve_steps(scenario, extra, options)
    n = int(n_accepted)
    step_ts = np.asarray(step_ts)[: n + 1]
    step_ys = np.asarray(step_ys)[: n + 1]
    t_last = float(step_ts[-1])
    modes = [int(v) for v in np.asarray(modes)]

    n_lash = len(names)
    transitions: list[Transition] = []
    ys = np.full((grid.shape[0], n_base), np.nan)
    info = {"n_accepted": n, "double_crossings": 0, "interpolant_mismatch": 0.0, "mode_inconsistencies": 0}
    if n > 0:
        size = bucket_size(n)
        pad = lambda a: jnp.asarray(padded(a, size))  # noqa: E731
        covered = grid <= t_last
        n_covered = int(np.sum(covered))
        sample_step = np.clip(np.searchsorted(step_ts[1:], grid[covered]), 0, n - 1)
        times, onset, velocity, mismatch, samples = _retake_steps(
            scenario, options, pad(step_ts[:-1]), pad(step_ts[1:]), pad(step_ys[:-1]), pad(step_ys[1:]),
            jnp.asarray(padded(sample_step)), jnp.asarray(padded(grid[covered])),
        )
        times, onset, velocity = (np.asarray(a)[:n] for a in (times, onset, velocity))
        ys[covered] = np.asarray(samples)[:n_covered]
        info["interpolant_mismatch"] = float(np.max(np.asarray(mismatch)[:n]))
        found = np.isfinite(times)
        info["double_crossings"] = int(np.sum(np.sum(found, axis=2) >= 2))
        k, j, _, flank = np.nonzero(found)
        t_found, onset_found, velocity_found = times[found], onset[found], velocity[found]
        current = list(modes)
        for i in np.lexsort((j, t_found)):  # in time, ties in mesh order
            before, after = _mode_change(int(flank[i]), bool(onset_found[i]))
            if before != current[j[i]]:
                info["mode_inconsistencies"] += 1
            current[j[i]] = after
            transitions.append(Transition(float(t_found[i]), names[j[i]], before, after, float(velocity_found[i])))

    mode_samples = np.zeros((grid.shape[0], n_lash), dtype=int)
    mode_time = {name: {} for name in names}
    for jj, name in enumerate(names):
        trans = [tr for tr in transitions if tr.mesh == name]
        t_marks = np.array([t0] + [tr.t for tr in trans] + [t_last])
        seq = [modes[jj]] + [tr.after for tr in trans]
        for mode, a, b in zip(seq, t_marks[:-1], t_marks[1:]):
            mode_time[name][mode] = mode_time[name].get(mode, 0.0) + float(b - a)
        mode_samples[:, jj] = np.asarray(seq)[np.searchsorted(t_marks[1:-1], grid, side="right")]

    return EventSolution(
        ts=grid,
        ys=ys,
        modes=mode_samples,
        transitions=transitions,
        mode_time=mode_time,
        result=result_name(code),
        n_segments=1,
        n_steps=int(n_steps),
        law="smoothed",
        mesh_names=names,
        surrogates=_in_order(accumulated, extra.metric_names(names)) if accumulated else None,
        info=info,
    )
