"""Baselines for benchmarks/transient.py — the exact (non-smooth) model integrated by
scipy's Radau with event location and restarts (`ScipyRadauExact`) — and for
benchmarks/batch.py — the smoothed model with the online surrogates, one Radau solve
per variant (`ScipyRadauSmoothed`, at the end of this docstring).

The model is jaxclunk's own: the right-hand side is `jaxclunk.solve.dynamics.vector_field`
with the exact lash force of the current contact modes
(`jaxclunk.solve.reference.mode_lash_force(s, "exact", modes)`), jitted with `jax.jit` and
called from scipy with numpy arrays; the Jacobian is `jax.jacfwd` of the same
function, jitted, passed to Radau's `jac=`. The contact guards are
`jaxclunk.solve.reference._guards(s, "exact", y, modes)`, one scipy terminal event per guard
(direction −1: a guard crossing zero downward ends the mode, as in
`jaxclunk.model.contact.exact_mode_guards`); at an event the modes switch by
`jaxclunk.model.contact.next_mode` and `solve_ivp` restarts from the located event state.
Same rtol and per-component atol vector as jaxclunk (`SolverOptions`), same start
state (`quasi_static_state`) and initial modes (`_initial_modes`).

The modes are a traced argument, so each jitted function compiles once; `warm_up`
compiles them before anything is timed.

`ScipyRadauSmoothed` integrates the state and right-hand side of
`jaxclunk.solve.smoothed.integrate` (`smoothed_field`: `vector_field` with the smoothed law,
then the surrogate rates), rhs and `jax.jacfwd` Jacobian jitted once for all variants
of a sweep (the scenario is a jit argument).
"""

from __future__ import annotations

import dataclasses
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import jaxclunk  # noqa: F401  (float64)
from jaxclunk.model import contact
from jaxclunk.model.contact import GAP
from jaxclunk.model.assembled import assemble
from jaxclunk.solve import deformations, quasi_static_state, unflatten, vector_field
from jaxclunk.solve.reference import Transition, _guards, _initial_modes, mode_lash_force
from jaxclunk.solve.smoothed import lash_properties, mesh_names
from jaxclunk.solve.options import SolverOptions


@dataclasses.dataclass
class ScipySolution:
    transitions: list
    t_final: float
    y_final: np.ndarray
    status: str
    n_segments: int
    n_steps: int  # accepted steps, summed over segments
    nfev: int  # RHS calls reported by scipy (no finite-difference Jacobians: jac= given)
    njev: int
    nlu: int
    rhs_calls: int  # RHS calls counted in the wrapper (cross-check of nfev)
    guard_evals: int  # distinct (t, y) at which the guard vector was evaluated
    mode_time: dict  # mesh -> {mode: time [s]}
    wall: float  # seconds, integration loop only


