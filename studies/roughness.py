"""Roughness study (issue 11): which clunk metrics are smooth functions of the parameters,
which are chaotic, from when in the manoeuvre, and whether the smoothed sensitivities
hold on the whole crest.

After the brake release (4.48 s) the meshes separate (4.493 s) and re-engage; after each
re-engagement the flanks bounce at the mesh frequency (kHz), each bounce a free flight of
a few µm whose length depends on the bounce before: an impact oscillator. The totals over
the bursts (impact energy, peak impact velocity, onsets) are then chaotic functions of the
parameters, while what is decided before the first bounce (the first separation, each
mesh's first re-engagement, the vehicle's jerk, the time in clearance) moves smoothly.

On the hill crest (D = 2 and 0.5 N m s/rad) this study:

1. scans every surrogate metric (`jaxclunk.metric_names`: per mesh time in
   clearance, onsets, impact energy, peak impact velocity, first re-engagement time /
   velocity / energy; the vehicle's L^p jerk) against each main parameter (turbine drag,
   both lashes, brake release time and duration, tap level) at ±1 % and ±10 % (`--points`
   each, one batched `jaxclunk.sweeps.engine.sweep` per drag for everything), with the
   least-squares slope and its standard error, the roughness index R (below), the
   pointwise derivative and central difference quotients at relative steps 1e-4, 1e-3,
   1e-2; and the exact reference (`measure(s, "exact")`) over a reduced turbine-drag scan
   (`--exact-points`, ±10 %) against the surrogate over the same points;
2. repeats the ±1 % scans with the horizon cut (`--t1-cuts`): when the chaos starts;
3. checks the acceptance of issue 11: the smoothed sensitivity (`gradient` with the
   `Smoothing(scale=0.01)`, σ = 1 %, the scale this study is about) against the least-squares slope of a scan over ±2σ,
   |g − s| ≤ 2 √(SE_g² + SE_s²) + 0.1 |s|, for impact energy, peak impact velocity and the
   first re-engagement velocity and energy of both meshes against turbine drag, both
   lashes and the brake release time;
4. compares the mean of the impact-energy surrogate over the ±10 % drag scan with the mean
   of the exact metric over the same points (issue 11, item 5: within 10 %);
5. with `--ranking`, the top-5 ranking of transmission impact energy over every default
   parameter for two seeds; always, the cost of the 8-parameter smoothed sensitivity in
   warm `simulate` solves;
6. with `--honesty N`, the honesty of the standard errors on the full crest: the acceptance
   sensitivities again for seeds 0 … N−1 (first drag), the spread of each over the seeds
   against its mean reported standard error (issue 11: within a factor of 2).

Roughness index R = √(SS_res / SS_tot) of the scan about its least-squares line
(= √(1 − r²)): 0 for a straight line, ≈ 1 for noise without a trend. A metric is *smooth*
where R ≤ 0.3 on the ±1 % scan, *chaotic* where R ≥ 0.7, *rough* in between; *flat* where it
is not smooth but its ±1 % scan spreads by less than 1e-4 relative (a scatter at the solver
tolerances' level with no trend to speak of; for the re-engagement *times* this relative
spread is against ~4.5 s, read their slopes instead), *constant* where it does not move. Every surrogate solve is at the gradient settings:
smoothing width ε = `GRADIENT_EPSILON` (10 nm) and `SMOOTHED_OPTIONS` (Rodas5P at the value
tolerances), the settings the smoothed sensitivity solves its lanes with; the turbine-drag
scans are repeated at the scenario's own ε = 1 nm.

The pointwise derivative is `gradient(..., smoothing=None, options=SMOOTHED_OPTIONS)` at
the same ε: the point itself with one forward-mode tangent per scanned parameter (the
default smoothed sensitivity is a regression over jittered plain solves, without tangents).

Writes into `--out` (default out/roughness): `roughness.md` (claims and every table),
`roughness.csv` (metric x parameter x drag), `acceptance.csv`, `horizon.csv`,
`exact_scan.csv`, `scans.csv` (every scanned variant), `ranking.csv` (with --ranking),
`honesty.csv` (with --honesty),
a figure per metric `scan_<metric>.png` and `roughness_vs_t1.png`, `exact_scan.png`.

    python studies/roughness.py [--out DIR] [--quick] [--drags D ...] [--params NAME ...]
        [--points N] [--t1-cuts T ...] [--t1-params NAME ...] [--exact-points N] [--ranking]
        [--honesty N]
"""

from __future__ import annotations

import math
import pickle
import sys
import time
from pathlib import Path

from jaxclunk.metrics import CHAOTIC_ROUGHNESS, SMOOTH_ROUGHNESS, metric_unit
from jaxclunk.sensitivity import line_fit

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

DEFAULT_OUT = "out/roughness"
PARAMS = ("turbine_drag", "lash_transmission", "lash_final_drive", "brake_release_time",
          "brake_release_duration", "brake_tap_level")
# two more for the 8-parameter cost measurement (issue 11: "a sensitivity of 8 parameters")
COST_EXTRA = ("throttle_final", "brake_hold_level")
ACCEPT_PARAMS = ("turbine_drag", "lash_transmission", "lash_final_drive", "brake_release_time")
ACCEPT_KEYS = ("impact_energy", "peak_impact_velocity", "first_reengagement_velocity", "first_reengagement_energy")
ACCEPT_METRICS = tuple(f"{mesh}.{key}" for mesh in ("transmission", "final_drive") for key in ACCEPT_KEYS)
SCALES = (0.01, 0.10)  # relative half-widths of the roughness scans
STEPS = (1e-4, 1e-3, 1e-2)  # relative steps of the difference quotients (1e-2: the ±1 % scan's ends)
T1_CUTS = (4.51, 4.53, 4.56, 4.6, 4.7, 5.0)
QUICK_T1_CUTS = (0.81, 0.86, 1.0)
FLAT_SPREAD = 1e-4  # relative std of the ±1 % scan under which a rough metric is flat (solver-noise level)
FALLBACK_RELEASE_SCALE = 0.001  # σ of brake_release_time if 1 % (45 ms) breaks the knot order
# exact metric (jaxclunk.metrics) per surrogate key
EXACT_KEYS = {"time_in_clearance": "time_in_clearance", "onsets": "n_impacts", "impact_energy": "impact_energy",
              "peak_impact_velocity": "peak_impact_velocity", "first_reengagement_time": "first_reengagement_time",
              "first_reengagement_velocity": "first_reengagement_velocity",
              "first_reengagement_energy": "first_reengagement_energy"}


def unit(metric: str) -> str:
    return metric_unit(metric)


def param_unit(name: str) -> str:
    from jaxclunk.scenario import PARAMETERS

    return PARAMETERS[name][1] if name in PARAMETERS else "-"


# --- statistics ------------------------------------------------------------------------
def classify(f: dict) -> str:
    if f["n"] < 3:
        return "n/a"
    if not math.isfinite(f["R"]) or f["spread"] == 0:
        return "constant"
    if f["R"] <= SMOOTH_ROUGHNESS:
        return "smooth"
    if f["spread"] < FLAT_SPREAD:
        return "flat"
    return "chaotic" if f["R"] >= CHAOTIC_ROUGHNESS else "rough"


# --- scans -----------------------------------------------------------------------------
def valid_scale(base, name: str, scale: float) -> float:
    """The largest of scale x (1, 0.9, …, 0.1) at whose ends `name` is still a valid
    scenario (brake_release_time − 10 % falls before the end of the tap)."""
    from jaxclunk import get_parameter, set_parameters

    p0 = float(get_parameter(base, name))
    for f in (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1):
        try:
            for sign in (-1, 1):
                set_parameters(base, {name: p0 * (1 + sign * f * scale)})
            return f * scale
        except ValueError:
            continue
    raise ValueError(f"roughness: no valid scan of {name!r} around {p0}")


