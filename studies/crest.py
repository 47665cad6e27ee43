"""Hill-crest clunk study: high vs low turbine drag, with the non-smooth exact reference.

Reproduces the published claim of the hill-crest manoeuvre (docs/model.md §6, "Expected
behaviour"): with high turbine drag (D = 2 N m s/rad) the gears do not separate from
the tip-out alone; they separate shortly after the brake release (4.48–4.50 s) in both
meshes, with several single-sided impacts over the next 0.2 s; low drag
(D = 0.5 N m s/rad) gives more impacts.

Each claim is checked against the located contact events of
`jaxclunk.solve.reference.event_driven_solve(law="exact")` and reported with its numbers:

1. high drag: first separation in each mesh at or after the brake release (≥ 4.48 s);
2. both meshes separate after the brake release (each drag);
3. several (≥ 2) clunk events in each mesh within 0.2 s of the first separation after
   the release, all on one flank (single-sided);
4. more clunk events (both meshes together) with low drag than with high drag.

Writes into `--out` (default out/crest): the figures of `jaxclunk.plot.time_histories` (forcing,
road, speeds, input-shaft / driveshaft / output-shaft twist, mesh displacement with the
clearance band), `impacts.csv` (every contact onset), `metrics.md` and `metrics.csv`
(a table per drag with a column saying whether each number agrees with the claim).
`--smoothed` also runs the smoothed law (ε = `--epsilon`) and adds it to the tables
plus an exact-vs-smoothed mesh figure per drag.

`--quick` (the tests' size): the shortened crest of `jaxclunk.short_hill_crest` (tip-out and
tap at 0.3 s, release at 0.78 s) on a 1 s horizon, samples every 1 ms; the same files, the
claims checked against its release.

    python studies/crest.py [--out DIR] [--quick] [--t1 T] [--sample-dt DT] [--smoothed]
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402
from _common import HIGH_DRAG, LOW_DRAG  # noqa: E402

AFTER_RELEASE_WINDOW = 0.2  # s, "several single-sided impacts over the next 0.2 s"
DEFAULT_OUT = "out/crest"


# --- running ---------------------------------------------------------------------------
def run(drag: float, law: str, t1: float, sample_dt: float, epsilon: float, quick: bool = False) -> dict:
    """Solve the default hill crest (with `quick` the shortened one, `short_hill_crest`) at
    turbine drag `drag` with `law`; metrics + timing."""
    from jaxclunk import hill_crest, short_hill_crest

    scenario = (short_hill_crest if quick else hill_crest)(turbine_drag=drag, epsilon=epsilon, t1=t1)
    return common.measure_run(scenario, law, sample_dt, f"D = {drag:g} N m s/rad, {law} law", drag=drag)


# --- claims ----------------------------------------------------------------------------
def release_time(scenario) -> float:
    return float(scenario.brake.release_time)


def mesh_facts(res: dict) -> dict:
    """Per mesh: separations after the release, clunk events within the window after
    the first of them, and the flanks struck by every onset."""
    from jaxclunk.metrics import group_bursts

    sol, t_rel = res["sol"], release_time(res["scenario"])
    out = {}
    for mesh in sol.mesh_names:
        trans = [tr for tr in sol.transitions if tr.mesh == mesh]
        seps_after = [tr.t for tr in trans if tr.is_separation and tr.t >= t_rel]
        onsets = [tr for tr in trans if tr.is_onset]
        window_events, window_flanks = [], set()
        if seps_after:
            lo, hi = seps_after[0], seps_after[0] + AFTER_RELEASE_WINDOW
            inside = [tr for tr in onsets if lo <= tr.t <= hi]
            window_events = group_bursts([{"t": tr.t, "velocity": abs(tr.velocity)} for tr in inside])
            window_flanks = {_flank(tr.after) for tr in inside}
        out[mesh] = {
            "separations_after_release": len(seps_after),
            "first_separation_after_release": seps_after[0] if seps_after else None,
            "window_events": len(window_events),
            "window_flanks": window_flanks,
            "flanks": {_flank(tr.after) for tr in onsets},
        }
    return out


def _flank(mode: int) -> str:
    return "drive" if mode > 0 else "coast"


def table_rows(res: dict, high: dict | None) -> list[dict]:
    """Rows of the metrics table of one run: quantity, unit, per-mesh values, a total /
    vehicle value, the claim it is checked against and whether it agrees."""
    m = res["metrics"]["meshes"]
    meshes = list(res["sol"].mesh_names)
    facts = mesh_facts(res)
    t_rel = release_time(res["scenario"])
    is_high = res["drag"] >= HIGH_DRAG
    rows = []

    def row(quantity, unit, values, total=None, claim="", agrees=""):
        rows.append({"quantity": quantity, "unit": unit, **{k: values.get(k, "") for k in meshes},
                     "total": total, "claim": claim, "agrees": agrees})

    first = {k: m[k]["first_separation"] for k in meshes}
    if is_high:
        ok = all(v is not None and v >= t_rel for v in first.values())
        row("first separation", "s", first, None,
            f"high drag: no separation before the brake release (≥ {t_rel:g} s)", common.yes(ok))
    else:
        before = [v for v in first.values() if v is not None and v < t_rel]
        row("first separation", "s", first, None,
            "(high-drag claim only; low drag may separate at the tip-out)",
            f"n/a: separates at {min(before):.3f} s, before the release" if before else "n/a")
    seps = {k: facts[k]["separations_after_release"] for k in meshes}
    row("separations after the brake release", "-", seps, None,
        f"both meshes separate after the release (≥ {t_rel:g} s)", common.yes(all(v > 0 for v in seps.values())))
    win = {k: facts[k]["window_events"] for k in meshes}
    single = all(len(facts[k]["window_flanks"]) == 1 for k in meshes)
    flanks = {k: "/".join(sorted(facts[k]["window_flanks"])) or "none" for k in meshes}
    row(f"clunk events within {AFTER_RELEASE_WINDOW:g} s of that separation", "-", win, None,
        "several (≥ 2) impacts in each mesh over the next 0.2 s", common.yes(all(v >= 2 for v in win.values())))
    row("flank struck in that window", "-", flanks, None, "single-sided impacts", common.yes(single))
    events = {k: m[k]["n_events"] for k in meshes}
    total = sum(events.values())
    if high is not None and not is_high:
        high_total = sum(v["n_events"] for v in high["metrics"]["meshes"].values())
        row("clunk events (bursts)", "-", events, total,
            f"more clunk events than with high drag ({high_total})", common.yes(total > high_total))
    else:
        row("clunk events (bursts)", "-", events, total)
    row("impacts (contact onsets)", "-", {k: m[k]["n_impacts"] for k in meshes},
        sum(m[k]["n_impacts"] for k in meshes))
    row("flanks struck (whole run)", "-", {k: "/".join(sorted(facts[k]["flanks"])) or "none" for k in meshes})
    row("peak impact velocity", "m/s", {k: m[k]["peak_impact_velocity"] for k in meshes})
    row("impact energy", "J", {k: m[k]["impact_energy"] for k in meshes}, sum(m[k]["impact_energy"] for k in meshes))
    row("time in clearance", "s", {k: m[k]["time_in_clearance"] for k in meshes})
    row("peak contact force", "N", {k: m[k]["peak_contact_force"] for k in meshes})
    row("vehicle peak fore-aft jerk", "m/s³", {}, res["metrics"]["vehicle"]["peak_jerk"])
    return rows


# --- writing ---------------------------------------------------------------------------
def _title(res: dict) -> str:
    return f"D = {res['drag']:g} N m s/rad, {res['law']} law"


def write_metrics(results: list[dict], out: Path) -> list[str]:
    """metrics.md (a table per run) and metrics.csv (long format, one value per line)."""
    high = {r["law"]: r for r in results if r["drag"] >= HIGH_DRAG}
    md = ["# Hill-crest clunk metrics", "",
          "Claims: docs/model.md §6 'Expected behaviour' (high drag: no separation from the tip-out alone, "
          "separation after the brake release in both meshes with several single-sided impacts over "
          "0.2 s; low drag: more impacts). Generated by `studies/crest.py`.", ""]
    lines = []
    for res in results:
        meshes = list(res["sol"].mesh_names)
        rows = table_rows(res, high.get(res["law"]))
        sol, sm = res["sol"], res["metrics"]["solver"]
        note = f" ({common.QUICK_NOTE})" if common.is_quick(res["scenario"]) else ""
        md += [f"## {_title(res)}", "",
               f"Horizon 0–{float(res['scenario'].t1):g} s{note}; solver {sm['result']}, "
               f"{sm['n_segments']} segments, "
               f"{sm['n_steps']} steps, {sm['root_find_failures']} root-find fallbacks; "
               f"solve + metrics {res['seconds']:.1f} s.", ""]
        head = ["quantity", "unit", *[k.replace("_", " ") for k in meshes], "total / vehicle", "published claim", "agrees"]
        md += common.markdown_table(head, [[r["quantity"], r["unit"], *(r[k] for k in meshes),
                                            "" if r["total"] is None else r["total"], r["claim"], r["agrees"]]
                                           for r in rows])
        for r in rows:
            for where in [*meshes, "total"]:
                if (where == "total" and r[where] is None) or r[where] == "":
                    continue
                lines.append({"drag": res["drag"], "law": res["law"], "quantity": r["quantity"], "unit": r["unit"],
                              "where": where if where != "total" else "total/vehicle",
                              "value": r[where] if r[where] is not None else "none",
                              "claim": r["claim"], "agrees": r["agrees"]})
        md.append("")
    return common.write_tables(out, "metrics", lines, md)


def write_impacts(results: list[dict], out: Path) -> list[str]:
    """impacts.csv: every contact onset, with its clunk event (burst) number."""
    import numpy as np

    from jaxclunk.metrics import group_bursts
    from jaxclunk.solve import lash_properties

    path = out / "impacts.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["drag_N_m_s_rad", "law", "mesh", "impact", "event", "t_s", "flank", "velocity_m_s", "energy_J"])
        for res in results:
            _, meff = lash_properties(res["scenario"])
            meff = np.asarray(meff)
            for j, mesh in enumerate(res["sol"].mesh_names):
                onsets = [tr for tr in res["sol"].transitions if tr.mesh == mesh and tr.is_onset]
                events = group_bursts([{"t": tr.t, "velocity": abs(tr.velocity)} for tr in onsets])
                starts = np.array([ev["t"] for ev in events])
                for k, tr in enumerate(onsets):
                    ev = int(np.searchsorted(starts, tr.t, side="right"))
                    v = abs(tr.velocity)
                    w.writerow([res["drag"], res["law"], mesh, k + 1, ev, f"{tr.t:.9f}", _flank(tr.after),
                                f"{v:.6e}", f"{0.5 * meff[j] * v**2:.6e}"])
    return [str(path)]


def write_figures(results: list[dict], out: Path) -> list[str]:
    from jaxclunk import plot as plotting

    exact = {r["drag"]: r for r in results if r["law"] == "exact"}
    hi, lo = exact[HIGH_DRAG], exact[LOW_DRAG]
    paths = plotting.write_crest_figures(hi["sol"], lo["sol"], hi["scenario"], lo["scenario"], out)
    for r in results:
        if r["law"] == "smoothed" and r["drag"] in exact:
            e = exact[r["drag"]]
            paths += plotting.plot_mesh_displacement(
                e["scenario"], e["sol"], out, other=r["sol"], other_scenario=r["scenario"],
                name=f"mesh_displacement_exact_vs_smoothed_D{r['drag']:g}",
            )
    return paths


# --- command line ----------------------------------------------------------------------
def parser():
    p = common.parser("crest", __doc__, DEFAULT_OUT, quick="both drags, the exact law (and --smoothed)",
                      sample_dt_help=f"figure sampling step [s] (default {common.FULL_SAMPLE_DT:g}; "
                                     f"{common.QUICK_SAMPLE_DT:g} with --quick)")
    p.add_argument("--smoothed", action="store_true", help="also run the smoothed law")
    p.add_argument("--epsilon", type=common.positive, default=1e-7, help="smoothing width ε [m] (default 1e-7)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = common.resolve(parser().parse_args(argv))
    out = common.output_dir(args)
    start = time.perf_counter()
    laws = ["exact", "smoothed"] if args.smoothed else ["exact"]
    results = []
    for law in laws:
        for drag in (HIGH_DRAG, LOW_DRAG):
            results.append(run(drag, law, args.t1, args.sample_dt, args.epsilon, args.quick))
    tables = write_metrics(results, out) + write_impacts(results, out)
    figures = write_figures(results, out)
    for res in results:
        rows = table_rows(res, next((r for r in results if r["law"] == res["law"] and r["drag"] >= HIGH_DRAG), None))
        verdicts = [f"{r['claim']}: {r['agrees']}" for r in rows if r["agrees"]]
        print(f"{_title(res)}:")
        for v in verdicts:
            print(f"  {v}")
    print(f"tables: {', '.join(tables)}")
    print(f"figures ({len(figures)}) in {out}/: {', '.join(Path(f).name for f in figures)}")
    print(f"crest study done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