class ScipyRadauExact:
    """Jitted rhs / Jacobian / guards of scenario `s` for the exact law."""

    def __init__(self, s, options: SolverOptions | None = None):
        self.s = s
        self.options = SolverOptions() if options is None else options
        m = s.model
        self.n = m.n_dofs
        self.names = mesh_names(s)
        self.lash_idx = np.array(m.lash_elements)
        self.n_guards = 2 * len(m.lash_elements)

        asm = assemble(m)

        def f(t, y, modes):
            return vector_field(s, t, y, mode_lash_force(s, asm, "exact", modes), assembled=asm)[0]

        def g(y, modes):
            return jnp.stack(_guards(s, asm, "exact", y, modes, None))

        def xdot(y):
            st = unflatten(m.n_dofs, y)
            return deformations(asm, st.q, st.qd)[1][self.lash_idx]

        self._f_raw = f
        self._f = jax.jit(f)
        self._jac = jax.jit(jax.jacfwd(f, argnums=1))
        self._g = jax.jit(g)
        self._xdot = jax.jit(xdot)
        self.atol = np.asarray(self.options.atol_vector(m.n_dofs))
        self.rtol = float(self.options.rtol)

    def initial(self):
        y0, _ = quasi_static_state(self.s)
        y0 = np.asarray(y0, dtype=np.float64)
        modes = [int(v) for v in _initial_modes(self.s, "exact", jnp.asarray(y0))]
        return y0, modes

    def warm_up(self):
        y0, modes = self.initial()
        md = np.asarray(modes, dtype=np.int64)
        t = np.asarray(0.0)
        np.asarray(self._f(t, y0, md))
        np.asarray(self._jac(t, y0, md))
        np.asarray(self._g(y0, md))
        np.asarray(self._xdot(y0))

    def per_call_cost(self, calls: int = 200, batches: int = 5) -> dict:
        """Wall µs per call from numpy of the jitted rhs, Jacobian and guards (as the
        scipy wrappers call them; fastest of `batches` batches, the machine is shared),
        and µs per rhs evaluation inside one compiled XLA loop (no Python dispatch):
        how much of the baseline is call overhead."""
        y0, modes = self.initial()
        md = np.asarray(modes, dtype=np.int64)
        t = np.asarray(0.1)
        fns = {
            "rhs": lambda: np.asarray(self._f(t, y0, md)),
            "jac": lambda: np.asarray(self._jac(t, y0, md)),
            "guards": lambda: np.asarray(self._g(y0, md)),
        }
        out = {}
        for name, fn in fns.items():
            fn()
            per = []
            for _ in range(batches):
                start = time.perf_counter()
                for _ in range(calls):
                    fn()
                per.append((time.perf_counter() - start) / calls * 1e6)
            out[name] = float(np.min(per))
        f = self._f_raw
        n_loop = 2000

        @jax.jit
        def loop(y):
            def body(i, y):
                return y + 1e-12 * f(i * 1e-6, y, jnp.asarray(md))

            return jax.lax.fori_loop(0, n_loop, body, y)

        yj = jnp.asarray(y0)
        loop(yj).block_until_ready()
        per = []
        for _ in range(batches):
            start = time.perf_counter()
            loop(yj).block_until_ready()
            per.append((time.perf_counter() - start) / n_loop * 1e6)
        out["rhs_in_xla_loop"] = float(np.min(per))
        return out

    def cache_sizes(self):
        """Number of compiled versions of each jitted function (1 each if no retracing)."""
        return {k: getattr(self, k)._cache_size() for k in ("_f", "_jac", "_g", "_xdot")}

    def solve(self, *, first_step: float | None = None, max_events: int = 20000) -> ScipySolution:
        s = self.s
        t0, t1 = float(s.t0), float(s.t1)
        y, modes = self.initial()
        counters = {"rhs": 0, "guard": 0}
        transitions: list[Transition] = []
        mode_time = {name: {} for name in self.names}
        n_segments = n_steps = nfev = njev = nlu = 0
        status = "successful"
        first_step = self.options.dt0 if first_step is None else first_step
        t = t0
        start = time.perf_counter()
        while t < t1:
            md = np.asarray(modes, dtype=np.int64)

            def fun(tt, yy, md=md):
                counters["rhs"] += 1
                return np.asarray(self._f(np.asarray(tt, dtype=np.float64), yy, md))

            def jac(tt, yy, md=md):
                return np.asarray(self._jac(np.asarray(tt, dtype=np.float64), yy, md))

            # scipy evaluates every event function at each step on the same (t, y):
            # evaluate the guard vector once per distinct point.
            cache = {"key": None, "val": None}

            def guards(tt, yy, md=md, cache=cache):
                key = (float(tt), yy.tobytes())
                if cache["key"] != key:
                    counters["guard"] += 1
                    cache["val"] = np.asarray(self._g(yy, md))
                    cache["key"] = key
                return cache["val"]

            events = []
            for k in range(self.n_guards):

                def ev(tt, yy, k=k):
                    return guards(tt, yy)[k]

                ev.terminal = True
                ev.direction = -1
                events.append(ev)

            sol = solve_ivp(
                fun,
                (t, t1),
                y,
                method="Radau",
                rtol=self.rtol,
                atol=self.atol,
                jac=jac,
                events=events,
                first_step=min(first_step, t1 - t),
            )
            n_segments += 1
            n_steps += len(sol.t) - 1
            nfev += sol.nfev
            njev += sol.njev
            nlu += sol.nlu
            t_end = float(sol.t[-1])
            for name, mode in zip(self.names, modes):
                mode_time[name][mode] = mode_time[name].get(mode, 0.0) + (t_end - t)
            if sol.status == -1:
                status = f"failed: {sol.message}"
                y = sol.y[:, -1]
                t = t_end
                break
            if sol.status == 0:  # reached t1
                y = sol.y[:, -1]
                t = t1
                break
            # terminal event: the one located at t_end
            fired = [k for k in range(self.n_guards) if len(sol.t_events[k])]
            if len(fired) != 1:
                # two guards at the same located time: take them in index order
                fired = fired[:1]
            k = fired[0]
            t = float(sol.t_events[k][0])
            y = np.asarray(sol.y_events[k][0])
            j, guard = divmod(k, 2)
            vel = float(np.asarray(self._xdot(y))[j])
            new = contact.next_mode(modes[j], guard, None)
            transitions.append(Transition(t, self.names[j], int(modes[j]), int(new), vel))
            modes = list(modes)
            modes[j] = new
            if len(transitions) >= max_events:
                status = "max_events_reached"
                break
        wall = time.perf_counter() - start
        return ScipySolution(
            transitions=transitions,
            t_final=t,
            y_final=np.asarray(y),
            status=status,
            n_segments=n_segments,
            n_steps=n_steps,
            nfev=nfev,
            njev=njev,
            nlu=nlu,
            rhs_calls=counters["rhs"],
            guard_evals=counters["guard"],
            mode_time=mode_time,
            wall=wall,
        )


