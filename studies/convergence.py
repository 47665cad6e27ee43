"""Convergence of the hill-crest clunk metrics: solver tolerance, maximum step, smoothing width.

Published claim (issue text): the analysis "also studied convergence by halving and
doubling the maximum time step", i.e. its clunk results are converged in the time
discretisation. The model spec adds (§4, §7) that the smoothed backlash law and its
metrics must converge to the exact (non-smooth) law as the smoothing width ε → 0.

On the default hill crest with high turbine drag (D = 2 N m s/rad) this study compares,
per mesh, the clunk metrics of docs/model.md §7 (first separation, clunk events, contact onsets,
peak impact velocity, total impact energy, time in clearance) of

1. the exact event-driven reference at solver tolerances × 0.5, × 2 and × 100 (`.scaled(f)`:
   rtol and every atol) of the event-driven default options (`measure`'s
   `options=None`: `jaxclunk.solve.reference.REFERENCE_OPTIONS`, which is
   Kvaerno5 at `SolverOptions()`'s tolerances × 1e-2; plain `SolverOptions()` where that
   name is absent), against those defaults; × 100 gives the plain tolerances;
2. the exact reference with the maximum step `dtmax` capped (a halving series),
   against the default (uncapped adaptive step);
3. the smoothed law (`measure(s, "smoothed")`) at ε = 1e-7, 1e-8, 1e-9 m, against the
   exact reference at default tolerances.

"Agrees" means: first separation within 0.1 ms, the same number of clunk events, and
peak impact velocity, impact energy and time in clearance within 2 % of the reference.
The raw count of contact onsets is reported but not checked (it depends on resolution
by nature, docs/model.md §7). For ε, the table also says whether the error shrinks as ε does.

Writes into `--out` (default out/convergence): `convergence.md`, `convergence.csv`,
`epsilon_error.png` (metric error vs ε, log–log), `solver_error.png` (metric change vs
tolerance factor and vs dtmax) and `mesh_displacement_exact_vs_smoothed.png` (the exact
reference against the largest ε).

    python studies/convergence.py [--out DIR] [--t1 T] [--sample-dt DT] [--quick]
        [--tolerances F ...] [--dtmax DT ...] [--epsilons EPS ...]
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

DEFAULT_OUT = "out/convergence"
# factors on every tolerance of the event-driven default; 1 is the reference, 100 gives
# the plain `SolverOptions()` tolerances (which the default was tightened from)
TOLERANCES = (1.0, 0.5, 2.0, 100.0)
DTMAX = (4e-4, 2e-4, 1e-4)  # s, maximum step: a halving series (the mean step is ≈ 2e-4 s)
EPSILONS = (1e-7, 1e-8, 1e-9)  # m

SEPARATION_TOL = 1e-4  # s
RELATIVE_TOL = 0.02
# (key in the metrics dict, label, unit, kind): kind "time" → absolute difference in s,
# "count" → difference in counts, "relative" → relative difference
METRICS = (
    ("first_separation", "first separation", "s", "time"),
    ("n_events", "clunk events", "-", "count"),
    ("n_impacts", "contact onsets", "-", "count"),
    ("peak_impact_velocity", "peak impact velocity", "m/s", "relative"),
    ("impact_energy", "impact energy", "J", "relative"),
    ("time_in_clearance", "time in clearance", "s", "relative"),
)
UNCHECKED = {"n_impacts"}


# --- running ---------------------------------------------------------------------------
def run(scenario, law: str, sample_dt: float, *, group: str, label: str, options=None,
        tol_factor: float = 1.0, dtmax=None) -> dict:
    return common.measure_run(scenario, law, sample_dt, label, options=options, group=group,
                              tol_factor=tol_factor, dtmax=dtmax,
                              epsilon=float(scenario.epsilon) if law == "smoothed" else None)


def reference_options():
    """The options `measure` uses when given none (the event-driven default)."""
    from jaxclunk.solve import REFERENCE_OPTIONS

    return REFERENCE_OPTIONS


def describe(options) -> str:
    return (f"{options.solver}, rtol {options.rtol:g}, atol angle {options.atol_angle:g} rad / speed "
            f"{options.atol_speed:g} rad/s / position {options.atol_position:g} m, PID p {options.pcoeff:g} "
            f"i {options.icoeff:g}, dtmax {options.dtmax}")


def run_all(args) -> tuple[dict, list[dict]]:
    """The reference and every variant."""
    import dataclasses

    from jaxclunk import set_parameters

    s = common.base_scenario(args)
    base = reference_options()
    ref = run(s, "exact", args.sample_dt, group="reference", label="exact, default tolerances", options=base)
    variants = []
    for f in args.tolerances:
        if f == 1.0:
            continue
        variants.append(run(s, "exact", args.sample_dt, group="tolerance", label=f"tolerances × {f:g}",
                            options=base.scaled(f), tol_factor=f))
    for dt in args.dtmax:
        variants.append(run(s, "exact", args.sample_dt, group="dtmax", label=f"dtmax = {dt:g} s",
                            options=dataclasses.replace(base, dtmax=dt), dtmax=dt))
    for eps in args.epsilons:
        variants.append(run(set_parameters(s, {"epsilon": eps}), "smoothed", args.sample_dt, group="epsilon",
                            label=f"smoothed, ε = {eps:g} m"))
    return ref, variants


# --- comparison ------------------------------------------------------------------------
def difference(kind: str, value, reference):
    """(absolute difference, relative difference or None); None values → (None, None); a
    relative difference against a zero reference is None unless both are zero."""
    if value is None or reference is None:
        return None, None
    d = value - reference
    if kind == "relative":
        return d, (d / reference if reference != 0 else (0.0 if d == 0 else None))
    return d, None


def agrees(kind: str, key: str, value, reference) -> str:
    if key in UNCHECKED:
        return ""
    if value is None or reference is None:
        return "yes" if value is None and reference is None else "NO"
    d, rel = difference(kind, value, reference)
    if kind == "time":
        return common.yes(abs(d) <= SEPARATION_TOL)
    if kind == "count":
        return common.yes(d == 0)
    return common.yes(rel is not None and abs(rel) <= RELATIVE_TOL)


def criterion(kind: str, key: str) -> str:
    if key in UNCHECKED:
        return "(resolution-dependent, not checked)"
    # no "|" in the text: it would split a Markdown table cell
    return {"time": f"within ±{SEPARATION_TOL * 1e3:g} ms", "count": "equal",
            "relative": f"within ±{RELATIVE_TOL * 100:g} %"}[kind]


def compare(ref: dict, variants: list[dict]) -> list[dict]:
    """Long-format rows: one per variant, mesh and metric, against the reference."""
    rows = []
    meshes = list(ref["sol"].mesh_names)
    for v in variants:
        for mesh in meshes:
            for key, name, unit, kind in METRICS:
                value, refv = v["metrics"]["meshes"][mesh][key], ref["metrics"]["meshes"][mesh][key]
                d, rel = difference(kind, value, refv)
                rows.append({
                    "group": v["group"], "variant": v["label"], "law": v["law"],
                    "tol_factor": v["tol_factor"], "dtmax_s": "" if v["dtmax"] is None else v["dtmax"],
                    "epsilon_m": "" if v["epsilon"] is None else v["epsilon"],
                    "mesh": mesh, "metric": name, "unit": unit,
                    "value": "none" if value is None else value, "reference": "none" if refv is None else refv,
                    "difference": "" if d is None else d, "relative_difference": "" if rel is None else rel,
                    "criterion": criterion(kind, key), "agrees": agrees(kind, key, value, refv),
                })
    return rows


def epsilon_trend(ref: dict, variants: list[dict]) -> list[dict]:
    """Per mesh and checked metric: the errors at decreasing ε, and whether the error at
    the smallest ε is the smallest (converging to the exact law; None with one ε)."""
    eps_runs = sorted((v for v in variants if v["group"] == "epsilon"), key=lambda v: -v["epsilon"])
    if not eps_runs:
        return []
    out = []
    for mesh in ref["sol"].mesh_names:
        for key, name, unit, kind in METRICS:
            if key in UNCHECKED:
                continue
            errs = [_error(kind, v["metrics"]["meshes"][mesh][key], ref["metrics"]["meshes"][mesh][key])
                    for v in eps_runs]
            signed = [difference(kind, v["metrics"]["meshes"][mesh][key], ref["metrics"]["meshes"][mesh][key])[0]
                      for v in eps_runs]
            finite = [e for e in errs if e is not None and math.isfinite(e)]
            ok = None if len(errs) < 2 else (len(finite) == len(errs) and errs[-1] <= min(errs[:-1]) + 1e-15)
            out.append({"mesh": mesh, "metric": name, "unit": unit, "kind": kind,
                        "epsilons": [v["epsilon"] for v in eps_runs], "errors": errs, "signed": signed,
                        "converging": ok})
    return out


def _error(kind, value, reference):
    """|difference| (time, count) or |relative difference|, None if undefined."""
    d, rel = difference(kind, value, reference)
    if d is None or (kind == "relative" and rel is None):
        return None
    return abs(rel) if kind == "relative" else abs(d)


# --- writing ---------------------------------------------------------------------------
def _diff_cell(row: dict) -> str:
    if row["difference"] == "":
        return "n/a"
    d, rel = row["difference"], row["relative_difference"]
    if rel != "":
        return f"{rel * 100:+.3g} %"
    if row["unit"] == "s":
        return f"{d * 1e3:+.3g} ms"
    if isinstance(d, int):
        return f"{d:+d}"
    return f"{d:+.3g} {row['unit']}"


def write_tables(ref: dict, variants: list[dict], rows: list[dict], trend: list[dict], claims: list[dict],
                 out: Path) -> list[str]:
    fmt = common.fmt
    fields = ["group", "variant", "law", "tol_factor", "dtmax_s", "epsilon_m", "mesh", "metric", "unit", "value",
              "reference", "difference", "relative_difference", "criterion", "agrees"]
    ref_rows = []
    for mesh in ref["sol"].mesh_names:
        for key, name, unit, kind in METRICS:
            value = ref["metrics"]["meshes"][mesh][key]
            ref_rows.append({"group": "reference", "variant": ref["label"], "law": "exact", "tol_factor": 1.0,
                             "dtmax_s": "", "epsilon_m": "", "mesh": mesh, "metric": name, "unit": unit,
                             "value": "none" if value is None else value, "reference": "none" if value is None else value,
                             "difference": 0 if value is not None else "", "relative_difference": "",
                             "criterion": "", "agrees": ""})
    meshes = list(ref["sol"].mesh_names)
    s = ref["scenario"]
    md = ["# Convergence of the hill-crest clunk metrics", "",
          "Published claim: convergence was studied by halving and doubling the maximum time step (the clunk "
          "results are converged); docs/model.md §4/§7: the smoothed law and its metrics converge to the exact law as "
          f"ε → 0. Hill crest, D = {float(s.turbine_drag.drag):g} N m s/rad, {common.horizon_note(s)}. "
          "Generated by `studies/convergence.py`.", "",
          f"Agrees: first separation within {SEPARATION_TOL * 1e3:g} ms, equal clunk-event count, peak impact "
          f"velocity / impact energy / time in clearance within {RELATIVE_TOL * 100:g} % of the reference "
          f"(exact law, the event-driven default options: {describe(reference_options())}). Tolerance variants "
          "scale all of those tolerances; the smoothed runs use the same options. Contact onsets are not checked "
          "(resolution-dependent).", "", *common.claims_table(claims),
          "## Runs", "", *common.markdown_table(
              ["run", "law", "result", "segments", "steps", "wall time [s]"],
              [[r["label"], r["law"], r["metrics"]["solver"]["result"], r["metrics"]["solver"]["n_segments"],
                r["metrics"]["solver"]["n_steps"], f"{r['seconds']:.1f}"] for r in [ref, *variants]]),
          "", "## Reference (exact law, default tolerances)", "", *common.markdown_table(
              ["metric", "unit", *(m.replace("_", " ") for m in meshes)],
              [[name, unit, *(fmt(ref["metrics"]["meshes"][m][key]) for m in meshes)]
               for key, name, unit, _ in METRICS])]
    titles = {"tolerance": "Solver tolerance (all tolerances × factor)", "dtmax": "Maximum time step dtmax",
              "epsilon": "Smoothing width ε (smoothed law against the exact reference)"}
    for group in ("tolerance", "dtmax", "epsilon"):
        grows = [r for r in rows if r["group"] == group]
        if not grows:
            continue
        head = ["variant", "metric", "unit"]
        for m in meshes:
            head += [f"{m.replace('_', ' ')}", "Δ"]
        head += ["criterion", "agrees"]
        table = []
        for variant in dict.fromkeys(r["variant"] for r in grows):
            for key, name, unit, kind in METRICS:
                cells, verdicts, crit = [variant, name, unit], [], ""
                for m in meshes:
                    r = next(x for x in grows if x["variant"] == variant and x["mesh"] == m and x["metric"] == name)
                    cells += [fmt(r["value"]), _diff_cell(r)]
                    verdicts.append(r["agrees"])
                    crit = r["criterion"]
                verdict = "" if not any(verdicts) else common.yes(all(v == "yes" for v in verdicts))
                table.append([*cells, crit, verdict])
        md += ["", f"## {titles[group]}", "", *common.markdown_table(head, table)]
    if trend:
        table = []
        for t in trend:
            unit = {"time": " ms", "count": "", "relative": " %"}[t["kind"]]
            scale = {"time": 1e3, "count": 1, "relative": 100}[t["kind"]]
            errs = ["none" if e is None else f"{e * scale:.3g}{unit}" for e in t["errors"]]
            table.append([t["mesh"].replace("_", " "), t["metric"], *errs,
                          "n/a (one ε)" if t["converging"] is None else common.yes(t["converging"])])
        md += ["", "## Does the smoothed-law error shrink with ε?", "", *common.markdown_table(
            ["mesh", "metric", *(f"error at ε = {e:g} m" for e in trend[0]["epsilons"]),
             "smallest ε has the smallest error"], table)]
    md += ["", "## Verdict per variant", "", *(f"- {line}" for line in verdict_lines(rows))]
    return common.write_tables(out, "convergence", ref_rows + rows, md, fields)


def verdict_lines(rows: list[dict]) -> list[str]:
    """One line per variant: does every checked number agree with the reference?"""
    lines = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        g = [r for r in rows if r["variant"] == variant and r["agrees"]]
        if not g:
            continue
        bad = [r for r in g if r["agrees"] != "yes"]
        if not bad:
            lines.append(f"{variant}: all {len(g)} checked numbers agree with the reference (yes).")
        else:
            worst = ", ".join(f"{r['mesh']} {r['metric']} {_diff_cell(r)}" for r in bad)
            lines.append(f"{variant}: {len(bad)} of {len(g)} checked numbers outside the criterion (NO): {worst}")
    return lines


def claims(rows: list[dict], trend: list[dict]) -> list[dict]:
    """The claim rows: tolerance halved/doubled, dtmax halving series, smoothed → exact."""
    out = []
    for group, claim in (
        ("tolerance", "the clunk metrics are converged in the solver tolerance (halved, doubled, × 100: "
                      "every checked number within the criterion)"),
        ("dtmax", "the clunk metrics are converged in the maximum time step (halving series)"),
        ("epsilon", "the smoothed law gives the exact law's clunk metrics (within the criterion)"),
    ):
        g = [r for r in rows if r["group"] == group and r["agrees"]]
        if not g:
            continue
        per = {}
        for r in g:
            per.setdefault(r["variant"], []).append(r)
        nums = "; ".join(
            f"{v}: " + (f"all {len(rs)} agree" if all(r["agrees"] == "yes" for r in rs) else
                        ", ".join(f"{r['mesh']} {r['metric']} {_diff_cell(r)}" for r in rs if r["agrees"] != "yes"))
            for v, rs in per.items())
        n_ok = sum(all(r["agrees"] == "yes" for r in rs) for rs in per.values())
        agrees = "yes" if n_ok == len(per) else ("NO" if n_ok == 0 else f"partly ({n_ok} of {len(per)} variants)")
        out.append({"claim": claim, "numbers": nums, "agrees": agrees})
    if trend and trend[0]["converging"] is not None:
        n_ok = sum(t["converging"] for t in trend)
        worst = "; ".join(f"{t['mesh']} {t['metric']}: " + ", ".join(
            "none" if e is None else f"{e:.3g}" for e in t["errors"]) for t in trend if not t["converging"])
        out.append({"claim": "the smoothed-law error shrinks as ε → 0 (the smallest ε has the smallest error)",
                    "numbers": f"{n_ok} of {len(trend)} metric/mesh pairs" + (f"; not: {worst}" if worst else ""),
                    "agrees": "yes" if n_ok == len(trend) else ("NO" if n_ok == 0 else
                                                               f"partly ({n_ok} of {len(trend)})")})
    return out


MESH_STYLE = {"transmission": dict(ls="-", marker="o"), "final_drive": dict(ls="--", marker="s", mfc="none")}


def _mesh_style(mesh: str) -> dict:
    return MESH_STYLE.get(mesh, dict(ls=":", marker="^"))


def plot_epsilon_error(trend: list[dict], out: Path) -> list[str]:
    """Log–log error of each metric against ε, per mesh (solid ○ transmission, dashed □
    final drive); a zero error is drawn at the floor."""
    import numpy as np

    plt = common.pyplot()
    kinds = [("relative", "|relative error| [-]"), ("time", "|Δ first separation| [s]"),
             ("count", "Δ clunk events (smoothed − exact) [-]")]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), constrained_layout=True)
    floor = {"relative": 1e-6, "time": 1e-11}
    for ax, (kind, ylabel) in zip(axes, kinds):
        names = [m for _, m, _, kd in METRICS if kd == kind]
        zero = False
        for t in (x for x in trend if x["kind"] == kind):
            eps = np.array(t["epsilons"])
            colour = f"C{list(MESH_STYLE).index(t['mesh'])}" if kind == "count" else f"C{names.index(t['metric'])}"
            style = dict(color=colour, label=f"{t['metric']}, {t['mesh'].replace('_', ' ')}", **_mesh_style(t["mesh"]))
            if kind == "count":  # signed integer differences on a linear axis
                ax.semilogx(eps, [np.nan if e is None else e for e in t["signed"]], **style)
                continue
            zero = zero or any(e == 0 for e in t["errors"])
            ax.loglog(eps, [np.nan if e is None else max(e, floor[kind]) for e in t["errors"]], **style)
        if kind == "relative":
            ax.axhline(RELATIVE_TOL, color="k", lw=0.8, ls=":", label=f"criterion {RELATIVE_TOL * 100:g} %")
            errs = [e for t in trend if t["kind"] == kind for e in t["errors"] if e]
            e = np.array(trend[0]["epsilons"])
            if errs and e.size > 1:
                ax.loglog(e, max(errs) * e / e.max(), color="0.6", lw=0.8, label="slope 1 (∝ ε)")
        elif kind == "time":
            ax.axhline(SEPARATION_TOL, color="k", lw=0.8, ls=":", label=f"criterion {SEPARATION_TOL * 1e3:g} ms")
        else:
            ax.axhline(0, color="k", lw=0.8, ls=":")
            lo, hi = ax.get_ylim()
            ax.set_ylim(min(lo, -1.5), max(hi, 1.5))
            ax.yaxis.get_major_locator().set_params(integer=True)
        if zero:
            ax.axhline(floor[kind], color="0.7", lw=0.6, label=f"zero error drawn at {floor[kind]:g}")
        ax.set_xlabel("smoothing width ε [m] (decreasing →)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        ax.invert_xaxis()
    axes[0].set_title("peak impact velocity, impact energy, time in clearance", fontsize=10)
    axes[1].set_title("first separation", fontsize=10)
    axes[2].set_title("clunk events", fontsize=10)
    fig.suptitle("Smoothed law against the exact reference (D = 2 hill crest): metric error vs smoothing width ε")
    return common.save(fig, out / "epsilon_error.png")


def plot_solver_error(ref: dict, variants: list[dict], out: Path) -> list[str]:
    """Relative change of the continuous metrics (and |Δ first separation| in s) against
    the tolerance factor and against dtmax; the clunk-event changes written in a box."""
    import numpy as np

    plt = common.pyplot()
    groups = [("tolerance", "tolerance factor (× event-driven default)", "tol_factor"), ("dtmax", "dtmax [s]", "dtmax")]
    fig, axes = plt.subplots(1, 2, figsize=(14, 5.6), constrained_layout=True, squeeze=False)
    floor = 1e-10
    for ax, (group, xlabel, xkey) in zip(axes[0], groups):
        runs = sorted((v for v in variants if v["group"] == group), key=lambda v: v[xkey])
        if not runs:
            ax.text(0.5, 0.5, f"no {group} variants run", transform=ax.transAxes, ha="center")
            ax.set_axis_off()
            continue
        x = np.array([v[xkey] for v in runs])
        for k, (key, name, unit, kind) in enumerate(m for m in METRICS if m[3] in ("relative", "time")):
            for mesh in ref["sol"].mesh_names:
                err = [_error(kind, v["metrics"]["meshes"][mesh][key], ref["metrics"]["meshes"][mesh][key])
                       for v in runs]
                err = np.array([np.nan if e is None else max(e, floor) for e in err])
                lab = f"{name}{' [s, absolute]' if kind == 'time' else ''}, {mesh.replace('_', ' ')}"
                ax.loglog(x, err, color=f"C{k}", label=lab, **_mesh_style(mesh))
        ax.axhline(RELATIVE_TOL, color="k", lw=0.8, ls=":", label=f"criterion {RELATIVE_TOL * 100:g} %")
        common.log_ticks(ax, x)
        events = [f"{v['label']}: " + ", ".join(
            f"{m.replace('_', ' ')} {v['metrics']['meshes'][m]['n_events'] - ref['metrics']['meshes'][m]['n_events']:+d}"
            for m in ref["sol"].mesh_names) for v in runs]
        ax.text(0.02, 0.98, "Δ clunk events vs reference\n" + "\n".join(events), transform=ax.transAxes,
                fontsize=7, va="top", ha="left", bbox=dict(fc="white", ec="0.7", alpha=0.9))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("|relative change| vs reference [-] (first separation: [s])")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(f"exact law: {group} (solid ○ transmission, dashed □ final drive)", fontsize=10)
    handles, labels = next((ax.get_legend_handles_labels() for ax in axes[0] if ax.get_lines()), ([], []))
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=5, fontsize=8)
    fig.suptitle("Exact reference (D = 2 hill crest): change of the clunk metrics with solver tolerance and maximum "
                 f"step (a zero change is drawn at {floor:g})")
    return common.save(fig, out / "solver_error.png")


# --- command line ----------------------------------------------------------------------
def parser():
    p = common.parser("convergence", __doc__, DEFAULT_OUT,
                      quick="ε = 1e-8 only, no tolerance or dtmax variants (unless given)")
    p.add_argument("--tolerances", type=common.positive, nargs="*", default=None,
                   help=f"tolerance factors (default {' '.join(map(str, TOLERANCES))}; 1 is the reference)")
    p.add_argument("--dtmax", type=common.positive, nargs="*", default=None,
                   help=f"maximum steps [s] (default {' '.join(map(str, DTMAX))}; none: give the flag alone)")
    p.add_argument("--epsilons", type=common.positive, nargs="*", default=None,
                   help=f"smoothing widths ε [m] (default {' '.join(map(str, EPSILONS))})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = common.resolve(parser().parse_args(argv), tolerances=(TOLERANCES, (1.0,)), dtmax=(DTMAX, ()),
                          epsilons=(EPSILONS, (1e-8,)))
    out = common.output_dir(args)
    start = time.perf_counter()
    ref, variants = run_all(args)
    rows = compare(ref, variants)
    trend = epsilon_trend(ref, variants)
    found = claims(rows, trend)
    paths = write_tables(ref, variants, rows, trend, found, out)
    eps_runs = [v for v in variants if v["group"] == "epsilon"]
    if eps_runs:
        paths += plot_epsilon_error(trend, out)
        widest = max(eps_runs, key=lambda v: v["epsilon"])
        paths += common.mesh_comparison(out, ref, widest, ["exact", f"smoothed, ε = {widest['epsilon']:g} m"],
                                        "mesh_displacement_exact_vs_smoothed")
    paths += plot_solver_error(ref, variants, out)
    for line in verdict_lines(rows):
        print(f"  {line}")
    common.report("convergence", paths, start, found)
    return 0


if __name__ == "__main__":
    sys.exit(main())
