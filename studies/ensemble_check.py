"""Ensemble check: the smoothed ensemble's expected clunk against the exact law's, over one band.

One solve of a chaotic total is one sample of its spread; what a design is worth is the
expected value over the band its parameters vary in. This study checks that the smoothed
model's expectation is the exact law's. At turbine drag D = 2 N m s/rad, drag uniform on
D (1 ± 5 %), it runs

    jaxclunk sweep --drag 2 --replicates 64 --jitter turbine_drag=5%

(`jaxclunk.sweep(scenario, replicates=64, jitter={"turbine_drag": "5%"})`: one batch of
64 smoothed solves), and the exact, non-smooth reference (`measure(s, "exact")`) at the
drags of the first 41 replicates (the same draws). Claim, per mesh (transmission and
final drive), on the total impact energy: the two means agree within 2 combined standard
errors + 5 % of the exact mean, |m̄_s − m̄_e| ≤ 2 √(se_s² + se_e²) + 0.05 |m̄_e|.

Writes into `--out` (default out/ensemble_check): `ensemble_check.md`, `ensemble_check.csv`
(one row per replicate: drag, both laws' impact energies) and `ensemble_check.png`
(the two distributions per mesh, with their means ± 2 s.e.).

    python studies/ensemble_check.py [--out DIR] [--quick] [--replicates K] [--exact N]
        [--jitter R] [--drag D]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

DEFAULT_OUT = "out/ensemble_check"
REPLICATES = 64
EXACT = 41
JITTER = 0.05  # relative half-width of the drag's band
MESHES = ("transmission", "final_drive")
#: The claim's allowance beyond 2 combined s.e.: 5 % of the exact mean.
RELATIVE_ALLOWANCE = 0.05


def agreement(smoothed, exact) -> dict:
    """Means, standard errors and the claim's check of two samples of one metric."""
    import numpy as np

    s, e = np.asarray(smoothed, dtype=float), np.asarray(exact, dtype=float)
    (ms, ses), (me, see) = common.mean_se(s), common.mean_se(e)
    allowed = 2 * float(np.hypot(ses, see)) + RELATIVE_ALLOWANCE * abs(me)
    return {"smoothed_mean": ms, "smoothed_se": ses, "n_smoothed": int(s.size), "exact_mean": me,
            "exact_se": see, "n_exact": int(e.size), "difference": ms - me, "allowed": allowed,
            "agrees": abs(ms - me) <= allowed}