class ScipyRadauSmoothed:
    """scipy Radau on jaxclunk's smoothed model with the online surrogates: the state and
    right-hand side `jaxclunk.solve.smoothed.integrate` integrates (`vector_field` with
    `smoothed_lash_force`, then `Surrogates.rates` with `wheel_jerk`), one solve from
    t0 to t1 with no events, same rtol, per-component atol (`atol_vector` with the
    surrogates' atol), first step and start state.

    The rhs and its `jax.jacfwd` are `eqx.filter_jit`-ed functions of (t, y, scenario):
    variants that differ in array leaves of the scenario (swept parameters set with
    `set_parameters`) share one compiled version; `warm_up` compiles them."""

    def __init__(self, s, options: SolverOptions | None = None, surrogates=None):
        from jaxclunk.metrics.surrogates import Surrogates

        self.s = s
        self.options = SolverOptions() if options is None else options
        self.surrogates = Surrogates() if surrogates is None else surrogates
        m = s.model
        self.n_base = 2 * m.n_dofs + 2
        self.names = mesh_names(s)
        sg = self.surrogates
        self.atol = np.asarray(self.options.atol_vector(m.n_dofs, sg.atol(len(m.lash_elements))))
        self.rtol = float(self.options.rtol)
        self._f = eqx.filter_jit(lambda t, y, sc: smoothed_field(sc, sg, t, y))
        self._jac = eqx.filter_jit(jax.jacfwd(lambda t, y, sc: smoothed_field(sc, sg, t, y), argnums=1))

    def initial(self, sc):
        from jaxclunk.solve.smoothed import smoothed_lash_force

        y0, _ = quasi_static_state(sc, smoothed_lash_force(sc))
        return np.concatenate([np.asarray(y0, dtype=np.float64), np.zeros(self.atol.size - self.n_base)])

    def warm_up(self, sc=None):
        sc = self.s if sc is None else sc
        y0 = self.initial(sc)
        np.asarray(self._f(np.asarray(0.0), y0, sc))
        np.asarray(self._jac(np.asarray(0.0), y0, sc))

    def solve(self, sc=None):
        """(final state, stats dict with status/n_steps/nfev/njev/nlu, wall seconds);
        the timed part covers the start state and the integration."""
        sc = self.s if sc is None else sc
        counters = {"rhs": 0}
        start = time.perf_counter()
        y0 = self.initial(sc)

        def fun(tt, yy):
            counters["rhs"] += 1
            return np.asarray(self._f(np.asarray(tt, dtype=np.float64), yy, sc))

        def jac(tt, yy):
            return np.asarray(self._jac(np.asarray(tt, dtype=np.float64), yy, sc))

        sol = solve_ivp(fun, (float(sc.t0), float(sc.t1)), y0, method="Radau", rtol=self.rtol, atol=self.atol,
                        jac=jac, first_step=self.options.dt0)
        wall = time.perf_counter() - start
        stats = {"status": int(sol.status), "message": sol.message, "n_steps": len(sol.t) - 1,
                 "nfev": int(sol.nfev), "njev": int(sol.njev), "nlu": int(sol.nlu), "rhs_calls": counters["rhs"]}
        return np.asarray(sol.y[:, -1]), stats, wall

    def metrics(self, y1, sc=None):
        sc = self.s if sc is None else sc
        fin = self.surrogates.finalise(jnp.asarray(y1[self.n_base :]), self.names, float(sc.t1) - float(sc.t0),
                                      lash_properties(sc)[1])
        return {k: float(v) for k, v in fin.items()}