def plan(base, names, params, points: int, accept: dict) -> tuple[list[dict], "np.ndarray"]:
    """Blocks of one sweep over `names` (every block varies one parameter, the others at
    the base point): per parameter the scans at each of SCALES, the ±2σ acceptance scan
    (`accept` {parameter: σ}) and the difference-quotient pairs ±h. Returns the blocks
    {kind, param, scale, rel, rows slice} and the rows."""
    import numpy as np

    from jaxclunk import get_parameter

    p0 = np.array([float(get_parameter(base, n)) for n in names])
    u = np.linspace(-1.0, 1.0, points)
    blocks, rows = [], []

    def add(kind, name, scale, rel):
        r = np.repeat(p0[None], rel.size, axis=0)
        r[:, names.index(name)] *= 1 + rel
        start = sum(len(b) for b in rows)
        rows.append(r)
        blocks.append({"kind": kind, "param": name, "scale": scale, "rel": rel, "slice": slice(start, start + rel.size),
                       "p0": p0[names.index(name)]})

    for name in params:
        for s in SCALES:
            sv = valid_scale(base, name, s)
            add("scan", name, sv, sv * u)
        if name in accept:
            add("accept", name, 2 * accept[name], 2 * accept[name] * u)
        add("dq", name, None, np.array([h * sign for h in STEPS[:-1] for sign in (-1, 1)]))
    return blocks, np.concatenate(rows)


def scans_only(blocks, rows, scale=None):
    """The scan blocks (of one `scale`, or all) and their rows, re-indexed."""
    import numpy as np

    keep = [b for b in blocks if b["kind"] == "scan" and (scale is None or b["scale"] == scale)]
    sub, start = [], 0
    for b in keep:
        sub.append(rows[b["slice"]])
        b["slice"] = slice(start, start + b["rel"].size)
        start += b["rel"].size
    return keep, np.concatenate(sub)


