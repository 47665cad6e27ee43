"""Accuracy of the default solver on the full crest: Rodas5P against Kvaerno5 at its own
tolerances and at half of them (issue 10), pointwise and over a batched drag scan.

    python benchmarks/accuracy.py [--drags 2.0,0.5] [--points 41] [--rel 0.01] [--out accuracy.json]

For each turbine drag D, four batched sweeps of the same `--points` drags D(1 + u),
u evenly spaced in ±`--rel` (the middle one is D itself), all surrogate metrics, full
0–5 s crest (`jaxclunk.sweeps.engine.sweep`):

- `rodas5p`: the default (`SolverOptions()`), `rodas5p x0.1`: the CLI's `simulate` tolerances;
- `kvaerno5`: `SolverOptions(solver="kvaerno5")`, `kvaerno5 x0.5`: its tolerances halved;
  with `--configs ...,kvaerno5 x0.25` also a quarter of them, for a control: the same
  pointwise test applied to Kvaerno5 x0.5 between Kvaerno5 and Kvaerno5 x0.25 (single
  solves at D on 2026-12-15: 8/15 at D = 2, 10/15 at D = 0.5; Rodas5P 1/15 and 4/15).

Two checks per metric:

1. **pointwise, as issue 10 words it**: at D itself, does the default lie between
   Kvaerno5 and Kvaerno5 × 0.5? And (`closer`) is it at least as close to Kvaerno5 × 0.5
   as Kvaerno5 is? After the brake release the rattle is chaotic (an impact
   oscillator; issue 11, `studies/roughness.py`): any change of the step sequence, a
   solver's or a tolerance's, moves the rattle totals by as much as a 0.1 % change of
   drag does. There the three numbers are three draws, and a third lands between the
   other two about one time in three.
2. **over the scan**: the scan mean of the default against the interval spanned by the two
   Kvaerno5 scan means, widened by two standard errors of the difference of scan means
   (σ/√n of each scan, combined). What a chaotic metric means to a user is its
   expectation over an uncontrolled small change of the design, and that is what a
   solver has to get right.

Times are reported per sweep (compile included: each configuration compiles or loads its
program). The machine is shared: they are for orientation only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import _checkout  # noqa: F401  (this checkout's jaxclunk first on sys.path)

import numpy as np

import jaxclunk  # noqa: F401  (float64, runtime set-up)
from jaxclunk.sweeps.variants import Variants
from jaxclunk.sweeps.engine import sweep
from jaxclunk.scenario.crest import hill_crest
from jaxclunk.solve.options import SolverOptions

CONFIGS = {
    "rodas5p": SolverOptions(),
    "rodas5p x0.1": SolverOptions().scaled(0.1),
    "kvaerno5": SolverOptions(solver="kvaerno5"),
    "kvaerno5 x0.5": SolverOptions(solver="kvaerno5").scaled(0.5),
    "kvaerno5 x0.25": SolverOptions(solver="kvaerno5").scaled(0.25),
}
DEFAULT, COARSE, FINE, FINER = "rodas5p", "kvaerno5", "kvaerno5 x0.5", "kvaerno5 x0.25"
DEFAULT_CONFIGS = ("rodas5p", "rodas5p x0.1", "kvaerno5", "kvaerno5 x0.5")


def scan(drag: float, points: int, rel: float, options: SolverOptions):
    """One batched sweep of `points` drags in drag·(1 ± rel): (drags, {metric: values}, ok, seconds)."""
    drags = drag * (1.0 + rel * np.linspace(-1.0, 1.0, points))
    t0 = time.perf_counter()
    res = sweep(hill_crest(turbine_drag=drag), Variants.grid({"turbine_drag": drags}), options=options,
                chunk=points)
    seconds = time.perf_counter() - t0
    return drags, {k: np.asarray(v, dtype=float) for k, v in res.metrics.items()}, np.asarray(res.ok), seconds


def mean_se(values: np.ndarray):
    v = values[np.isfinite(values)]
    if v.size < 2:
        return float("nan"), float("nan")
    return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(v.size))


def compare(runs: dict, middle: int) -> list[dict]:
    """One row per metric: the pointwise values at D, the scan means and SEs, both checks."""
    rows = []
    for name in runs[DEFAULT]["metrics"]:
        row = {"metric": name}
        for label, run in runs.items():
            values = run["metrics"][name]
            mean, se = mean_se(values)
            row[label] = {"point": float(values[middle]), "mean": mean, "se": se}
        d, c, f = row[DEFAULT], row[COARSE], row[FINE]
        lo, hi = sorted((c["point"], f["point"]))
        row["pointwise_within"] = bool(lo <= d["point"] <= hi) if np.isfinite([lo, hi, d["point"]]).all() else None
        # as close to Kvaerno5 x0.5 as Kvaerno5 itself is (halving the tolerances' own change)
        row["pointwise_closer"] = bool(abs(d["point"] - f["point"]) <= abs(c["point"] - f["point"]))
        lo, hi = sorted((c["mean"], f["mean"]))
        widen = 2.0 * math.sqrt(d["se"] ** 2 + 0.5 * (c["se"] ** 2 + f["se"] ** 2))
        row["scan_within"] = (bool(lo - widen <= d["mean"] <= hi + widen)
                              if np.isfinite([lo, hi, d["mean"], widen]).all() else None)
        row["scan_interval"] = [lo - widen, hi + widen]
        if FINER in row:  # the control: Kvaerno5 x0.5 between Kvaerno5 and Kvaerno5 x0.25
            lo, hi = sorted((c["point"], row[FINER]["point"]))
            row["control_within"] = bool(lo <= f["point"] <= hi)
        rows.append(row)
    return rows


def table(drag: float, rows: list[dict]) -> str:
    out = [f"\nD = {drag}: pointwise at D (default | Kvaerno5 | Kvaerno5 x0.5 -> within?), "
           f"scan means +- SE (default | Kvaerno5 | x0.5 -> within the widened interval?)"]
    for r in rows:
        p = " | ".join(f"{r[k]['point']:.5g}" for k in (DEFAULT, COARSE, FINE))
        m = " | ".join(f"{r[k]['mean']:.5g}+-{r[k]['se']:.2g}" for k in (DEFAULT, COARSE, FINE))
        out.append(f"  {r['metric']:42s} {p:36s} {str(r['pointwise_within']):5s}   {m:60s} {r['scan_within']}")
    n_point = sum(r["pointwise_within"] is True for r in rows)
    n_closer = sum(r["pointwise_closer"] for r in rows)
    n_scan = sum(r["scan_within"] is True for r in rows)
    out.append(f"  pointwise within: {n_point}/{len(rows)}; pointwise closer: {n_closer}/{len(rows)}; "
               f"scan within: {n_scan}/{len(rows)}")
    if rows and "control_within" in rows[0]:
        out.append(f"  control, the same pointwise test for Kvaerno5 x0.5 between Kvaerno5 and Kvaerno5 x0.25: "
                   f"{sum(r['control_within'] for r in rows)}/{len(rows)}")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drags", default="2.0,0.5")
    ap.add_argument("--points", type=int, default=41)
    ap.add_argument("--rel", type=float, default=0.01)
    ap.add_argument("--configs", default=",".join(DEFAULT_CONFIGS),
                    help=f"from {list(CONFIGS)}; add {FINER!r} for the control of the pointwise test")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if args.points < 3 or args.points % 2 == 0:
        ap.error("--points must be odd and at least 3 (the middle point is D itself)")
    if not args.rel > 0:
        ap.error("--rel must be positive")
    configs = [c.strip() for c in args.configs.split(",")]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown or not {DEFAULT, COARSE, FINE} <= set(configs):
        ap.error(f"--configs: choose from {list(CONFIGS)}, including {DEFAULT!r}, {COARSE!r} and {FINE!r}")
    report = {"points": args.points, "rel": args.rel, "drags": {}}
    for drag in (float(d) for d in args.drags.split(",")):
        runs = {}
        for label in configs:
            drags, metrics, ok, seconds = scan(drag, args.points, args.rel, CONFIGS[label])
            runs[label] = {"metrics": metrics, "ok": int(ok.sum()), "seconds": seconds}
            print(f"D = {drag}, {label}: {ok.sum()}/{ok.size} solved, {seconds:.1f} s (compile included)",
                  flush=True)
        rows = compare(runs, args.points // 2)
        print(table(drag, rows), flush=True)
        report["drags"][str(drag)] = {
            "rows": rows,
            "runs": {k: {"ok": v["ok"], "seconds": v["seconds"]} for k, v in runs.items()},
        }
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(report, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
