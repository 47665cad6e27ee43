"""CVODES as a user would run it on the clunk problem: the 22 dynamic states of the
smoothed model, clunk metrics from CVODES' root finding on the flank crossings.

    python benchmarks/cvodes_user.py [--samples 4] [--size 64] [--repeat 1] [--check-rhs]
                                     [--reference exact.json] [--out out.json]

What is integrated: the right-hand side of `jaxclunk.solve.dynamics.vector_field` (the 2n + 2
base states, no surrogate accumulators), written as a CasADi SX expression by the
translator of benchmarks/_casadi_model.py (`CasadiModel(..., accumulators=False)`), and
its Jacobian by CasADi's AD (dense, 22 × 22). Both are generated as C code and compiled,
with a small CVODES driver, into one shared library (gcc -O2), called through ctypes.

Why not `casadi.integrator`: CasADi 3.8's CVODES plugin has zero-crossing "events"
(a `zero` DAE output, option `transition`, marked experimental), but they are CasADi's
own, not CVODES' root finding (`CVodeRootInit`): crossings are only looked for at the
output times (projected from there with the guard's time derivative), only in the
direction + → −, and CVODES is re-initialised after each one (back to order 1, a small
step). With the single output time t1 it failed on a harmonic oscillator (CV_ILL_INPUT:
it tries to interpolate the crossing outside the last step). A fine output grid is what
it needs, which is not what a user of CVODES' root finding runs. So the driver calls
SUNDIALS' CVODES directly: Debian's libsundials-cvodes6 (6.4.1; the library contains the
serial vector and the dense matrix and linear solver), headers from libsundials-dev:

    apt-get install libsundials-cvodes6        # the library (depends on libc, libgfortran)
    apt-get download libsundials-dev && dpkg -x libsundials-dev_*.deb /opt/sundials-dev
                                               # headers only (the -dev package's own
                                               # dependencies pull in PETSc, MPI, Trilinos)

or `apt-get install libsundials-dev`. $SUNDIALS_INCLUDE and $SUNDIALS_LIB override where
the headers and libsundials_cvodes are looked for.

CVODES settings (as the old CasADi baseline, benchmarks/_casadi_model.py): BDF with
max_order 2, jaxclunk's rtol (`SolverOptions().rtol`, 1e-6) and its per-component
absolute tolerances as CVODES' own vector atol (`CVodeSVtolerances`): the weights
1/(rtol |y_i| + atol_i) of jaxclunk's error norm, the same as the old baseline's scaled
state z = y/atol with abstol 1. First step `SolverOptions().dt0`, Newton with the dense
direct solver and the analytic Jacobian, one run t0 → t1 (`CVodeSetStopTime(t1)`).

Root functions, two per lash element (x its deformation along the line of action, δ its
clearance): g₊ = x − δ/2 and g₋ = −x − δ/2. CVODES reports each sign change with its
direction (`CVodeGetRootInfo`): g rising through 0 is a contact onset (|x| crossing δ/2
outward), g falling a separation. At each root the driver records t, the guard, the
direction, and x, ẋ of every lash element (the state CVODES returns at the root). From
these, per mesh (the definitions of `jaxclunk.metrics.exact.clunk_metrics`):

    onsets                count of onsets
    impacts               [{'t', 'velocity' = |ẋ| at the onset}]
    peak_impact_velocity  max |ẋ| over the onsets [m/s]
    impact_energy         Σ ½ m_eff ẋ² over the onsets [J] (m_eff: `lash_properties`)
    time_in_clearance     total time with |x| < δ/2, from the crossing times [s]
    first_separation      time of the first separation [s] (None if none)

reported as `<mesh>.<name>`, the names of jaxclunk's sweep where they exist. The vehicle
jerk is not a root-finding metric and is not reported. Same names, not all the same
definitions: the sweep reports jaxclunk's surrogates, whose onsets and energy count
crossings of a band 4w = 20 µm inside the gap and whose peak is a p = 8 norm
(`jaxclunk.metrics.surrogates`); these are the exact crossing definitions of the reference
(`jaxclunk.metrics`), so batch.py's agreement check compares time_in_clearance only.

Timing (`CvodesUser.solve`): wall (`time.perf_counter`) and CPU (`time.process_time`)
around the one C call only (CVODES set-up, the run, the root bookkeeping, the free); the
start state (jaxclunk's quasi-static Newton solve, eager JAX) and the metrics from the
root list are not timed. The library is built once (`build` seconds).

The standalone run times the default crest (`hill_crest()`, D = 2) and a sample of the
variants of benchmarks/batch.py (its `axes_for(size)` grid, `sample_indices`: by default 4
of the 64-variant grid, the sample `batch.py` draws with its default sizes), on one core.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

import casadi as ca
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from _casadi_model import CasadiModel  # noqa: E402

INCLUDE_DIRS = ("/usr/include", "/opt/sundials-dev/usr/include")
LIB_NAMES = ("libsundials_cvodes.so", "libsundials_cvodes.so.6")
LIB_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib", "/usr/local/lib")
STATS = ("nsteps", "nfevals", "nlinsetups", "netfails", "nniters", "nncfails", "njevals", "ngevals",
         "qlast", "flag")

DRIVER = r"""
/* CVODES driver: one run t0 -> t1 with root functions; the model functions cu_rhs,
   cu_jac, cu_guard, cu_lash are CasADi-generated (included above). */
