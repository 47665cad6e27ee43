"""Turbine drag vs axle-mode damping: which one reduces clunk on the hill crest?

Published remarks (issue text): "the brake release and the axle modes trigger the first
separations; torque-converter damping has limited effect", i.e. raising the damping of
the axle modes (≈ 32–33 Hz, modes 2–3) matters more for clunk than raising the turbine
dynamic drag D (which damps shuffle, mode 1).

On the default hill crest (exact event-driven reference, `measure(s, "exact")`) this
study sweeps, as a full grid, the turbine drag D (default 0.5, 1, 2, 4 N m s/rad) and an
axle-damping scale factor (default × 1, 2, 4) applied to the element dampings of the
right and left driveshafts and tyres (`element.{right,left}_{driveshaft,tyre}.damping`;
the right driveshaft's default damping is 0, so scaling leaves it at 0). For each run:

- modal damping ratios ζ of shuffle (mode 1) and the axle modes (modes 2–3) from
  `jaxclunk.model.linear.modal_analysis(model, turbine_drag=D, drag_node="turbine")`;
- the clunk metrics of docs/model.md §7 per mesh (first separation, clunk events, peak impact
  velocity, impact energy, time in clearance) and the vehicle's peak jerk.

Checked, with the numbers:

1. axle damping reduces clunk more than turbine drag: for each base drag D and factor f
   in the grid with D·f also in it, raising the axle damping × f (at D) reduces the total
   impact energy (both meshes) more than raising the drag D → D·f (at axle × 1);
2. torque-converter damping has limited effect: over the drag sweep (axle × 1) the total
   impact energy changes by less than a factor 2 and the clunk-event count by at most 1.

Writes into `--out` (default out/drag_vs_axle_damping): `drag_vs_axle_damping.md`,
`drag_vs_axle_damping.csv`, `clunk_vs_damping.png` (clunk metrics vs D, a line per
axle scale), `modal_damping.png` (ζ of modes 1–3 vs D, a line per axle scale; and the
total impact energy against the axle-mode and shuffle damping ratios) and
`mesh_displacement_axle_damping.png` (spec damping against the highest axle scale).

    python studies/drag_vs_axle_damping.py [--out DIR] [--t1 T] [--sample-dt DT] [--quick]
        [--drags D ...] [--axle-scales F ...]
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

DEFAULT_OUT = "out/drag_vs_axle_damping"
DRAGS = (0.5, 1.0, 2.0, 4.0)  # N m s/rad
AXLE_SCALES = (1.0, 2.0, 4.0)
AXLE_ELEMENTS = ("right_driveshaft", "left_driveshaft", "right_tyre", "left_tyre")
AXLE_MODES = (1, 2)  # 0-based indices of modes 2 and 3
SHUFFLE_MODE = 0
LIMITED_ENERGY_FACTOR = 2.0
LIMITED_EVENTS = 1


def variant(base, drag: float, axle_scale: float):
    """`base` with turbine drag D and the axle element dampings × `axle_scale`."""
    from jaxclunk import get_parameter, set_parameters

    values = {"turbine_drag": drag}
    for name in AXLE_ELEMENTS:
        key = f"element.{name}.damping"
        values[key] = axle_scale * float(get_parameter(base, key))
    return set_parameters(base, values)


# --- running ---------------------------------------------------------------------------
def modal_damping(scenario) -> dict:
    import numpy as np

    from jaxclunk import modal_analysis

    modes = modal_analysis(scenario.model, turbine_drag=scenario.turbine_drag.drag, drag_node=scenario.engine_node)
    zeta = np.asarray(modes.damping_ratios)
    f = np.asarray(modes.frequencies_hz)
    return {"zeta_shuffle": float(zeta[SHUFFLE_MODE]), "zeta_mode2": float(zeta[AXLE_MODES[0]]),
            "zeta_mode3": float(zeta[AXLE_MODES[1]]), "f_shuffle_hz": float(f[SHUFFLE_MODE]),
            "f_mode2_hz": float(f[AXLE_MODES[0]]), "f_mode3_hz": float(f[AXLE_MODES[1]])}


def run(base, drag: float, axle_scale: float, sample_dt: float) -> dict:
    s = variant(base, drag, axle_scale)
    res = common.measure_run(s, "exact", sample_dt, f"D = {drag:g}, axle × {axle_scale:g}", drag=drag,
                             axle_scale=axle_scale)
    res["modal"] = modal_damping(s)
    return res


# --- records and claims ----------------------------------------------------------------
def record(res: dict) -> dict:
    return {"turbine_drag_N_m_s_rad": res["drag"], "axle_damping_scale": res["axle_scale"],
            "release_time_s": float(res["scenario"].brake.release_time), **res["modal"],
            **common.clunk_record(res["metrics"])}


def _find(records, drag, scale):
    return next((r for r in records if math.isclose(r["turbine_drag_N_m_s_rad"], drag)
                 and math.isclose(r["axle_damping_scale"], scale)), None)


def _reduction(before: dict, after: dict, key: str) -> float | None:
    """Relative reduction of `key` from `before` to `after` (positive = less clunk)."""
    b, a = before[key], after[key]
    if b == 0:
        return 0.0 if a == 0 else -math.inf
    return (b - a) / b


def comparisons(records: list[dict]) -> list[dict]:
    """Matched-factor comparisons: drag D → D·f (axle × 1) against axle × f (at D)."""
    drags = sorted({r["turbine_drag_N_m_s_rad"] for r in records})
    scales = sorted({r["axle_damping_scale"] for r in records})
    out = []
    for d in drags:
        base = _find(records, d, 1.0)
        if base is None:
            continue
        for f in scales:
            if f == 1.0:
                continue
            more_drag, more_axle = _find(records, d * f, 1.0), _find(records, d, f)
            if more_drag is None or more_axle is None:
                continue
            row = {"base_drag": d, "factor": f, "base": base, "more_drag": more_drag, "more_axle": more_axle}
            for key in ("total.impact_energy", "max.peak_impact_velocity"):
                row[f"drag_reduction.{key}"] = _reduction(base, more_drag, key)
                row[f"axle_reduction.{key}"] = _reduction(base, more_axle, key)
            row["drag_events"] = more_drag["total.n_events"] - base["total.n_events"]
            row["axle_events"] = more_axle["total.n_events"] - base["total.n_events"]
            e_d, e_a = row["drag_reduction.total.impact_energy"], row["axle_reduction.total.impact_energy"]
            row["agrees"] = common.yes(e_a > e_d)
            out.append(row)
    return out


def limited_drag_effect(records: list[dict]) -> dict | None:
    runs = sorted((r for r in records if r["axle_damping_scale"] == 1.0), key=lambda r: r["turbine_drag_N_m_s_rad"])
    if len(runs) < 2:
        return None
    e = [r["total.impact_energy"] for r in runs]
    n = [r["total.n_events"] for r in runs]
    lo, hi = min(e), max(e)
    factor = math.inf if lo == 0 and hi > 0 else (1.0 if hi == 0 else hi / lo)
    ok = factor < LIMITED_ENERGY_FACTOR and max(n) - min(n) <= LIMITED_EVENTS
    nums = ", ".join(f"D = {r['turbine_drag_N_m_s_rad']:g}: {r['total.impact_energy']:.3g} J / "
                     f"{r['max.peak_impact_velocity']:.3g} m/s / {r['total.n_events']} events{common.early_separation(r, r['release_time_s'])}"
                     for r in runs)
    return {"runs": runs, "energy_factor": factor, "events_spread": max(n) - min(n), "numbers": nums, "agrees": common.yes(ok)}


def _pct(x) -> str:
    return "none" if x is None else ("−∞ %" if x == -math.inf else f"{x * 100:+.1f} %")


def write_tables(results: list[dict], out: Path):
    records = [record(r) for r in results]
    comps = comparisons(records)
    claims = claim_rows(comps, limited_drag_effect(records))
    meshes = list(results[0]["sol"].mesh_names)
    s = results[0]["scenario"]
    columns = [("turbine_drag_N_m_s_rad", "D [N m s/rad]"), ("axle_damping_scale", "axle ×"),
               ("zeta_shuffle", "ζ₁ shuffle [%]"), ("zeta_mode2", "ζ₂ axle [%]"), ("zeta_mode3", "ζ₃ axle [%]"),
               *common.mesh_columns(meshes), ("total.n_events", "events"),
               ("total.impact_energy", "total energy [J]"), ("vehicle.peak_jerk", "peak jerk [m/s³]")]
    percent = {"zeta_shuffle", "zeta_mode2", "zeta_mode3"}
    runs = sorted(records, key=lambda r: (r["axle_damping_scale"], r["turbine_drag_N_m_s_rad"]))
    md = ["# Turbine drag vs axle-mode damping", "",
          "Published remarks: the axle modes trigger the first separations; torque-converter damping has limited "
          "effect (raising the axle-mode damping should matter more than the turbine drag). Hill crest, exact law, "
          f"{common.horizon_note(s)}; axle scale × f multiplies "
          "the damping of the right/left driveshafts and tyres (the right driveshaft's is 0 and stays 0). "
          "ζ from `modal_analysis` (turbine drag as an absolute damper on the turbine). "
          "Generated by `studies/drag_vs_axle_damping.py`.", "",
          "## Runs", "", *common.markdown_table(
              [c[1] for c in columns],
              [[f"{r[k] * 100:.2f}" if k in percent else r[k] for k, _ in columns] for r in runs]),
          "", "## Axle damping × f against turbine drag D → D·f", "",
          "Reduction of the clunk metrics relative to (D, axle × 1); positive = less clunk. "
          "'agrees': raising the axle damping reduces the total impact energy more than raising the drag.", ""]
    head = ["base D", "f", "drag →", "ζ₁ / ζ₂ after more drag [%]", "energy reduction, more drag",
            "peak-v reduction, more drag", "Δ events, more drag", "ζ₁ / ζ₂ after more axle damping [%]",
            "energy reduction, axle × f", "peak-v reduction, axle × f", "Δ events, axle × f", "agrees"]
    rows = [[f"{c['base_drag']:g}", f"{c['factor']:g}", f"{c['base_drag'] * c['factor']:g}",
             f"{c['more_drag']['zeta_shuffle'] * 100:.1f} / {c['more_drag']['zeta_mode2'] * 100:.1f}",
             _pct(c["drag_reduction.total.impact_energy"]), _pct(c["drag_reduction.max.peak_impact_velocity"]),
             f"{c['drag_events']:+d}",
             f"{c['more_axle']['zeta_shuffle'] * 100:.1f} / {c['more_axle']['zeta_mode2'] * 100:.1f}",
             _pct(c["axle_reduction.total.impact_energy"]), _pct(c["axle_reduction.max.peak_impact_velocity"]),
             f"{c['axle_events']:+d}", c["agrees"]] for c in comps]
    md += common.markdown_table(head, rows or [["(no matched pair in this grid)"] + [""] * (len(head) - 1)])
    md += ["", *common.claims_table(claims), "## Solver", "", *common.markdown_table(
        ["D", "axle ×", "result", "steps", "wall time [s]"],
        [[f"{r['drag']:g}", f"{r['axle_scale']:g}", r["metrics"]["solver"]["result"],
          r["metrics"]["solver"]["n_steps"], f"{r['seconds']:.1f}"] for r in results])]
    return common.write_tables(out, "drag_vs_axle_damping", records, md), claims


def claim_rows(comps: list[dict], limited: dict | None) -> list[dict]:
    rows = []
    if comps:
        ok = all(c["agrees"] == "yes" for c in comps)
        nums = "; ".join(f"from D = {c['base_drag']:g}, × {c['factor']:g}: energy "
                         f"{_pct(c['drag_reduction.total.impact_energy'])} (drag) vs "
                         f"{_pct(c['axle_reduction.total.impact_energy'])} (axle)" for c in comps)
        rows.append({"claim": "raising the axle-mode damping reduces clunk (total impact energy) more than raising "
                              "the turbine drag by the same factor", "numbers": nums,
                     "agrees": common.yes(ok) if ok or not any(c["agrees"] == "yes" for c in comps)
                     else f"partly ({sum(c['agrees'] == 'yes' for c in comps)} of {len(comps)})"})
    if limited is not None:
        rows.append({"claim": f"torque-converter damping has limited effect (over the drag sweep the total impact "
                              f"energy changes by less than × {LIMITED_ENERGY_FACTOR:g} and the event count by at "
                              f"most {LIMITED_EVENTS})",
                     "numbers": f"{limited['numbers']}; energy max/min × {common.fmt(limited['energy_factor'])}, events "
                                f"spread {limited['events_spread']}", "agrees": limited["agrees"]})
    return rows


def _by_scale(records, scale):
    return sorted((r for r in records if r["axle_damping_scale"] == scale), key=lambda r: r["turbine_drag_N_m_s_rad"])


def plot_clunk(records: list[dict], out: Path) -> list[str]:
    plt = common.pyplot()
    scales = sorted({r["axle_damping_scale"] for r in records})
    drags = sorted({r["turbine_drag_N_m_s_rad"] for r in records})
    panels = (("total.impact_energy", "total impact energy (both meshes) [J]"),
              ("max.peak_impact_velocity", "peak impact velocity (max over meshes) [m/s]"),
              ("total.n_events", "clunk events (both meshes) [-]"),
              ("vehicle.peak_jerk", "vehicle peak fore-aft jerk [m/s³]"))
    fig, axes = plt.subplots(1, len(panels), figsize=(18, 4.6), constrained_layout=True)
    for ax, (key, ylabel) in zip(axes, panels):
        for k, f in enumerate(scales):
            runs = _by_scale(records, f)
            ax.plot([r["turbine_drag_N_m_s_rad"] for r in runs], [r[key] for r in runs], "o-", color=f"C{k}",
                    label=f"axle damping × {f:g} (ζ₂ ≈ {runs[0]['zeta_mode2'] * 100:.1f} %)")
        common.log_ticks(ax, drags)
        ax.set_xlabel("turbine drag D [N m s/rad]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Hill-crest clunk vs turbine drag, a line per axle-damping scale (exact law)")
    return common.save(fig, out / "clunk_vs_damping.png")


def plot_modal(records: list[dict], out: Path) -> list[str]:
    plt = common.pyplot()
    scales = sorted({r["axle_damping_scale"] for r in records})
    drags = sorted({r["turbine_drag_N_m_s_rad"] for r in records})
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2), constrained_layout=True)
    for k, f in enumerate(scales):
        runs = _by_scale(records, f)
        d = [r["turbine_drag_N_m_s_rad"] for r in runs]
        for key, style, what in (("zeta_shuffle", "o-", "mode 1 (shuffle)"), ("zeta_mode2", "s--", "mode 2 (axle)"),
                                 ("zeta_mode3", "^:", "mode 3 (axle)")):
            axes[0].plot(d, [r[key] * 100 for r in runs], style, color=f"C{k}", label=f"{what}, axle × {f:g}")
    common.log_ticks(axes[0], drags)
    axes[0].set_xlabel("turbine drag D [N m s/rad]")
    axes[0].set_ylabel("modal damping ratio ζ [%]")
    axes[0].set_title("modal damping (modal_analysis)", fontsize=10)
    axes[0].legend(fontsize=6, ncol=len(scales), loc="upper center", bbox_to_anchor=(0.5, -0.16))
    for ax, key, xlabel in ((axes[1], "zeta_mode2", "axle-mode damping ζ₂ [%]"),
                            (axes[2], "zeta_shuffle", "shuffle damping ζ₁ [%]")):
        for k, f in enumerate(scales):
            runs = [r for r in records if r["axle_damping_scale"] == f]
            ax.scatter([r[key] * 100 for r in runs], [r["total.impact_energy"] for r in runs], color=f"C{k}",
                       label=f"axle × {f:g}", zorder=3)
            for r in runs:
                ax.annotate(f"D={r['turbine_drag_N_m_s_rad']:g}", (r[key] * 100, r["total.impact_energy"]),
                            fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel(xlabel)
        ax.set_yscale("log")
        ax.set_ylabel("total impact energy (both meshes) [J] (log)")
        ax.legend(fontsize=7)
        ax.set_title(f"clunk against {xlabel.split(' ζ')[0]}", fontsize=10)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle("Modal damping of shuffle and the axle modes, and the clunk it goes with")
    return common.save(fig, out / "modal_damping.png")


# --- command line ----------------------------------------------------------------------
def parser():
    p = common.parser("drag_vs_axle_damping", __doc__, DEFAULT_OUT, quick="D = 1, 2 and axle × 1, 2 (unless given)")
    p.add_argument("--drags", type=common.positive, nargs="+", default=None,
                   help=f"turbine drags D [N m s/rad] (default {' '.join(f'{d:g}' for d in DRAGS)})")
    p.add_argument("--axle-scales", type=common.positive, nargs="+", default=None,
                   help=f"axle-damping scale factors (default {' '.join(f'{f:g}' for f in AXLE_SCALES)}; 1 is added)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = common.resolve(parser().parse_args(argv), drags=(DRAGS, (1.0, 2.0)), axle_scales=(AXLE_SCALES, (1.0, 2.0)))
    drags = sorted(set(args.drags))
    scales = sorted(set(args.axle_scales) | {1.0})
    out = common.output_dir(args)
    start = time.perf_counter()
    base = common.base_scenario(args)
    results = [run(base, d, f, args.sample_dt) for f in scales for d in drags]
    paths, claims = write_tables(results, out)
    records = [record(r) for r in results]
    paths += plot_clunk(records, out)
    paths += plot_modal(records, out)
    ref_drag = common.HIGH_DRAG if common.HIGH_DRAG in drags else drags[-1]
    spec = next(r for r in results if r["drag"] == ref_drag and r["axle_scale"] == 1.0)
    most = next(r for r in results if r["drag"] == ref_drag and r["axle_scale"] == scales[-1])
    paths += common.mesh_comparison(out, spec, most, [f"D = {ref_drag:g}, axle × 1",
                                                      f"D = {ref_drag:g}, axle × {scales[-1]:g}"],
                                    "mesh_displacement_axle_damping")
    common.report("drag vs axle damping", paths, start, claims)
    return 0


if __name__ == "__main__":
    sys.exit(main())