def main(argv=None) -> int:
    p = common.parser("ensemble_check", __doc__, DEFAULT_OUT, quick="the shortened crest")
    p.add_argument("--replicates", type=int, default=REPLICATES, help=f"smoothed replicates (default {REPLICATES})")
    p.add_argument("--exact", type=int, default=EXACT, help=f"exact-law solves (default {EXACT})")
    p.add_argument("--jitter", type=common.positive, default=JITTER,
                   help=f"relative half-width of the drag's band (default {JITTER:g})")
    p.add_argument("--drag", type=common.positive, default=common.HIGH_DRAG, help="turbine drag D [N m s/rad]")
    args = p.parse_args(argv)
    if args.replicates < 2 or not 2 <= args.exact <= args.replicates:
        p.error("--replicates must be at least 2 and --exact between 2 and --replicates")
    common.resolve(args)
    start = time.perf_counter()
    import numpy as np

    import jaxclunk as jc

    out = common.output_dir(args)
    scenario = common.base_scenario(args, drag=args.drag)
    t0 = time.perf_counter()
    ens = jc.sweep(scenario, replicates=args.replicates, jitter={"turbine_drag": f"{100 * args.jitter:g}%"})
    smoothed_wall = time.perf_counter() - t0
    drags = ens.parameter_grid("turbine_drag")
    exact = {m: [] for m in MESHES}
    t0 = time.perf_counter()
    for d in drags[: args.exact]:
        rec = common.measure_run(jc.set_parameter(scenario, "turbine_drag", float(d)), "exact", args.sample_dt,
                                 f"exact D = {d:.4f}")
        for m in MESHES:
            exact[m].append(rec["metrics"]["meshes"][m]["impact_energy"])
    exact_wall = time.perf_counter() - t0
    claims, rows = [], []
    for m in MESHES:
        smoothed = ens.metric_grid(f"{m}.impact_energy")
        a = agreement(smoothed[np.isfinite(smoothed)], exact[m])
        claims.append({"claim": f"{m}: smoothed ensemble mean = exact mean within 2 combined s.e. + 5 %",
                       "numbers": f"smoothed {a['smoothed_mean']:.4g} ± {a['smoothed_se']:.2g} J "
                                  f"({a['n_smoothed']}), exact {a['exact_mean']:.4g} ± {a['exact_se']:.2g} J "
                                  f"({a['n_exact']}); |difference| {abs(a['difference']):.3g} ≤ {a['allowed']:.3g}",
                       **a, "agrees": common.yes(a["agrees"]), "mesh": m})
    for i, d in enumerate(drags):
        rows.append({"replicate": i, "turbine_drag": float(d),
                     **{f"smoothed.{m}.impact_energy": float(ens.metric_grid(f"{m}.impact_energy")[i]) for m in MESHES},
                     **{f"exact.{m}.impact_energy": (exact[m][i] if i < len(exact[m]) else None) for m in MESHES}})
    paths = [common.write_csv(out / "ensemble_check.csv", rows)]
    paths.append(_figure(out / "ensemble_check.png", ens, exact, claims, args, scenario))
    lines = [f"# Ensemble check: smoothed against exact expected clunk ({common.horizon_note(scenario)})", "",
             f"D = {args.drag:g} N m s/rad, drag uniform on ± {100 * args.jitter:g} %: {args.replicates} smoothed "
             f"replicates in one batch ({smoothed_wall:.1f} s, compile included) and {args.exact} exact-law solves "
             f"at the first replicates' drags ({exact_wall:.1f} s).", ""]
    lines += common.claims_table(claims)
    (out / "ensemble_check.md").write_text("\n".join(lines) + "\n")
    paths.append(str(out / "ensemble_check.md"))
    common.report("ensemble_check", paths, start, claims)
    return 0 if all(c["agrees"] == "yes" for c in claims) else 1


def _figure(path, ens, exact, claims, args, scenario) -> str:
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(MESHES), figsize=(11, 4))
    for ax, m, c in zip(axes, MESHES, claims):
        s = ens.metric_grid(f"{m}.impact_energy")
        bins = np.histogram_bin_edges(np.concatenate([s[np.isfinite(s)], exact[m]]), bins=15)
        ax.hist(s[np.isfinite(s)], bins=bins, alpha=0.5, density=True, label=f"smoothed ({c['n_smoothed']})")
        ax.hist(exact[m], bins=bins, alpha=0.5, density=True, label=f"exact ({c['n_exact']})")
        for key, colour in (("smoothed", "C0"), ("exact", "C1")):
            mean, se = c[f"{key}_mean"], c[f"{key}_se"]
            ax.axvspan(mean - 2 * se, mean + 2 * se, color=colour, alpha=0.25)
            ax.axvline(mean, color=colour)
        ax.set_xlabel(f"{m} impact energy [J]")
        ax.set_ylabel("density [1/J]")
        ax.set_title(f"{m}: means ± 2 s.e. {'agree' if c['agrees'] == 'yes' else 'DISAGREE'}", fontsize=9)
        ax.legend(fontsize=8)
    fig.suptitle(f"turbine drag {args.drag:g} N m s/rad ± {100 * args.jitter:g} % (uniform); "
                 f"{common.horizon_note(scenario)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


if __name__ == "__main__":
    raise SystemExit(main())