#include <stdlib.h>
#include <string.h>
#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunlinsol/sunlinsol_dense.h>

#define NX @NX@
#define NG @NG@
#define NL @NL@

typedef struct {
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  casadi_int iw[@SZ_IW@];
  casadi_real w[@SZ_W@];
  const double* p;
  double t;
} user_t;

static int call(user_t* u, int (*f)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int),
                double t, const double* y, double* out) {
  u->t = t;
  u->arg[0] = &u->t;
  u->arg[1] = y;
  u->arg[2] = u->p;
  u->res[0] = out;
  return f(u->arg, u->res, u->iw, u->w, 0) ? -1 : 0;
}

static int rhs(sunrealtype t, N_Vector y, N_Vector yd, void* ud) {
  return call((user_t*)ud, cu_rhs, t, N_VGetArrayPointer(y), N_VGetArrayPointer(yd));
}

static int jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void* ud,
               N_Vector t1, N_Vector t2, N_Vector t3) {
  /* cu_jac is dense, column-major: the layout of SUNDenseMatrix_Data */
  return call((user_t*)ud, cu_jac, t, N_VGetArrayPointer(y), SUNDenseMatrix_Data(J));
}

static int guard(sunrealtype t, N_Vector y, sunrealtype* g, void* ud) {
  return call((user_t*)ud, cu_guard, t, N_VGetArrayPointer(y), g);
}

/* Returns the number of roots recorded (or -1 if max_roots was exceeded: the run
   stops there); stats: see STATS in cvodes_user.py. */