def smoothed_field(sc, surrogates, t, y):
    """d/dt of [base state, surrogate accumulators] for the smoothed law: the field
    `jaxclunk.solve.smoothed.integrate` integrates."""
    from jaxclunk.metrics.surrogates import SurrogateRates
    from jaxclunk.solve.smoothed import augmented_field

    return augmented_field(sc, SurrogateRates(sc, surrogates), t, y)


def summarise_transitions(transitions, names, strong: float = 0.05):
    """Per mesh: first separation time, onsets (all, and those faster than `strong`
    [m/s]), peak onset |ẋ| [m/s], separations, all transitions."""
    out = {}
    for name in names:
        tr = [x for x in transitions if x.mesh == name]
        seps = [x.t for x in tr if x.after == GAP]
        onsets = [abs(x.velocity) for x in tr if x.before == GAP and x.after != GAP]
        out[name] = {
            "first_separation": seps[0] if seps else None,
            "n_onsets": len(onsets),
            "n_onsets_strong": sum(v > strong for v in onsets),
            "peak_onset_velocity": max(onsets, default=0.0),
            "n_separations": len(seps),
            "n_transitions": len(tr),
        }
    return out


def main(argv=None):
    """`python benchmarks/_scipy_reference.py [--t1 5] [--tol-factor 0.01] [--json out.json]`:
    the baseline alone, at tolerances scaled by --tol-factor (a convergence check)."""
    import argparse
    import json

    from jaxclunk.scenario.crest import hill_crest

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--t1", type=float, default=5.0)
    ap.add_argument("--tol-factor", type=float, default=1.0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    s = hill_crest(turbine_drag=2.0, t1=args.t1)
    options = SolverOptions().scaled(args.tol_factor) if args.tol_factor != 1.0 else SolverOptions()
    base = ScipyRadauExact(s, options)
    base.warm_up()
    sol = base.solve()
    summary = summarise_transitions(sol.transitions, base.names)
    print(f"tolerances x{args.tol_factor:g}: {sol.status}, wall {sol.wall:.2f} s, steps {sol.n_steps}, "
          f"RHS calls {sol.nfev}, events {len(sol.transitions)}")
    for name, v in summary.items():
        print(f"  {name}: {v}")
    if args.json:
        out = {
            "tol_factor": args.tol_factor,
            "status": sol.status,
            "wall": sol.wall,
            "n_steps": sol.n_steps,
            "nfev": sol.nfev,
            "summary": summary,
            "transitions": [dataclasses.asdict(x) for x in sol.transitions],
        }
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