def sweep_chunk(n_main: int, points: int) -> int:
    """Lanes per sweep batch: about 2 scans, dividing the main sweep with little padding."""
    return max(2 * points, math.ceil(n_main / max(n_main // (2 * points), 1)))


def run_sweep(base, names, rows, chunk: int, label: str):
    """One batched sweep (every call the same names and padded chunk: one compiled program)."""
    from jaxclunk import Variants
    from jaxclunk import sweep
    from jaxclunk.sensitivity import SMOOTHED_OPTIONS

    t0 = time.perf_counter()
    res = sweep(base, Variants(names, rows), chunk=chunk, pad=True, options=SMOOTHED_OPTIONS)
    dt = time.perf_counter() - t0
    print(f"{label}: {len(rows)} variants, {res.n_failed} failed, {dt:.1f} s "
          f"(compile {res.compile_time:.1f} s), mean {float(res.n_steps.mean()):.0f} steps", flush=True)
    return res, dt


def block_values(res, block, metric):
    return res.metrics[metric][block["slice"]]


# --- runs ------------------------------------------------------------------------------
def at_epsilon(scenario, eps):
    from jaxclunk import set_parameters

    return set_parameters(scenario, {"epsilon": eps})


def at_horizon(scenario, t1: float):
    import equinox as eqx
    import jax.numpy as jnp

    return eqx.tree_at(lambda s: s.t1, scenario, jnp.asarray(t1, dtype=float)).validate()


def smoothed_sensitivity(sc, metrics, params, seed: int = 0):
    """`gradient` at a relative σ = 1 % (`Smoothing(scale=0.01)`, this study's scale); if that jitter breaks the brake
    knot order, σ = FALLBACK_RELEASE_SCALE for brake_release_time (said in the note)."""
    from jaxclunk import gradient
    from jaxclunk import Smoothing

    try:
        return gradient(sc, list(metrics), list(params), smoothing=Smoothing(scale=0.01, seed=seed)), "Smoothing(scale=0.01) (σ = 1 %)"
    except ValueError as err:
        if "brake_release_time" not in params or "knot" not in str(err):
            raise
        print(f"1 % jitter refused ({err}); brake_release_time at σ = {FALLBACK_RELEASE_SCALE:g}", flush=True)
        sm = Smoothing(scale={"brake_release_time": FALLBACK_RELEASE_SCALE}, default=0.01, seed=seed)
        return gradient(sc, list(metrics), list(params), smoothing=sm), (
            f"σ = 1 %, brake_release_time σ = {FALLBACK_RELEASE_SCALE:g} (1 % broke the brake knot order)")


def pointwise_derivative(sc, metrics, params):
    """{metric: Sensitivity} of the pointwise derivative at the smoothed lanes' settings."""
    from jaxclunk.sensitivity import SMOOTHED_OPTIONS
    from jaxclunk import gradient

    return gradient(sc, list(metrics), list(params), smoothing=None, options=SMOOTHED_OPTIONS, epsilon=None)


def warm_up(sc, metrics, params):
    """Compile the smoothed-sensitivity and simulate programs on a 10 ms horizon (the
    horizon is a traced leaf: the same programs run the full crest)."""
    from jaxclunk import simulate

    short = at_horizon(sc, float(sc.t0) + 0.01)
    t0 = time.perf_counter()
    import numpy as np

    with np.errstate(all="ignore"):
        smoothed_sensitivity(short, metrics, params)
    t1 = time.perf_counter()
    pointwise_derivative(short, metrics, params)
    t_pw = time.perf_counter()
    simulate(short).result.block_until_ready()
    t2 = time.perf_counter()
    print(f"warm-up (compile): smoothed sensitivity {t1 - t0:.1f} s, pointwise derivative {t_pw - t1:.1f} s, "
          f"simulate {t2 - t_pw:.1f} s", flush=True)
    return {"compile_sensitivity_s": t1 - t0, "compile_pointwise_s": t_pw - t1, "compile_simulate_s": t2 - t_pw}


def time_simulate(sc, repeats: int = 2) -> dict:
    """Warm `simulate(sc)` wall time (best of `repeats`) and its steps."""
    from jaxclunk import simulate

    best, steps = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim = simulate(sc)
        sim.result.block_until_ready()
        best = min(best, time.perf_counter() - t0)
        steps = int(sim.n_steps)
    return {"seconds": best, "n_steps": steps}


def exact_scan(base, drag: float, n: int, sample_dt: float) -> list[dict]:
    """The exact reference over n turbine-drag points p0 (1 ± 10 %)."""
    import numpy as np

    from jaxclunk import set_parameters

    out = []
    for d in np.linspace(drag * 0.9, drag * 1.1, n):
        s = set_parameters(base, {"turbine_drag": float(d)})
        r = common.measure_run(s, "exact", sample_dt, f"exact D = {d:.4g}")
        rec = {"drag": drag, "turbine_drag": float(d), "seconds": r["seconds"], "result": r["metrics"]["solver"]["result"]}
        for mesh, vals in r["metrics"]["meshes"].items():
            for key, ekey in EXACT_KEYS.items():
                v = vals[ekey]
                rec[f"{mesh}.{key}"] = math.nan if v is None else float(v)
        rec["vehicle.peak_jerk"] = r["metrics"]["vehicle"]["peak_jerk"]
        out.append(rec)
    return out


# --- the study -------------------------------------------------------------------------
def run_drag(args, drag: float, first: bool) -> dict:
    """Everything at one drag: the sensitivity, the main sweep, the ε = 1 nm check, the
    horizon cuts and the exact scan (the last two at the first drag only)."""
    from jaxclunk import get_parameter
    from jaxclunk.sensitivity import GRADIENT_EPSILON
    from jaxclunk import metric_names

    base = common.base_scenario(args, drag)
    sc = at_epsilon(base, GRADIENT_EPSILON)
    metrics = metric_names(sc)
    # the cost is measured on 8 parameters (the scanned ones + COST_EXTRA); --quick: the scanned ones only
    sens_params = list(args.params) + ([] if args.quick else [p for p in COST_EXTRA if p not in args.params])
    out = {"drag": drag, "horizon_note": common.horizon_note(base), "release_time": float(base.brake.release_time),
           "metrics": metrics, "sens_params": sens_params, "t1_params": list(args.t1_params)}
    if first:
        out["compile"] = warm_up(sc, metrics, sens_params)
        out["simulate"] = time_simulate(sc)
        out["simulate_default_eps"] = time_simulate(base)
    t0 = time.perf_counter()
    sens, note = smoothed_sensitivity(sc, metrics, sens_params)
    out["sens_seconds"] = time.perf_counter() - t0
    out["sens"], out["smoothing_note"] = sens, note
    print(f"D = {drag:g}: smoothed sensitivity of {len(sens_params)} parameters in {out['sens_seconds']:.1f} s", flush=True)
    out["sens_lanes"] = next(iter(sens.values())).smoothing.lanes(len(sens_params))
    out["pointwise"] = pointwise_derivative(sc, metrics, sens_params)
    sm = next(iter(sens.values())).smoothing
    accept = {p: sm.scale_of(p) for p in args.params if p in ACCEPT_PARAMS}
    names = tuple(PARAMS)
    blocks, rows = plan(sc, names, args.params, args.points, accept)
    out["blocks"] = blocks
    if args.chunk is None:  # one program for every sweep of the study: fix the chunk on the first
        # (--quick: one scan a batch, so the short horizon-cut sweeps are not padded)
        args.chunk = args.points if args.quick else sweep_chunk(len(rows), args.points)
    out["sweep"], out["sweep_seconds"] = run_sweep(sc, names, rows, args.chunk, f"D = {drag:g} scans")
    out["p0"] = {p: float(get_parameter(sc, p)) for p in names}
    if first:
        # the turbine-drag scans again at the scenario's own ε = 1 nm
        b_eps, r_eps = scans_only(*plan(base, names, ["turbine_drag"], args.points, {}))
        out["eps_blocks"] = b_eps
        out["eps_sweep"], _ = run_sweep(base, names, r_eps, args.chunk, f"D = {drag:g} turbine-drag scans at ε = 1 nm")
        cuts = []
        for t1 in args.t1_cuts:
            if abs(t1 - float(sc.t1)) < 1e-12:
                cuts.append({"t1": t1, "blocks": blocks, "sweep": out["sweep"], "reused": True})
                continue
            if t1 > float(sc.t1):
                continue
            b_cut, keep = scans_only(*plan(sc, names, args.t1_params, args.points, {}), SCALES[0])
            res, _ = run_sweep(at_horizon(sc, t1), names, keep, args.chunk, f"D = {drag:g} horizon t1 = {t1:g} s")
            cuts.append({"t1": t1, "blocks": b_cut, "sweep": res, "reused": False})
        out["cuts"] = cuts
        if args.exact_points > 0:
            out["exact"] = exact_scan(base, drag, args.exact_points, args.sample_dt)
    return out


def roughness_rows(run: dict) -> list[dict]:
    """metric x parameter: slopes, R, class, pointwise derivative, difference quotients."""
    res, sens, pointwise = run["sweep"], run["sens"], run["pointwise"]
    rows = []
    params = list(dict.fromkeys(b["param"] for b in run["blocks"]))
    for m in run["metrics"]:
        for p in params:
            bl = [b for b in run["blocks"] if b["param"] == p]
            scans = [b for b in bl if b["kind"] == "scan"]
            dq = next(b for b in bl if b["kind"] == "dq")
            p0 = scans[0]["p0"]
            rec = {"drag": run["drag"], "metric": m, "unit": unit(m), "parameter": p, "param_unit": param_unit(p),
                   "p0": p0}
            fits = []
            for b, tag in zip(scans, ("1pct", "10pct")):
                f = line_fit(p0 * (1 + b["rel"]), block_values(res, b, m))
                fits.append(f)
                rec.update({f"scale_{tag}": b["scale"], f"slope_{tag}": f["slope"], f"slope_se_{tag}": f["slope_se"],
                            f"R_{tag}": f["R"], f"spread_{tag}": f["spread"], f"n_{tag}": f["n"]})
            mid = scans[0]["rel"].size // 2
            rec["value"] = float(block_values(res, scans[0], m)[mid])
            s = sens[m]
            i = list(s.names).index(p)
            rec["pointwise"] = float(pointwise[m].gradient[0, i])
            rec["smoothed"] = float(s.gradient[0, i])
            rec["smoothed_se"] = float(s.standard_error[0, i])
            vals = block_values(res, dq, m)
            for k, h in enumerate(STEPS[:-1]):
                rec[f"dq_{h:g}"] = float((vals[2 * k + 1] - vals[2 * k]) / (2 * h * p0))
            ends = block_values(res, scans[0], m)  # p0 (1 ± 1 %) when the ±1 % scan is not shrunk
            rec[f"dq_{STEPS[-1]:g}"] = (float((ends[-1] - ends[0]) / (2 * scans[0]["scale"] * p0))
                                       if abs(scans[0]["scale"] - STEPS[-1]) < 1e-15 else math.nan)
            rec["class"] = classify(fits[0])
            rec["class_10pct"] = classify(fits[1])
            rows.append(rec)
    return rows


def acceptance_rows(run: dict) -> list[dict]:
    sens, res, pointwise = run["sens"], run["sweep"], run["pointwise"]
    rows = []
    for b in (b for b in run["blocks"] if b["kind"] == "accept"):
        p = b["param"]
        for m in ACCEPT_METRICS:
            if m not in sens:
                continue
            f = line_fit(b["p0"] * (1 + b["rel"]), block_values(res, b, m))
            s = sens[m]
            i = list(s.names).index(p)
            e = s.estimate
            g, se = float(s.gradient[0, i]), float(s.standard_error[0, i])
            tol = 2 * math.hypot(se, f["slope_se"]) + 0.1 * abs(f["slope"])
            diff = abs(g - f["slope"])
            # the pathwise estimate and the blend weight exist where the estimator took tangents
            blend = ({"pathwise": float(e.pathwise[0, i]), "pathwise_se": float(e.pathwise_se[0, i]),
                      "alpha": float(e.alpha[0, i])} if s.smoothing.tangents else {})
            rows.append({"drag": run["drag"], "metric": m, "unit": unit(m), "parameter": p,
                         "param_unit": param_unit(p), "sigma": b["scale"] / 2, "n_scan": f["n"],
                         "smoothed": g, "smoothed_se": se, **blend, "zeroth_order": float(e.zeroth_order[0, i]),
                         "zeroth_order_se": float(e.zeroth_order_se[0, i]),
                         "chaotic": bool(s.chaotic[0, i]), "roughness": float(s.roughness[0, i]),
                         "pointwise": float(pointwise[m].gradient[0, i]),
                         "scan_slope": f["slope"], "scan_slope_se": f["slope_se"], "scan_R": f["R"],
                         "difference": diff, "tolerance": tol,
                         "passes": common.yes(math.isfinite(diff) and diff <= tol)})
    return rows


def horizon_rows(run: dict) -> list[dict]:
    rows = []
    for cut in run.get("cuts", []):
        for b in (b for b in cut["blocks"] if b["kind"] == "scan" and b["scale"] == SCALES[0]
                  and b["param"] in run["t1_params"]):
            for m in run["metrics"]:
                f = line_fit(b["p0"] * (1 + b["rel"]), block_values(cut["sweep"], b, m))
                rows.append({"drag": run["drag"], "t1": cut["t1"], "parameter": b["param"], "metric": m,
                             "R_1pct": f["R"], "spread_1pct": f["spread"], "slope_1pct": f["slope"],
                             "slope_se_1pct": f["slope_se"], "class": classify(f), "n": f["n"]})
    return rows


def exact_rows(run: dict) -> tuple[list[dict], list[dict]]:
    """Per exact point the exact and surrogate values; per metric the roughness of both
    over the same points and the mean ratio."""
    import numpy as np

    exact = run.get("exact") or []
    if not exact:
        return [], []
    res, blocks = run["sweep"], run["blocks"]
    scan = next((b for b in blocks if b["kind"] == "scan" and b["param"] == "turbine_drag" and b["scale"] == SCALES[1]),
                None)
    eps_scan = next(b for b in run["eps_blocks"] if b["kind"] == "scan" and b["scale"] == SCALES[1])
    xs = scan["p0"] * (1 + scan["rel"])
    d = np.array([r["turbine_drag"] for r in exact])
    idx = [int(np.argmin(np.abs(xs - v))) for v in d]
    same = np.allclose(xs[idx], d, rtol=1e-9)
    points, summary = [], []
    for k, r in enumerate(exact):
        rec = dict(r)
        for m in run["metrics"]:
            if not m.startswith("vehicle"):
                rec[f"surrogate.{m}"] = float(res.metrics[m][scan["slice"]][idx[k]]) if same else math.nan
        points.append(rec)
    for mesh in ("transmission", "final_drive"):
        for key in EXACT_KEYS:
            m = f"{mesh}.{key}"
            ex = np.array([r[m] for r in exact])
            sur41 = block_values(res, scan, m)
            sur41_eps = block_values(run["eps_sweep"], eps_scan, m)
            sur = sur41[idx] if same else np.full(len(exact), np.nan)
            fe, fs = line_fit(d, ex), line_fit(d, sur)
            summary.append({"drag": run["drag"], "metric": m, "unit": unit(m), "n_exact": len(exact),
                            "exact_mean": float(np.nanmean(ex)), "exact_std": float(np.nanstd(ex)),
                            "surrogate_mean_same_points": float(np.nanmean(sur)),
                            "surrogate_mean_41": float(np.nanmean(sur41)),
                            "surrogate_mean_41_eps1nm": float(np.nanmean(sur41_eps)),
                            "ratio_same_points": float(np.nanmean(sur) / np.nanmean(ex)) if np.nanmean(ex) else math.nan,
                            "ratio_41": float(np.nanmean(sur41) / np.nanmean(ex)) if np.nanmean(ex) else math.nan,
                            "ratio_41_eps1nm": (float(np.nanmean(sur41_eps) / np.nanmean(ex)) if np.nanmean(ex)
                                                else math.nan),
                            "R_exact": fe["R"], "R_surrogate_same_points": fs["R"],
                            # residual std about the line relative to the mean: how rough, in the metric's terms
                            "scatter_exact": fe["R"] * fe["spread"], "scatter_surrogate": fs["R"] * fs["spread"],
                            "class_exact": classify(fe), "class_surrogate": classify(fs)})
    return points, summary


def ranking(args, drag: float) -> dict:
    """Top-5 of transmission impact energy over every default parameter (non-zero ones:
    a relative jitter of 0 is none) for seeds 0 and 1."""
    from jaxclunk.sensitivity import GRADIENT_EPSILON, gradient
    from jaxclunk.sensitivity import default_parameters
    from jaxclunk import Smoothing

    sc = at_epsilon(common.base_scenario(args, drag), GRADIENT_EPSILON)
    allp = default_parameters(sc)
    params = default_parameters(sc, nonzero=True)
    out = {"drag": drag, "n_default": len(allp), "params": list(params),
           "left_out": [p for p in allp if p not in params], "seeds": {}}
    for seed in (0, 1):
        t0 = time.perf_counter()
        s = gradient(sc, "transmission.impact_energy", params, smoothing=Smoothing(scale=0.01, seed=seed))
        dt = time.perf_counter() - t0
        print(f"ranking seed {seed}: {len(params)} parameters in {dt:.1f} s", flush=True)
        out["seeds"][seed] = {"rows": s.ranked(), "seconds": dt}
    return out


def honesty(args, drag: float) -> dict:
    """The acceptance sensitivities (`ACCEPT_METRICS` against `ACCEPT_PARAMS`)
    for seeds 0 … args.honesty − 1: per pair the mean, the spread (standard deviation over
    the seeds) and the mean reported standard error."""
    import numpy as np

    from jaxclunk.sensitivity import GRADIENT_EPSILON

    sc = at_epsilon(common.base_scenario(args, drag), GRADIENT_EPSILON)
    params = [p for p in ACCEPT_PARAMS if p in args.params]
    metrics = list(ACCEPT_METRICS)
    g, se = [], []
    t0 = time.perf_counter()
    for seed in range(args.honesty):
        sens, _ = smoothed_sensitivity(sc, metrics, params, seed=seed)
        g.append([sens[m].gradient[0] for m in metrics])
        se.append([sens[m].standard_error[0] for m in metrics])
    g, se = np.array(g), np.array(se)  # [seed, metric, param]
    spread, mean_se = g.std(axis=0, ddof=1), se.mean(axis=0)
    rows = [{"drag": drag, "metric": m, "parameter": p, "seeds": args.honesty, "mean": float(g[:, i, j].mean()),
             "spread": float(spread[i, j]), "mean_se": float(mean_se[i, j]),
             "ratio": float(spread[i, j] / mean_se[i, j]) if mean_se[i, j] > 0 else math.nan}
            for i, m in enumerate(metrics) for j, p in enumerate(params)]
    dt = time.perf_counter() - t0
    print(f"honesty: {args.honesty} seeds of {len(params)} parameters in {dt:.1f} s", flush=True)
    return {"drag": drag, "rows": rows, "seconds": dt}


# --- tables ----------------------------------------------------------------------------
def _pm(v, se):
    return f"{common.fmt(v)} ± {common.fmt(se)}"


def summary_table(rows, drag) -> list[str]:
    """metric rows x parameter columns: R on the ±1 % scan and the class."""
    sel = [r for r in rows if r["drag"] == drag]
    params = list(dict.fromkeys(r["parameter"] for r in sel))
    metrics = list(dict.fromkeys(r["metric"] for r in sel))
    cell = {(r["metric"], r["parameter"]): r for r in sel}
    body = []
    for m in metrics:
        body.append([m, *(f"{cell[(m, p)]['class']} ({common.fmt(cell[(m, p)]['R_1pct'])})" for p in params)])
    return common.markdown_table(["metric", *params], body)


def detail_table(rows, drag) -> list[str]:
    sel = [r for r in rows if r["drag"] == drag]
    header = ["metric", "parameter", "value", "slope ±1 %", "slope ±10 %", "R ±1 %", "R ±10 %", "class",
              "pointwise", *(f"DQ h={h:g}" for h in STEPS), "smoothed ± SE"]
    body = [[r["metric"], r["parameter"], r["value"], _pm(r["slope_1pct"], r["slope_se_1pct"]),
             _pm(r["slope_10pct"], r["slope_se_10pct"]) + ("" if abs(r["scale_10pct"] - 0.1) < 1e-12
                                                           else f" (±{100 * r['scale_10pct']:g} %)"),
             r["R_1pct"], r["R_10pct"], r["class"], r["pointwise"], *(r[f"dq_{h:g}"] for h in STEPS),
             _pm(r["smoothed"], r["smoothed_se"])] for r in sel]
    return common.markdown_table(header, body)


def horizon_table(rows) -> list[str]:
    if not rows:
        return []
    cuts = sorted({r["t1"] for r in rows})
    out = []
    for p in dict.fromkeys(r["parameter"] for r in rows):
        cell = {(r["metric"], r["t1"]): r for r in rows if r["parameter"] == p}
        metrics = list(dict.fromkeys(r["metric"] for r in rows if r["parameter"] == p))
        out += [f"Against `{p}` (±1 % scan), R and class per horizon t1:", "",
                *common.markdown_table(["metric", *(f"t1 = {t:g} s" for t in cuts)],
                                       [[m, *(f"{cell[(m, t)]['class']} ({common.fmt(cell[(m, t)]['R_1pct'])})"
                                              if (m, t) in cell else "" for t in cuts)] for m in metrics]), ""]
    return out


def chaos_onset(rows, metric, param):
    """The first horizon at which `metric` vs `param` is chaotic (None: never)."""
    sel = sorted((r for r in rows if r["metric"] == metric and r["parameter"] == param), key=lambda r: r["t1"])
    return next((r["t1"] for r in sel if r["class"] == "chaotic"), None)


def claims(rough, accept, horizon, exact_sum, rank, cost, runs, honest=None) -> list[dict]:
    fmt, yes = common.fmt, common.yes
    out = []
    d0 = runs[0]["drag"]
    sel = [r for r in rough if r["drag"] == d0 and r["parameter"] == "turbine_drag"]
    if sel:
        totals = [r for r in sel if r["metric"].split(".")[-1] in ("impact_energy", "peak_impact_velocity", "onsets")]
        firsts = [r for r in sel if r["metric"].split(".")[-1] in ("first_reengagement_velocity",
                                                                    "first_reengagement_energy")]
        out.append({"claim": f"the burst totals (impact energy, peak impact velocity, onsets) are chaotic in turbine "
                             f"drag at D = {d0:g} (R ≥ {CHAOTIC_ROUGHNESS:g} on the ±1 % scan)",
                    "numbers": ", ".join(f"{r['metric']} R = {fmt(r['R_1pct'])}" for r in totals),
                    "agrees": yes(all(r["class"] == "chaotic" for r in totals))})
        out.append({"claim": f"the first re-engagement (velocity, energy) is smooth in turbine drag at D = {d0:g} "
                             f"(R ≤ {SMOOTH_ROUGHNESS:g} on the ±1 % scan)",
                    "numbers": ", ".join(f"{r['metric']} R = {fmt(r['R_1pct'])}" for r in firsts),
                    "agrees": yes(all(r["class"] == "smooth" for r in firsts))})
    if exact_sum:
        tot = [r for r in exact_sum if r["metric"].split(".")[-1] in ("impact_energy", "peak_impact_velocity")]
        ok = all(r["R_exact"] > SMOOTH_ROUGHNESS and r["scatter_exact"] >= 0.05 for r in tot)
        out.append({"claim": "the exact reference is rough too (the roughness is the model's physics, not the "
                             "smoothing): over the reduced drag scan its burst totals are not smooth, R > "
                             f"{SMOOTH_ROUGHNESS:g} and a residual scatter about their line ≥ 5 % of their mean (the "
                             "surrogate's at the same points beside it)",
                    "numbers": ", ".join(f"{r['metric']} scatter exact {100 * r['scatter_exact']:.3g} % (R "
                                         f"{fmt(r['R_exact'])}) / surrogate {100 * r['scatter_surrogate']:.3g} % (R "
                                         f"{fmt(r['R_surrogate_same_points'])})" for r in tot),
                    "agrees": yes(ok)})
    if horizon:
        p = horizon[0]["parameter"]
        onset = {m: chaos_onset(horizon, m, p) for m in dict.fromkeys(r["metric"] for r in horizon)}
        firsts = [m for m in onset if "first_reengagement_velocity" in m]
        totals = [m for m in onset if m.endswith("impact_energy")]
        ok = all(onset[m] is None for m in firsts) and all(onset[m] is not None for m in totals)
        out.append({"claim": f"the chaos starts after the first re-engagement: the burst totals become chaotic in "
                             f"{p} at some horizon, the first re-engagement velocity never",
                    "numbers": ", ".join(f"{m}: {'never' if t is None else f'from t1 = {t:g} s'}"
                                         for m, t in onset.items()
                                         if m.split('.')[-1] in ("impact_energy", "first_reengagement_velocity",
                                                                 "peak_impact_velocity")),
                    "agrees": yes(ok)})
    if accept:
        n_pass = sum(r["passes"] == "yes" for r in accept)
        n_sig = sum(r["passes"] == "yes" and abs(r["smoothed"]) > 2 * r["smoothed_se"] for r in accept)
        n_smooth = sum(r["passes"] == "yes" and r["scan_R"] <= SMOOTH_ROUGHNESS for r in accept)
        fails = [r for r in accept if r["passes"] != "yes"]
        out.append({"claim": "acceptance (issue 11): smoothed sensitivity = least-squares slope over ±2σ within "
                             "2 combined SE + 10 %",
                    "numbers": f"{n_pass} of {len(accept)} pairs pass ({n_sig} of them with a significant "
                               f"sensitivity, |g| > 2 SE, {n_smooth} on a smooth scan, R ≤ {SMOOTH_ROUGHNESS:g})" + (
                        "; failing: " + "; ".join(f"D = {r['drag']:g} {r['metric']} / {r['parameter']}: "
                                                   f"{fmt(r['smoothed'])} ± {fmt(r['smoothed_se'])} vs "
                                                   f"{fmt(r['scan_slope'])} ± {fmt(r['scan_slope_se'])}"
                                                   for r in fails) if fails else ""),
                    "agrees": yes(n_pass == len(accept))})
    if exact_sum:
        for r in exact_sum:
            if r["metric"].endswith("impact_energy"):
                out.append({"claim": f"issue 11 item 5: the {r['metric']} surrogate's scan mean is within 10 % of the "
                                     f"exact mean (D = {r['drag']:g})",
                            "numbers": f"surrogate {fmt(r['surrogate_mean_same_points'])} J (same {r['n_exact']} "
                                       f"points; 41-point scan {fmt(r['surrogate_mean_41'])} J at ε = 10 nm, "
                                       f"{fmt(r['surrogate_mean_41_eps1nm'])} J at 1 nm) vs exact "
                                       f"{fmt(r['exact_mean'])} J: ratio {fmt(r['ratio_same_points'])}",
                            "agrees": yes(abs(r["ratio_same_points"] - 1) <= 0.1)})
    if rank:
        tops = [[row["parameter"] for row in rank["seeds"][s]["rows"][:5]] for s in (0, 1)]
        out.append({"claim": "the top-5 ranking of transmission impact energy is the same for seeds 0 and 1",
                    "numbers": f"seed 0: {', '.join(tops[0])}; seed 1: {', '.join(tops[1])}",
                    "agrees": yes(tops[0] == tops[1])})
    if cost:
        out.append({"claim": f"cost of a {cost['n_params']}-parameter smoothed sensitivity ≤ 20 solves",
                    "numbers": f"{fmt(cost['seconds'])} s = {fmt(cost['solves'])} warm simulate solves of "
                               f"{fmt(cost['simulate_s'])} s ({cost['lanes']} lanes on {cost['devices']} XLA "
                               f"device(s); `jaxclunk sensitivity` uses one per core)",
                    "agrees": yes(cost["solves"] <= 20)})
    if honest:
        rows = [r for r in honest["rows"] if math.isfinite(r["ratio"])]
        ratios = [r["ratio"] for r in rows]
        off = [f"{r['metric']} vs {r['parameter']} {fmt(r['ratio'])}" for r in rows if not 0.5 <= r["ratio"] <= 2]
        out.append({"claim": f"the standard errors are honest ({runs[0]['horizon_note']}, D = {honest['drag']:g}): over "
                             f"{honest['rows'][0]['seeds']} seeds each acceptance sensitivity's spread is within a "
                             f"factor of 2 of its mean reported standard error",
                    "numbers": f"{len(rows)} pairs, spread / mean s.e. {fmt(min(ratios))}–{fmt(max(ratios))}, median "
                               f"{fmt(sorted(ratios)[len(ratios) // 2])}" + (f"; outside: {', '.join(off)}" if off else ""),
                    "agrees": yes(not off)})
    return out


def write_tables(out: Path, runs, rough, accept, horizon, exact_pts, exact_sum, rank, cost, claim_rows, args,
                 honest=None):
    fmt = common.fmt
    paths = []
    drags = ", ".join(f"{r['drag']:g}" for r in runs)
    md = ["# Roughness of the clunk metrics and the smoothed sensitivities (issue 11)", "",
          f"Hill crest, {runs[0]['horizon_note']}; drags D = {drags} N m s/rad. "
          f"Surrogates at ε = 10 nm (`GRADIENT_EPSILON`) with `SMOOTHED_OPTIONS` (Rodas5P, value tolerances); "
          f"scans of {args.points} points at ±1 % and ±10 % (brake_release_time at the widest valid scale: its "
          f"−10 % falls before the end of the brake tap). Roughness R = √(SS_res/SS_tot) about the least-squares "
          f"line (0 straight, ≈ 1 noise); smooth R ≤ {SMOOTH_ROUGHNESS:g}, chaotic R ≥ {CHAOTIC_ROUGHNESS:g} on the ±1 % "
          f"scan; flat: not smooth, but the ±1 % scan's relative spread std/|mean| < {FLAT_SPREAD:g} (solver-noise level). Slopes ± their classical least-squares standard "
          f"error. Pointwise: the one-tangent forward-mode derivative at the point; DQ: central difference "
          f"quotients at relative steps h. Smoothed: `gradient` with {runs[0]['smoothing_note']}, 16 samples, "
          f"blend estimator. Generated by `studies/roughness.py`.", "",
          *common.claims_table(claim_rows)]
    md += ["## Physics", "",
           "After the brake release both meshes leave the drive flank (first separation ≈ 4.493 s at D = 2) and "
           "re-engage; after each re-engagement the flanks bounce at the mesh frequency (kHz), each bounce a free "
           "flight of a few µm whose length depends on the previous one — an impact oscillator. The bounces "
           "amplify small differences from bounce to bounce, so the totals over a burst (impact energy, peak "
           "impact velocity, onsets) become chaotic functions of the parameters within the first bursts, while "
           "the first re-engagement (decided before any bounce), the time in clearance and the vehicle jerk stay "
           "smooth. The horizon table shows where: before the first re-engagement everything is smooth.", ""]
    for r in runs:
        md += [f"## Roughness at D = {r['drag']:g} (class and R on the ±1 % scan)", "",
               *summary_table(rough, r["drag"]), ""]
    md += ["## When the chaos starts (horizon cut)", "",
           *(horizon_table(horizon) or ["not run"]), ""]
    if accept:
        n_pass = sum(a["passes"] == "yes" for a in accept)
        md += [f"## Acceptance: smoothed sensitivity vs ±2σ scan slope ({n_pass} of {len(accept)} pass)", "",
               "|g − s| ≤ 2 √(SE_g² + SE_s²) + 0.1 |s|; g the reported sensitivity (the default smoothing: a "
               "regression over K jointly jittered points), s the least-squares slope of the 1-D scan over "
               "p (1 ± 2σ); R the metric's roughness over the jitter; 'chaotic' the package's flag of the "
               "pointwise derivative" + ("; α the blend's pathwise weight." if "alpha" in accept[0] else "."), "",
               *common.markdown_table(
                   ["D", "metric", "parameter", "σ", "smoothed g ± SE",
                    *(["pathwise", "α"] if "alpha" in accept[0] else []), "R", "chaotic", "pointwise",
                    "scan slope s ± SE", "scan R", "|g − s|", "tolerance", "passes"],
                   [[f"{a['drag']:g}", a["metric"], a["parameter"], a["sigma"], _pm(a["smoothed"], a["smoothed_se"]),
                     *([_pm(a["pathwise"], a["pathwise_se"]), a["alpha"]] if "alpha" in a else []),
                     a["roughness"], str(a["chaotic"]), a["pointwise"], _pm(a["scan_slope"], a["scan_slope_se"]),
                     a["scan_R"], a["difference"], a["tolerance"], a["passes"]] for a in accept]), ""]
    if exact_sum:
        md += [f"## Exact reference vs surrogate over the reduced turbine-drag scan ({exact_sum[0]['n_exact']} "
               f"points, ±10 %)", "",
               "Surrogate at the same points (ε = 10 nm) and over the 41-point ±10 % scans (ε = 10 nm and 1 nm). "
               "R over the same points for both; scatter = residual std about the line / |mean| (R x spread). "
               "Over ±10 % (2 % apart) R also measures curvature and kinks, not only chaos.", "",
               *common.markdown_table(
                   ["D", "metric", "exact mean ± std", "surrogate mean (same points)", "surrogate mean (41, 10 nm)",
                    "surrogate mean (41, 1 nm)", "ratio (same points)", "R exact", "R surrogate",
                    "scatter exact [%]", "scatter surrogate [%]", "class exact", "class surrogate"],
                   [[f"{e['drag']:g}", e["metric"], _pm(e["exact_mean"], e["exact_std"]),
                     e["surrogate_mean_same_points"], e["surrogate_mean_41"], e["surrogate_mean_41_eps1nm"],
                     e["ratio_same_points"], e["R_exact"], e["R_surrogate_same_points"], 100 * e["scatter_exact"],
                     100 * e["scatter_surrogate"], e["class_exact"],
                     e["class_surrogate"]] for e in exact_sum]), ""]
    if rank:
        md += [f"## Ranking of transmission.impact_energy (D = {rank['drag']:g}, {len(rank['params'])} of "
               f"{rank['n_default']} default parameters; left out, being 0: {', '.join(rank['left_out']) or 'none'})",
               ""]
        rows = []
        for k in range(5):
            row = [k + 1]
            for s in (0, 1):
                x = rank["seeds"][s]["rows"][k]
                row += [x["parameter"], _pm(x["elasticity"], x["elasticity_error"])]
            rows.append(row)
        md += common.markdown_table(["rank", "seed 0", "elasticity ± SE", "seed 1", "elasticity ± SE"], rows)
        md += ["", f"Wall time: seed 0 {fmt(rank['seeds'][0]['seconds'])} s, seed 1 "
                   f"{fmt(rank['seeds'][1]['seconds'])} s (the first includes its compile).", ""]
    if cost:
        md += ["## Cost", "",
               f"Smoothed sensitivity of {cost['n_params']} parameters ({', '.join(cost['params'])}) at the default K: "
               f"{cost['lanes']} lanes on {cost['devices']} XLA device(s), {fmt(cost['seconds'])} s warm; one warm "
               f"`simulate` of the same scenario "
               f"{fmt(cost['simulate_s'])} s ({cost['simulate_steps']} steps; at ε = 1 nm "
               f"{fmt(cost['simulate_default_s'])} s): **{fmt(cost['solves'])} solves**. Compile (excluded): "
               f"{fmt(cost['compile_sensitivity_s'])} s and {fmt(cost['compile_simulate_s'])} s. Sweeps: "
               + ", ".join(f"D = {r['drag']:g} {len(r['sweep'].variants)} variants in {fmt(r['sweep_seconds'])} s"
                           for r in runs) + ".", ""]
    for r in runs:
        md += [f"## Detail at D = {r['drag']:g}", "", *detail_table(rough, r["drag"]), ""]
    paths += common.write_tables(out, "roughness", rough, md)
    for name, rows in (("acceptance", accept), ("horizon", horizon), ("exact_scan", exact_pts),
                       ("exact_summary", exact_sum)):
        if rows:
            fields = list(dict.fromkeys(k for r in rows for k in r))
            paths.append(common.write_csv(out / f"{name}.csv", rows, fields))
    scan_rows = []
    for r in runs:
        res = r["sweep"]
        for b in r["blocks"]:
            for k, rel in enumerate(b["rel"]):
                i = b["slice"].start + k
                scan_rows.append({"drag": r["drag"], "kind": b["kind"], "parameter": b["param"],
                                  "relative_offset": float(rel), "value": float(b["p0"] * (1 + rel)),
                                  "result": int(res.result[i]),
                                  **{m: float(res.metrics[m][i]) for m in r["metrics"]}})
    paths.append(common.write_csv(out / "scans.csv", scan_rows))
    if rank:
        rows = [{"seed": s, "rank": k + 1, **x} for s in (0, 1) for k, x in enumerate(rank["seeds"][s]["rows"])]
        paths.append(common.write_csv(out / "ranking.csv", rows))
    if honest:
        paths.append(common.write_csv(out / "honesty.csv", honest["rows"]))
    return paths


# --- figures ---------------------------------------------------------------------------
def plot_metric(out: Path, runs, metric: str) -> list[str]:
    """Rows: drag x parameter; left the ±1 % scan (and the ±2σ acceptance scan), right
    ±10 %; LS lines, the smoothed sensitivity g ± 2 SE as a wedge, the pointwise slope."""
    import numpy as np

    plt = common.pyplot()
    panels = [(r, p) for r in runs for p in dict.fromkeys(b["param"] for b in r["blocks"])]
    fig, axes = plt.subplots(len(panels), 2, figsize=(12, 2.6 * len(panels)), squeeze=False, constrained_layout=True)
    for row, (r, p) in enumerate(panels):
        res, sens = r["sweep"], r["sens"][metric]
        i = list(sens.names).index(p)
        g, se = float(sens.gradient[0, i]), float(sens.standard_error[0, i])
        pw = float(r["pointwise"][metric].gradient[0, i])
        bl = [b for b in r["blocks"] if b["param"] == p]
        scans = [b for b in bl if b["kind"] == "scan"]
        acc = [b for b in bl if b["kind"] == "accept"]
        for col, group in enumerate(([scans[0], *acc], [scans[1]])):
            ax = axes[row, col]
            ys_all = []
            for k, b in enumerate(group):
                x = b["p0"] * (1 + b["rel"])
                y = block_values(res, b, metric)
                ys_all.append(y)
                lab = ("±2σ scan" if b["kind"] == "accept" else f"±{100 * b['scale']:g} % scan")
                ax.plot(x, y, "o" if k == 0 else "s", ms=3, color=f"C{k}", alpha=0.8, label=lab)
                f = line_fit(x, y)
                if math.isfinite(f["slope"]):
                    ax.plot(x, f["intercept"] + f["slope"] * (x - f["x0"]), "-", color=f"C{k}", lw=1,
                            label=f"LS slope {f['slope']:.3g} ± {f['slope_se']:.2g}")
            yy = np.concatenate(ys_all)
            yy = yy[np.isfinite(yy)]
            lo, hi = (float(yy.min()), float(yy.max())) if yy.size else (0.0, 1.0)
            pad = 0.15 * (hi - lo) if hi > lo else max(abs(hi), 1e-12) * 0.01
            ref = group[-1] if col == 0 else group[0]
            x = ref["p0"] * (1 + np.linspace(ref["rel"].min(), ref["rel"].max(), 50))
            f = line_fit(ref["p0"] * (1 + ref["rel"]), block_values(res, ref, metric))
            y0 = f["intercept"] + f["slope"] * (ref["p0"] - f["x0"]) if math.isfinite(f["slope"]) else 0.5 * (lo + hi)
            if math.isfinite(g) and math.isfinite(se):
                ax.fill_between(x, y0 + (g - 2 * se) * (x - ref["p0"]), y0 + (g + 2 * se) * (x - ref["p0"]),
                                color="C3", alpha=0.2, label=f"smoothed {g:.3g} ± 2·{se:.2g}")
            if math.isfinite(pw):
                ax.plot(x, y0 + pw * (x - ref["p0"]), ":", color="0.3", lw=1, label=f"pointwise {pw:.3g}")
            ax.set_ylim(lo - pad, hi + pad)
            ax.locator_params(axis="x", nbins=5)
            ax.set_xlabel(f"{p} [{param_unit(p)}]")
            ax.set_ylabel(f"{metric} [{unit(metric)}]", fontsize=8)
            ax.set_title(f"D = {r['drag']:g} N m s/rad, {p}", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6, loc="best")
    fig.suptitle(f"{metric}: scans at ±1 % (and ±2σ) and ±10 %, least-squares lines, smoothed sensitivity "
                 "± 2 SE (wedge), pointwise derivative (dotted)", fontsize=10)
    return common.save(fig, out / f"scan_{metric}.png", dpi=90)


def plot_horizon(out: Path, horizon, runs) -> list[str]:
    if not horizon:
        return []
    plt = common.pyplot()
    params = list(dict.fromkeys(r["parameter"] for r in horizon))
    groups = (("transmission", "transmission"), ("final drive + vehicle", ("final_drive", "vehicle")))
    fig, axes = plt.subplots(2, len(params), figsize=(6.5 * len(params), 8), squeeze=False, constrained_layout=True)
    t_rel = runs[0]["release_time"]
    for c, p in enumerate(params):
        for g, (title, prefix) in enumerate(groups):
            ax = axes[g, c]
            metrics = [m for m in dict.fromkeys(r["metric"] for r in horizon) if m.startswith(prefix)]
            for k, m in enumerate(metrics):
                sel = sorted((r for r in horizon if r["parameter"] == p and r["metric"] == m), key=lambda r: r["t1"])
                ax.plot([r["t1"] for r in sel], [r["R_1pct"] for r in sel], marker="o", color=f"C{k % 10}",
                        ls="-" if k < 10 else "--", label=m)
            ax.axhspan(CHAOTIC_ROUGHNESS, 1.05, color="C3", alpha=0.08)
            ax.axhspan(0, SMOOTH_ROUGHNESS, color="C2", alpha=0.08)
            ax.axvline(t_rel, color="0.4", ls="--", lw=0.8)
            ax.set_ylim(0, 1.05)
            ax.set_xlabel("horizon t1 [s]")
            ax.set_ylabel("roughness R of the ±1 % scan [-]")
            ax.set_title(f"{title}, against {p} (dashed: brake release)", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle(f"Roughness vs horizon (D = {runs[0]['drag']:g} N m s/rad; green smooth, red chaotic)")
    return common.save(fig, out / "roughness_vs_t1.png")


def plot_exact(out: Path, run) -> list[str]:
    import numpy as np

    exact = run.get("exact") or []
    if not exact:
        return []
    plt = common.pyplot()
    keys = ("impact_energy", "peak_impact_velocity", "first_reengagement_velocity")
    fig, axes = plt.subplots(2, 3, figsize=(15, 7.5), constrained_layout=True)
    scan = next(b for b in run["blocks"] if b["kind"] == "scan" and b["param"] == "turbine_drag"
                and b["scale"] == SCALES[1])
    eps = next(b for b in run["eps_blocks"] if b["kind"] == "scan" and b["scale"] == SCALES[1])
    d = np.array([r["turbine_drag"] for r in exact])
    for i, mesh in enumerate(("transmission", "final_drive")):
        for j, key in enumerate(keys):
            ax = axes[i, j]
            m = f"{mesh}.{key}"
            ax.plot(d, [r[m] for r in exact], "ko-", ms=4, label="exact reference")
            ax.plot(scan["p0"] * (1 + scan["rel"]), block_values(run["sweep"], scan, m), "o-", ms=2, lw=0.6,
                    color="C0", label="surrogate, ε = 10 nm")
            ax.plot(eps["p0"] * (1 + eps["rel"]), block_values(run["eps_sweep"], eps, m), "s-", ms=2, lw=0.6,
                    color="C1", alpha=0.7, label="surrogate, ε = 1 nm")
            ax.set_xlabel("turbine drag D [N m s/rad]")
            ax.set_ylabel(f"{m} [{unit(m)}]", fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle(f"Exact reference vs surrogates over turbine drag ±10 % (D = {run['drag']:g} N m s/rad)")
    return common.save(fig, out / "exact_scan.png")


# --- command line ----------------------------------------------------------------------
def _count(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be ≥ 0: {text!r}")
    return n


def parser():
    p = common.parser("roughness", __doc__, DEFAULT_OUT,
                      quick="D = 2 only, turbine drag only, 11-point scans, horizons 0.81/0.86/1 s, no exact scan")
    p.add_argument("--drags", type=common.positive, nargs="+", default=None,
                   help="turbine drags D [N m s/rad] (default 2 0.5; the horizon cuts and the exact scan at the first)")
    p.add_argument("--params", nargs="+", default=None, choices=PARAMS,
                   help=f"scanned parameters (default all: {' '.join(PARAMS)})")
    p.add_argument("--points", type=_count, default=None, help="points per scan (default 41; 11 with --quick)")
    p.add_argument("--t1-cuts", type=common.positive, nargs="+", default=None,
                   help=f"horizons [s] of the horizon-cut scans (default {' '.join(map(str, T1_CUTS))})")
    p.add_argument("--t1-params", nargs="+", default=None, choices=PARAMS,
                   help="parameters of the horizon-cut scans (default turbine_drag lash_transmission)")
    p.add_argument("--exact-points", type=_count, default=None,
                   help="exact solves of the turbine-drag scan over ±10 %% (default 41, the scan's own points; 0 with "
                        "--quick; ~8 s each)")
    p.add_argument("--ranking", action="store_true",
                   help="also the top-5 ranking over every default parameter for seeds 0 and 1 (58 x 17 lanes each)")
    p.add_argument("--honesty", type=_count, default=0, metavar="N",
                   help="also the acceptance sensitivities for seeds 0 … N−1 at the first drag, their spread against "
                        "their standard errors (N ≥ 2; 12 seeds ≈ 3 min on one device)")
    p.add_argument("--replot", action="store_true",
                   help="no solves: tables and figures again from the results.pkl of an earlier run in --out "
                        "(with --ranking or --honesty: added to it if it has none)")
    p.add_argument("--chunk", type=_count, default=None, help="lanes per sweep batch (default: about two scans, dividing the main sweep evenly)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = common.resolve(parser().parse_args(argv), drags=((common.HIGH_DRAG, common.LOW_DRAG), (common.HIGH_DRAG,)),
                          params=(PARAMS, ("turbine_drag",)), points=(41, 11), t1_cuts=(T1_CUTS, QUICK_T1_CUTS),
                          t1_params=(("turbine_drag", "lash_transmission"), ("turbine_drag",)),
                          exact_points=(41, 0))
    if args.points < 5:
        parser().error("--points must be at least 5")
    if args.honesty == 1:
        parser().error("--honesty needs at least 2 seeds (a spread)")
    if args.honesty and not set(args.params or PARAMS) & set(ACCEPT_PARAMS):
        parser().error(f"--honesty checks the acceptance parameters ({', '.join(ACCEPT_PARAMS)}); --params has none")
    if args.chunk == 0:
        args.chunk = None
    args.params = list(dict.fromkeys(args.params))
    args.t1_params = [p for p in dict.fromkeys(args.t1_params)]
    out = common.output_dir(args)
    start = time.perf_counter()
    if args.replot:
        with open(out / "results.pkl", "rb") as fh:
            saved = pickle.load(fh)
        runs, rank, honest = saved["runs"], saved["rank"], saved.get("honest")
        args.points = saved["points"]
        added = False
        if args.ranking and rank is None:  # add the ranking to an earlier run
            rank = saved["rank"] = ranking(args, runs[0]["drag"])
            added = True
        if args.honesty and honest is None:  # and the honesty check
            honest = saved["honest"] = honesty(args, runs[0]["drag"])
            added = True
        if added:
            with open(out / "results.pkl", "wb") as fh:
                pickle.dump(saved, fh)
    else:
        runs = [run_drag(args, d, k == 0) for k, d in enumerate(args.drags)]
        rank = ranking(args, args.drags[0]) if args.ranking else None
        honest = honesty(args, args.drags[0]) if args.honesty else None
        try:  # the raw results, for --replot
            with open(out / "results.pkl", "wb") as fh:
                pickle.dump({"runs": runs, "rank": rank, "honest": honest, "points": args.points}, fh)
        except Exception as err:  # noqa: BLE001 - the tables and figures matter more
            print(f"results.pkl not written: {err}", flush=True)
    rough = [r for run in runs for r in roughness_rows(run)]
    accept = [r for run in runs for r in acceptance_rows(run)]
    horizon = horizon_rows(runs[0])
    exact_pts, exact_sum = exact_rows(runs[0])
    r0 = runs[0]
    import jax

    cost = {"n_params": len(r0["sens_params"]), "params": r0["sens_params"],
            "lanes": r0["sens_lanes"], "seconds": r0["sens_seconds"],
            "simulate_s": r0["simulate"]["seconds"], "simulate_steps": r0["simulate"]["n_steps"],
            "simulate_default_s": r0["simulate_default_eps"]["seconds"],
            "solves": r0["sens_seconds"] / r0["simulate"]["seconds"], "devices": len(jax.devices()),
            **r0["compile"]}
    claim_rows = claims(rough, accept, horizon, exact_sum, rank, cost, runs, honest)
    paths = write_tables(out, runs, rough, accept, horizon, exact_pts, exact_sum, rank, cost, claim_rows, args,
                         honest)
    for m in r0["metrics"]:
        paths += plot_metric(out, runs, m)
    paths += plot_horizon(out, horizon, runs)
    paths += plot_exact(out, r0)
    common.report("roughness", paths, start, claim_rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