int cu_run(double t0, double t1, const double* y0, const double* p, double rtol, const double* atol,
           double h0, int max_order, long max_steps, int max_roots, double* root_t, int* root_g,
           int* root_dir, double* root_xv, double* y1, long* stats, double* t_end) {
  user_t u;
  SUNContext ctx;
  int flag, n_roots = 0, rootsfound[NG];
  double t = t0;
  long v;
  u.p = p;
  if (SUNContext_Create(NULL, &ctx)) return -2;
  N_Vector y = N_VNew_Serial(NX, ctx), av = N_VNew_Serial(NX, ctx);
  memcpy(N_VGetArrayPointer(y), y0, NX * sizeof(double));
  memcpy(N_VGetArrayPointer(av), atol, NX * sizeof(double));
  void* mem = CVodeCreate(CV_BDF, ctx);
  SUNMatrix A = SUNDenseMatrix(NX, NX, ctx);
  SUNLinearSolver LS = SUNLinSol_Dense(y, A, ctx);
  flag = CVodeInit(mem, rhs, t0, y);
  if (!flag) flag = CVodeSVtolerances(mem, rtol, av);
  if (!flag) flag = CVodeSetUserData(mem, &u);
  if (!flag) flag = CVodeSetMaxOrd(mem, max_order);
  if (!flag) flag = CVodeSetMaxNumSteps(mem, max_steps);
  if (!flag) flag = CVodeSetInitStep(mem, h0);
  if (!flag) flag = CVodeSetStopTime(mem, t1);
  if (!flag) flag = CVodeSetLinearSolver(mem, LS, A);
  if (!flag) flag = CVodeSetJacFn(mem, jac);
  if (!flag) flag = CVodeRootInit(mem, NG, guard);
  while (!flag && t < t1) {
    flag = CVode(mem, t1, y, &t, CV_NORMAL);
    if (flag == CV_ROOT_RETURN) {
      double xv[2 * NL];
      CVodeGetRootInfo(mem, rootsfound);
      call(&u, cu_lash, t, N_VGetArrayPointer(y), xv);
      for (int i = 0; i < NG; i++) {
        if (!rootsfound[i]) continue;
        if (n_roots == max_roots) { n_roots = -1; break; }
        root_t[n_roots] = t;
        root_g[n_roots] = i;
        root_dir[n_roots] = rootsfound[i];
        memcpy(root_xv + 2 * NL * n_roots, xv, 2 * NL * sizeof(double));
        n_roots++;
      }
      if (n_roots < 0) break;
      flag = 0;
    } else if (flag > 0) {
      flag = 0; /* CV_TSTOP_RETURN: t == t1 */
    }
  }
  memcpy(y1, N_VGetArrayPointer(y), NX * sizeof(double));
  *t_end = t;
  CVodeGetNumSteps(mem, &v); stats[0] = v;
  CVodeGetNumRhsEvals(mem, &v); stats[1] = v;
  CVodeGetNumLinSolvSetups(mem, &v); stats[2] = v;
  CVodeGetNumErrTestFails(mem, &v); stats[3] = v;
  CVodeGetNumNonlinSolvIters(mem, &v); stats[4] = v;
  CVodeGetNumNonlinSolvConvFails(mem, &v); stats[5] = v;
  CVodeGetNumJacEvals(mem, &v); stats[6] = v;
  CVodeGetNumGEvals(mem, &v); stats[7] = v;
  { int q; CVodeGetLastOrder(mem, &q); stats[8] = q; }
  stats[9] = flag;
  CVodeFree(&mem);
  SUNLinSolFree(LS);
  SUNMatDestroy(A);
  N_VDestroy(y);
  N_VDestroy(av);
  SUNContext_Free(&ctx);
  return n_roots;
}
"""


def _find(kind, names, dirs, env):
    if os.environ.get(env):
        return os.environ[env]
    for d in dirs:
        for nm in names:
            if os.path.exists(os.path.join(d, nm)):
                return os.path.join(d, nm) if kind == "lib" else d
    raise RuntimeError(f"cvodes_user: SUNDIALS {kind} not found (looked for {names} in {dirs}; set ${env}); "
                       "see the module docstring for the Debian packages")


@dataclasses.dataclass
class Run:
    """One CVODES run: values of the swept parameters, start and final states `y0`, `y1`, the roots (`t`,
    guard index `g`, `direction` ±1, lash deformations `x`, rates `xd` at the root),
    CVODES statistics `stats` (names: STATS), `t_end`, wall and CPU seconds of the call."""

    values: list
    y0: np.ndarray
    y1: np.ndarray
    t: np.ndarray
    g: np.ndarray
    direction: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    stats: dict
    t_end: float
    wall: float
    cpu: float

    @property
    def success(self) -> bool:
        return self.stats["flag"] == 0 and self.stats["n_roots"] >= 0


class CvodesUser:
    """The smoothed model of `scenario` (swept `params`, see `CasadiModel`) integrated by
    SUNDIALS' CVODES (BDF, `max_order`) with root functions on the flank crossings; see
    the module docstring. Built (translated, generated, compiled) once; `solve(values)`
    per variant, `metrics(run)` the clunk metrics from its roots."""

    def __init__(self, scenario, params=(), *, options=None, max_order: int = 2,
                 max_steps: int = 5_000_000, max_roots: int = 200_000, cache_dir: str | None = None):
        start = time.perf_counter()
        self.cm = cm = CasadiModel(scenario, params, options=options, accumulators=False)
        self.s, self.params, self.names = scenario, cm.params, cm.names
        self.max_order, self.max_steps, self.max_roots = int(max_order), int(max_steps), int(max_roots)
        self.n_lash = cm.n_lash
        t, y, p = cm._t, cm._y, cm._p
        half = ca.vertcat(*[0.5 * d for d in cm.lash_widths])
        guards = ca.vertcat(*[ca.vertcat(cm.lash_x[j] - half[j], -cm.lash_x[j] - half[j]) for j in range(self.n_lash)])
        funcs = [
            ca.Function("cu_rhs", [t, y, p], [cm.rhs_expr]),
            ca.Function("cu_jac", [t, y, p], [ca.densify(ca.jacobian(cm.rhs_expr, y))]),
            ca.Function("cu_guard", [t, y, p], [guards]),
            ca.Function("cu_lash", [t, y, p], [ca.vertcat(cm.lash_x, cm.lash_xd)]),
        ]
        self._x_half = ca.Function("x_half", [y, p], [cm.lash_x, half])  # for the contact state at t0
        self.lib_path = self._compile(funcs, cache_dir)
        self._lib = ctypes.CDLL(self.lib_path)
        f = self._lib.cu_run
        dp, ip, lp = (np.ctypeslib.ndpointer(dtype=d, flags="C_CONTIGUOUS") for d in (np.float64, np.int32, np.int64))
        f.argtypes = [ctypes.c_double, ctypes.c_double, dp, dp, ctypes.c_double, dp, ctypes.c_double, ctypes.c_int,
                      ctypes.c_long, ctypes.c_int, dp, ip, ip, dp, dp, lp, ctypes.POINTER(ctypes.c_double)]
        f.restype = ctypes.c_int
        self._run = f
        self.atol = np.ascontiguousarray(cm.atol, dtype=float)
        self.build = time.perf_counter() - start

    def _compile(self, funcs, cache_dir):
        """C code of `funcs` (CasADi codegen) and the driver, compiled into a shared library
        (cached by the hash of the source)."""
        nx, ng = self.cm.n_state, 2 * self.n_lash
        sizes = {k: max(getattr(fn, "sz_" + k)() for fn in funcs) for k in ("arg", "res", "iw", "w")}
        cg = ca.CodeGenerator("cu_model", {"with_header": False, "casadi_real": "double"})
        for fn in funcs:
            cg.add(fn)
        driver = DRIVER
        subs = {"NX": nx, "NG": ng, "NL": self.n_lash, **{f"SZ_{k.upper()}": max(v, 1) for k, v in sizes.items()}}
        for key, val in subs.items():
            driver = driver.replace(f"@{key}@", str(val))
        source = cg.dump() + driver
        include = _find("include", ("cvodes/cvodes.h",), INCLUDE_DIRS, "SUNDIALS_INCLUDE")
        lib = _find("lib", LIB_NAMES, LIB_DIRS, "SUNDIALS_LIB")
        flags = ["-O2", "-fPIC", "-shared"]
        key = hashlib.sha256((source + include + lib + " ".join(flags)).encode()).hexdigest()[:16]
        cache_dir = cache_dir or os.path.join(tempfile.gettempdir(), "jaxclunk-cvodes-user")
        os.makedirs(cache_dir, exist_ok=True)
        out = os.path.join(cache_dir, f"cu_{key}.so")
        if not os.path.exists(out):
            src = os.path.join(cache_dir, f"cu_{key}.c")
            with open(src, "w") as fh:
                fh.write(source)
            tmp = out + f".{os.getpid()}.tmp"
            subprocess.run(["gcc", *flags, "-I", include, src, "-o", tmp, lib, "-lm", f"-Wl,-rpath,{os.path.dirname(lib)}"],
                           check=True)
            os.replace(tmp, out)
        return out

    def initial_state(self, values):
        return np.ascontiguousarray(self.cm.initial_state(values), dtype=float)

    def solve(self, values) -> Run:
        """One CVODES run of the variant `values` (of `params`) from its quasi-static start
        state over [t0, t1]; wall and CPU seconds of the C call only."""
        y0 = self.initial_state(values)
        p = np.ascontiguousarray(np.asarray(values, dtype=float).reshape(-1))
        if p.size == 0:
            p = np.zeros(1)
        mr, nl = self.max_roots, self.n_lash
        rt, rg, rd = np.zeros(mr), np.zeros(mr, dtype=np.int32), np.zeros(mr, dtype=np.int32)
        rxv, y1, st = np.zeros(mr * 2 * nl), np.zeros(self.cm.n_state), np.zeros(len(STATS), dtype=np.int64)
        t_end = ctypes.c_double()
        o = self.cm.options
        args = (float(self.s.t0), float(self.s.t1), y0, p, float(o.rtol), self.atol, float(o.dt0), self.max_order,
                self.max_steps, mr, rt, rg, rd, rxv, y1, st, ctypes.byref(t_end))
        start, cpu = time.perf_counter(), time.process_time()
        n = self._run(*args)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        stats = dict(zip(STATS, (int(v) for v in st)))
        stats["n_roots"] = int(n)
        k = max(n, 0) if n >= 0 else mr
        xv = rxv[: k * 2 * nl].reshape(k, 2 * nl)
        return Run(values=[float(v) for v in np.asarray(values, dtype=float).reshape(-1)], y0=y0, y1=y1, t=rt[:k].copy(),
                   g=rg[:k].copy(), direction=rd[:k].copy(), x=xv[:, :nl].copy(), xd=xv[:, nl:].copy(), stats=stats,
                   t_end=float(t_end.value), wall=wall, cpu=cpu)

    def metrics(self, run: Run, *, impacts: bool = False) -> dict:
        """Clunk metrics per mesh from the roots of `run` (see the module docstring) as
        {'<mesh>.<name>': value}; with `impacts`, also '<mesh>.impacts' (list of {'t',
        'velocity'}). '<mesh>.n_separations' and '<mesh>.order_violations' (roots that
        do not alternate onset/separation: 0 if CVODES missed no crossing) check the
        root sequence."""
        t0, t1 = float(self.s.t0), float(self.s.t1)
        x0, half = (np.asarray(a).ravel() for a in self._x_half(run.y0, run.values or np.zeros(0)))
        out = {}
        for j, name in enumerate(self.names):
            sel = (run.g // 2) == j
            ts, dirs, xds = run.t[sel], run.direction[sel], run.xd[sel, j]
            in_contact = abs(x0[j]) > half[j]
            gap_since = None if in_contact else t0
            clearance, onsets, seps, violations = 0.0, [], [], 0
            for t, d, v in zip(ts, dirs, xds):
                if d > 0:  # |x| outward through δ/2: contact onset
                    if in_contact:
                        violations += 1
                    else:
                        clearance += t - gap_since
                    onsets.append({"t": float(t), "velocity": abs(float(v))})
                    in_contact = True
                else:  # inward: separation
                    if not in_contact:
                        violations += 1
                    seps.append(float(t))
                    gap_since, in_contact = float(t), False
            if not in_contact:
                clearance += min(run.t_end, t1) - gap_since
            vel = np.array([o["velocity"] for o in onsets])
            out.update({
                f"{name}.time_in_clearance": clearance,
                f"{name}.onsets": float(len(onsets)),
                f"{name}.impact_energy": float(np.sum(0.5 * self.cm.m_eff[j] * vel**2)),
                f"{name}.peak_impact_velocity": float(vel.max()) if vel.size else 0.0,
                f"{name}.first_separation": seps[0] if seps else None,
                f"{name}.n_separations": float(len(seps)),
                f"{name}.order_violations": float(violations),
            })
            if impacts:
                out[f"{name}.impacts"] = onsets
        return out

    def record(self, run: Run) -> dict:
        """A JSON-ready record of `run`: values, wall, CPU, CVODES statistics, metrics."""
        return {"values": run.values, "wall": run.wall, "cpu": run.cpu, **run.stats, "success": run.success,
                "t_end": run.t_end, "metrics": self.metrics(run), "y1": run.y1.tolist()}


def compare_reference(metrics: dict, reference: dict) -> dict:
    """Per mesh, CVODES' metrics (`CvodesUser.metrics(..., impacts=True)`) next to a
    reference in the shape of `jaxclunk.metrics.exact.clunk_metrics` (e.g. `jaxclunk simulate
    --exact --json`): first separation, peak impact velocity, onsets, impact energy, time
    in clearance, and the clunk events (bursts, `jaxclunk.metrics.exact.group_bursts`) of both."""
    from jaxclunk.metrics.exact import group_bursts

    out = {}
    for mesh, ref in reference["meshes"].items():
        row = {}
        for name, ref_name in (("first_separation", "first_separation"), ("peak_impact_velocity", "peak_impact_velocity"),
                               ("onsets", "n_impacts"), ("impact_energy", "impact_energy"),
                               ("time_in_clearance", "time_in_clearance")):
            mine, theirs = metrics.get(f"{mesh}.{name}"), ref.get(ref_name)
            diff = None if mine is None or theirs is None else mine - theirs
            row[name] = {"cvodes": mine, "reference": theirs, "diff": diff,
                         "rel": None if diff is None or not theirs else diff / abs(theirs)}
        row["events"] = {"cvodes": [{k: e[k] for k in ("t", "velocity", "n_onsets")}
                                    for e in group_bursts(metrics.get(f"{mesh}.impacts", []))],
                         "reference": [{k: e[k] for k in ("t", "velocity", "n_onsets")} for e in ref["events"]]}
        out[mesh] = row
    return out


def print_comparison(cmp: dict):
    for mesh, row in cmp.items():
        print(f"  {mesh}:")
        for name, r in row.items():
            if name == "events":
                continue
            fmt = (lambda v: "-" if v is None else f"{v:.9g}")
            rel = "" if r["rel"] is None else f" ({100 * r['rel']:+.3g} %)"
            print(f"    {name:22s} cvodes {fmt(r['cvodes']):>14s}  reference {fmt(r['reference']):>14s}  "
                  f"diff {fmt(r['diff'])}{rel}")
        ev_c, ev_r = row["events"]["cvodes"], row["events"]["reference"]
        print("    clunk events (t [s], peak |ẋ| [m/s], onsets): cvodes | reference")
        for i in range(max(len(ev_c), len(ev_r))):
            a = ev_c[i] if i < len(ev_c) else None
            b = ev_r[i] if i < len(ev_r) else None
            cell = (lambda e: "" if e is None else f"{e['t']:.6f} {e['velocity']:.4f} {e['n_onsets']:3d}")
            print(f"      {cell(a):28s} | {cell(b)}")


def _one_core():
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=64, help="batch.py grid to sample from (default 64)")
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=1, help="timed runs per variant (the minimum is kept)")
    ap.add_argument("--check-rhs", action="store_true", help="compare the SX rhs with jaxclunk's first")
    ap.add_argument("--reference", default=None, metavar="JSON",
                    help="clunk metrics of the default crest to compare with, e.g. from "
                         "`jaxclunk simulate --exact --json` (the exact law, D = 2)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    _one_core()

    import jaxclunk  # noqa: F401
    from _variants import PARAMS, axes_for, sample_indices
    from jaxclunk.sweeps.variants import Variants
    from jaxclunk.scenario.parameters import get_parameter
    from jaxclunk.scenario.crest import hill_crest

    base = hill_crest()
    cu = CvodesUser(base, PARAMS)
    print(f"built in {cu.build:.1f} s: {cu.lib_path}", flush=True)
    default = [float(get_parameter(base, k)) for k in PARAMS]
    if args.check_rhs:
        print(f"rhs vs jaxclunk vector_field: max rel diff {cu.cm.check_rhs([default]):.1e}")
    grid = Variants.grid(axes_for(args.size, 5.0))
    sample = [list(map(float, grid.values[i])) for i in sample_indices(len(grid), args.samples)]
    cu.solve(default)  # warm: page in the library once
    report = {"params": PARAMS, "build": cu.build, "runs": []}
    for label, vals in [("default crest", default)] + [(f"sample {i}", v) for i, v in enumerate(sample)]:
        runs = [cu.solve(vals) for _ in range(max(args.repeat, 1))]
        run = min(runs, key=lambda r: r.wall)
        rec = cu.record(run)
        rec["label"] = label
        rec["metrics"].update({k: v for k, v in cu.metrics(run, impacts=True).items() if k.endswith(".impacts")})
        report["runs"].append(rec)
        st = run.stats
        print(f"{label} {dict(zip(PARAMS, vals))}: wall {run.wall:.3f} s, CPU {run.cpu:.3f} s, {st['nsteps']} steps "
              f"({1e6 * run.cpu / st['nsteps']:.1f} µs/step), {st['netfails']} error-test failures, {st['nfevals']} rhs, "
              f"{st['njevals']} Jacobians, {st['ngevals']} guard evaluations, {st['n_roots']} roots, "
              f"{'ok' if run.success else 'FAILED'} (t_end {run.t_end})", flush=True)
        for k, v in rec["metrics"].items():
            if not k.endswith(".impacts"):
                print(f"    {k}: {v}")
    print(f"mean over the {len(sample)} samples: wall {np.mean([r['wall'] for r in report['runs'][1:]]):.3f} s, "
          f"CPU {np.mean([r['cpu'] for r in report['runs'][1:]]):.3f} s, steps "
          f"{np.mean([r['nsteps'] for r in report['runs'][1:]]):.0f}")
    if args.reference:
        with open(args.reference) as fh:
            reference = json.load(fh)
        report["reference_comparison"] = compare_reference(report["runs"][0]["metrics"], reference)
        print(f"default crest vs {args.reference}:")
        print_comparison(report["reference_comparison"])
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(report, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
