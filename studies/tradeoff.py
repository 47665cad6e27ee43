"""Trade-off study: expected clunk against vehicle response, the paper's conclusion quantified.

The paper concludes: "Reducing the rate of application of tip-in/out or brake torque will
attenuate the problem, however, this is to the detriment of vehicle response." Here, on
the hill crest (docs/model.md §6, turbine drag D = 2 N m s/rad), three families of
designs are compared:

(a) the tip-out ramp duration (`throttle_tip_out_duration`; the spec's 0.2 s among them),
(b) the brake-release ramp duration (`brake_release_duration`; the spec's 0.02 s),
(c) a shaped brake release through three knots (`jaxclunk.shaped_release`, levels
    λ₁ … λ₃ of the tap torque at ¼, ½, ¾ of a `--shape-duration` release), the levels
    optimised by projected gradient descent on the expected clunk, its gradient the
    smoothed (zeroth-order, joint) sensitivity `jaxclunk.gradient(..., smoothing=...)`
    over the knots and the uncertain parameters together, so that it is the derivative
    of the expected clunk over the same kind of jitter; under the response constraint
    Σλᵢ ≤ 3/2: the brake torque is off on average no later than along the linear ramp of
    the same duration (the input's centroid lag at most D/2), λᵢ ∈ [0.02, 1].

Clunk: the total impact energy of the transmission and final-drive meshes [J] (§7). It
is a chaotic function of the parameters after the release, so a design is rated only by
its ensemble mean ± standard error over K replicates that jitter the uncertain parameters
(`JITTERED`, uniform on their tolerance bands `jaxclunk.tolerance_bands`, drawn by `--seed`),
the same K draws for every design (common random numbers), smoothed law (ε = 1 nm): one
`jaxclunk.sweep(..., replicates=K, jitter=...)` ensemble of every design.

Response (`jaxclunk.metrics.response`, from a dense smoothed solve of each design at the
nominal parameters; the vehicle response is not chaotic): after the tip-out the time to
90 % of the deceleration change and the centroid lag of the wheel (axle) torque; after
the release the time to 90 % of the rigid-body acceleration change.

Exact check: the chosen designs (the spec's, the optimised shape, and the knee of (b): the
linear release with the least expected clunk that still clunks) are solved with the exact
law (`jaxclunk.measure(s, "exact")`) over the same K replicates; each passes when its
smoothed and exact ensemble means differ by at most 2 standard errors of the difference
(`agrees`).

Writes into `--out` (default out/tradeoff): `tradeoff.csv` / `.md` (one row per design:
parameter values, response metrics, expected clunk ± s.e. smoothed and, where checked,
exact), `pareto.png` (expected clunk with error bars against each family's response
metric) and `shape.png` (the brake torque of the shaped and linear releases).

    python studies/tradeoff.py [--out DIR] [--quick] [--replicates K] [--iterations N]
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

DEFAULT_OUT = "out/tradeoff"
MESHES = ("transmission", "final_drive")
CLUNK = tuple(f"{m}.impact_energy" for m in MESHES)

#: The main uncertain parameters, jittered over their tolerance bands (`jaxclunk.tolerance_bands`:
#: lashes ± 25 %, turbine drag ± 20 %, road load ± 20 %, initial speed ± 0.5 m/s).
JITTERED = ("lash_transmission", "lash_final_drive", "turbine_drag", "road_load", "initial_speed")

TIP_OUT = (0.05, 0.1, 0.2, 0.3, 0.4)  # s; the release at 4.48 s bounds the window
RELEASE = (0.01, 0.02, 0.05, 0.1, 0.2)  # s
SPEC_TIP_OUT, SPEC_RELEASE = 0.2, 0.02
LINEAR = (0.75, 0.5, 0.25)  # the linear ramp's levels
LEVELS = tuple(f"brake_release_level_{i}" for i in (1, 2, 3))
LEVEL_BOUNDS = (0.02, 1.0)
LEVEL_SUM = 1.5  # Σλ of the linear ramp: the response constraint
KNOT_SCALE = 0.05  # relative jitter of the knots in the smoothed gradient
ENERGY_FLOOR = 1e-9  # J: below it a clunk total counts as none (an impact at ~50 µm/s)
STEP = 0.15  # projected-gradient step, as a fraction of the level range per unit normalised gradient

FAMILY_LABELS = {"a": "tip-out duration", "b": "linear release", "c": "shaped release"}

RESPONSE = (
    ("tip_out_deceleration_delay", "tip-out: time to 90 % of the deceleration change [s]"),
    ("tip_out_wheel_torque_lag", "tip-out: wheel-torque centroid lag [s]"),
    ("release_acceleration_delay", "release: time to 90 % of the acceleration change [s]"),
)


# --- designs and ensemble ----------------------------------------------------------------
def base_scenario(args):
    """The crest (short with --quick) with the release drawn through the linear ramp's three
    levels: every design is then one scenario structure, one compiled program."""
    import jaxclunk as jc

    return jc.shaped_release(common.base_scenario(args), LINEAR)


def design(family: str, tip: float, release: float, levels=LINEAR) -> dict:
    return {"family": family, "throttle_tip_out_duration": float(tip), "brake_release_duration": float(release),
            **{name: float(v) for name, v in zip(LEVELS, levels)}}


DESIGN_PARAMS = ("throttle_tip_out_duration", "brake_release_duration", *LEVELS)


def jitter(base) -> dict:
    """{name: half-width [its unit]} of the ensemble: the tolerance bands of `JITTERED`."""
    import jaxclunk as jc

    return jc.tolerance_bands(base, JITTERED)


def ensemble_clunk(base, designs: list[dict], k: int, seed: int):
    """Smoothed clunk of every design x replicate, one `jaxclunk.sweep` ensemble (uniform on the
    bands, the same draws in every design): ([n_designs, K] totals [J], [n_designs, K,
    len(JITTERED)] the replicates' jittered values, the SweepResult)."""
    import numpy as np

    import jaxclunk as jc

    cells = jc.Variants(DESIGN_PARAMS, np.array([[d[p] for p in DESIGN_PARAMS] for d in designs]))
    res = jc.sweep(base, cells, replicates=k, jitter=jitter(base), seed=seed)
    total = sum(res.metric_grid(m) for m in CLUNK)
    draws = np.stack([res.parameter_grid(n) for n in JITTERED], axis=-1)
    return total, draws, res


def scenario_of(base, d: dict):
    import jaxclunk as jc

    return jc.set_parameters(base, {p: d[p] for p in DESIGN_PARAMS})


def response_of(base, d: dict, sample_dt: float) -> dict:
    """`jaxclunk.response_metrics` of design `d` at the nominal parameters (dense smoothed solve
    from 0.1 s before the tip-out to 0.05 s after the re-apply start)."""
    import numpy as np

    import jaxclunk as jc

    s = scenario_of(base, d)
    lo = float(s.throttle.tip_out_time) - 0.1
    hi = min(float(s.t1), float(s.brake.release_time) + 0.35)  # the longest release + delay, fixed ts shape
    ts = np.linspace(lo, hi, int(round((hi - lo) / sample_dt)) + 1)
    sim = jc.simulate(s, ts)
    if not bool(sim.ok):
        raise RuntimeError(f"tradeoff: the response solve of {d} failed")
    return jc.response_metrics(s, ts, sim.ys)


# --- the shaped release --------------------------------------------------------------------
def project(levels):
    """The nearest levels (Euclidean) within [0.02, 1]³ with Σλ ≤ `LEVEL_SUM`: clip, and if the
    sum is too large shift all levels down by the one amount (bisection) that meets it."""
    import numpy as np

    lo, hi = LEVEL_BOUNDS
    lam = np.clip(np.asarray(levels, dtype=float), lo, hi)
    if lam.sum() <= LEVEL_SUM:
        return lam
    a, b = 0.0, float(lam.max())
    for _ in range(60):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if np.clip(lam - mid, lo, hi).sum() > LEVEL_SUM else (a, mid)
    return np.clip(lam - b, lo, hi)


def optimise_shape(base, duration: float, iterations: int, samples: int, seed: int) -> tuple:
    """Projected gradient descent of the expected clunk over the three release levels at the
    release `duration` [s], from the linear ramp. Each step's gradient: the zeroth-order
    smoothed sensitivity, joint design, jittering the knots (`KNOT_SCALE`) and the uncertain
    parameters (Gaussian, σ = half-width/√3, the uniform jitter's standard deviation); its
    intercept estimates the expected clunk there. The step is normalised and shrinks,
    STEP / √(1 + iteration) × g / max|g| (the gradient's scale, in J per unit level, says
    little across iterations of a chaotic metric). Returns (levels, history): the iterate
    with the least estimated expected clunk (the ensemble of `main` rates it afresh, on
    draws of its own, so the choice among noisy estimates biases no reported number)."""
    import numpy as np

    import jaxclunk as jc

    lam = np.array(LINEAR)
    history = []
    bands = jitter(base)
    scale = {**{n: KNOT_SCALE for n in LEVELS},
             **{n: h / math.sqrt(3) / abs(float(jc.get_parameter(base, n))) for n, h in bands.items()}}
    for it in range(iterations):
        s = scenario_of(base, design("c", SPEC_TIP_OUT, duration, lam))
        t0 = time.perf_counter()
        sens = jc.gradient(s, list(CLUNK), [*LEVELS, *JITTERED], epsilon=None,
                           smoothing=jc.Smoothing(scale=scale, design="joint", samples=samples, seed=seed + it))
        g = sum(np.asarray(sens[m].gradient[0, :3]) for m in CLUNK)
        se = np.sqrt(sum(np.asarray(sens[m].standard_error[0, :3]) ** 2 for m in CLUNK))
        value = float(sum(sens[m].expected_value[0] for m in CLUNK))
        history.append({"iteration": it, "levels": lam.tolist(), "expected_clunk_J": value,
                        "gradient_J": g.tolist(), "gradient_se_J": se.tolist(),
                        "seconds": time.perf_counter() - t0})
        print(f"shape iteration {it}: levels {np.round(lam, 3).tolist()}, E[clunk] ≈ {value:.3g} J, "
              f"∂/∂λ = {np.round(g, 3).tolist()} ± {np.round(se, 3).tolist()} J, {history[-1]['seconds']:.0f} s",
              flush=True)
        step = STEP / math.sqrt(1 + it) * g / max(float(np.max(np.abs(g))), 1e-300)
        lam = project(lam - step)
    if not history:
        return lam, history
    best = min(history, key=lambda h: h["expected_clunk_J"])
    return np.array(best["levels"]), history


# --- exact check ---------------------------------------------------------------------------
def exact_clunk(base, d: dict, draws, sample_dt: float):
    """Exact-law clunk totals [J] of design `d` over its replicates `draws` [K, len(JITTERED)]
    (the jittered values the smoothed ensemble solved)."""
    import numpy as np

    import jaxclunk as jc

    s = scenario_of(base, d)
    out = []
    for row in draws:
        _, metrics = jc.measure(jc.set_parameters(s, dict(zip(JITTERED, row))), "exact", sample_dt=sample_dt)
        out.append(sum(metrics["meshes"][m]["impact_energy"] for m in MESHES))
    return np.array(out)


def agrees(r: dict) -> bool:
    """The exact check: the smoothed and exact ensemble means differ by at most 2 standard
    errors of their difference as independent estimates, √(s.e.²_smoothed + s.e.²_exact),
    plus `ENERGY_FLOOR` (designs without clunk: the smoothed surrogate counts 1e-20 J where
    the exact law has no impact at all). The paired difference (same replicates) is
    reported too: its standard error is far smaller, as the two laws track each other
    replicate by replicate, and it shows the smoothed law's own small bias."""
    diff = abs(r["clunk_smoothed_J"] - r["clunk_exact_J"])
    return diff <= 2 * math.hypot(r["clunk_smoothed_se_J"], r["clunk_exact_se_J"]) + ENERGY_FLOOR


# --- outputs -------------------------------------------------------------------------------
def write_tables(out: Path, records: list[dict], claims: list[dict], note: str, history, bands: dict) -> list[str]:
    fields = ["family", "label", *DESIGN_PARAMS, *(k for k, _ in RESPONSE), "clunk_smoothed_J",
              "clunk_smoothed_se_J", "clunk_exact_J", "clunk_exact_se_J", "difference_J", "difference_se_J",
              "exact_agrees", "replicates"]
    cols = [("label", "design"), ("throttle_tip_out_duration", "tip-out [s]"),
            ("brake_release_duration", "release [s]"), *((n, f"λ{n[-1]}") for n in LEVELS),
            *((k, k.replace("_", " ") + " [s]") for k, _ in RESPONSE),
            ("clunk_smoothed_J", "E[clunk] smoothed [J]"), ("clunk_smoothed_se_J", "± s.e."),
            ("clunk_exact_J", "E[clunk] exact [J]"), ("clunk_exact_se_J", "± s.e."), ("exact_agrees", "exact agrees")]
    md = ["# Clunk against response", "", note, "",
          f"Jitter (uniform on the tolerance bands, half-widths): {', '.join(f'{k} ±{v:g}' for k, v in bands.items())}"
          f" (SI units); "
          f"K = {records[0]['replicates']} replicates, the same draws for every design.", "",
          *common.markdown_table([c for _, c in cols], [[r.get(k) for k, _ in cols] for r in records]), "",
          "## Shape optimisation", "",
          *common.markdown_table(["iteration", "levels", "E[clunk] (gradient's intercept) [J]", "∂E/∂λ [J]", "s.e. [J]",
                                  "wall time [s]"],
                                 [[h["iteration"], str([round(v, 3) for v in h["levels"]]), h["expected_clunk_J"],
                                   str([round(v, 3) for v in h["gradient_J"]]),
                                   str([round(v, 3) for v in h["gradient_se_J"]]), f"{h['seconds']:.0f}"]
                                  for h in history]), "",
          *common.claims_table(claims)]
    return common.write_tables(out, "tradeoff", records, md, fields)


def is_spec(r: dict) -> bool:
    """The spec's design: tip-out 0.2 s, linear release 0.02 s (listed in family a)."""
    return (r["family"] == "a" and r["throttle_tip_out_duration"] == SPEC_TIP_OUT
            and r["brake_release_duration"] == SPEC_RELEASE)


def in_family(r: dict, fam: str) -> bool:
    """r belongs to family `fam`; the spec's design is a member of (a) and of (b)."""
    return r["family"] == fam or (fam == "b" and is_spec(r))


def pareto_front(records: list[dict], key: str) -> list[dict]:
    """The non-dominated designs in (response `key`, expected clunk), both to be small, in
    order of the response: each has less expected clunk than every faster design."""
    front, best = [], math.inf
    for r in sorted(records, key=lambda r: (r[key], r["clunk_smoothed_J"])):
        if r["clunk_smoothed_J"] < best:
            front.append(r)
            best = r["clunk_smoothed_J"]
    return front


def load_records(out: Path) -> tuple[list[dict], str]:
    """The design rows of `out`/tradeoff.csv (numbers as floats, 'none' as None) and the
    figure title stored in `out`/title.txt, for --replot."""
    import csv

    def cell(v):
        if v == "none":
            return None
        try:
            return float(v)
        except ValueError:
            return v

    with open(out / "tradeoff.csv", newline="") as fh:
        records = [{k: (v if k in ("family", "label", "exact_agrees") else cell(v)) for k, v in row.items()}
                   for row in csv.DictReader(fh)]
    return records, (out / "title.txt").read_text().strip()


def plot(out: Path, records: list[dict], base, title: str) -> list[str]:
    import jax
    import numpy as np

    import jaxclunk as jc

    plt = common.pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), constrained_layout=True)
    panels = (
        ("a", "tip_out_wheel_torque_lag", "tip-out wheel-torque centroid lag [s]", "(a) tip-out ramp duration",
         "throttle_tip_out_duration"),
        ("a", "tip_out_deceleration_delay", "tip-out: time to 90 % of the deceleration change [s]",
         "(a) tip-out ramp duration", "throttle_tip_out_duration"),
        ("bc", "release_acceleration_delay", "release: time to 90 % of the acceleration change [s]",
         "(b) release duration, (c) shaped release", "brake_release_duration"),
    )
    for ax, (fams, key, xlabel, sub, label_key) in zip(axes, panels):
        for fam, marker, color in (("a", "o", "C0"), ("b", "s", "C1"), ("c", "*", "C3")):
            if fam not in fams:
                continue
            rs = sorted((r for r in records if in_family(r, fam) and r[key] is not None), key=lambda r: r[label_key])
            if not rs:
                continue
            x = np.array([r[key] for r in rs])
            y = np.array([r["clunk_smoothed_J"] for r in rs])
            e = np.array([r["clunk_smoothed_se_J"] for r in rs])
            ax.errorbar(x, y, yerr=e, fmt=marker + "-" if fam != "c" else marker, color=color,
                        ms=8 if fam == "c" else 5, capsize=3, label=FAMILY_LABELS[fam] + " (smoothed, ± s.e.)")
            for r in rs:
                ax.annotate(f"{r[label_key]:g} s", (r[key], r["clunk_smoothed_J"]), textcoords="offset points",
                            xytext=(4, 4), fontsize=7, color=color)
                if r.get("clunk_exact_J") is not None:
                    ax.errorbar([r[key]], [r["clunk_exact_J"]], yerr=[r["clunk_exact_se_J"]], fmt="x", color="k",
                                capsize=3, label=None)
        front = pareto_front([r for r in records if any(in_family(r, f) for f in fams) and r[key] is not None], key)
        ax.step([r[key] for r in front], [r["clunk_smoothed_J"] for r in front], where="post", color="0.6", lw=4,
                alpha=0.35, zorder=0, label="Pareto front (non-dominated designs)")
        ax.plot([], [], "kx", label="exact law (± s.e.), chosen designs")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("expected clunk: transmission + final-drive impact energy [J]")
        ax.set_title(sub, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    paths = common.save(fig, out / "pareto.png")

    # the shaped release's brake torque against the linear ones
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    t_rel = float(base.brake.release_time)
    t = np.linspace(t_rel - 0.02, t_rel + 0.25, 1000)
    for r in records:
        if r["family"] in ("b", "c") or (r["family"] == "a" and r["throttle_tip_out_duration"] == SPEC_TIP_OUT):
            s = scenario_of(base, r)
            label = r["label"] if r["family"] != "a" else f"release {r['brake_release_duration']:g} s (spec)"
            ax.plot(t - t_rel, np.asarray(jax.vmap(s.brake)(t)), lw=2.0 if r["family"] == "c" else 0.9,
                    ls="-" if r["family"] == "c" else "--", label=label)
    ax.set_xlabel("time from the release start [s]")
    ax.set_ylabel("total brake torque [N m]")
    ax.set_title("Brake release: linear ramps and the optimised shape", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    del jc
    return paths + common.save(fig, out / "shape.png")


# --- command line --------------------------------------------------------------------------
def parser():
    p = common.parser("tradeoff", __doc__, DEFAULT_OUT,
                      quick="tip-outs 0.1, 0.2 s and releases 0.02, 0.1 s, K = 4, two shape iterations")
    p.add_argument("--replicates", type=int, default=None, help="K jittered replicates per design (default 16; 4 "
                   "with --quick)")
    p.add_argument("--iterations", type=int, default=None,
                   help="projected-gradient iterations of the shape (default 6; 2 with --quick)")
    p.add_argument("--gradient-samples", type=int, default=None,
                   help="joint smoothing samples per gradient (default 32; 12 with --quick)")
    p.add_argument("--shape-duration", type=common.positive, default=SPEC_RELEASE,
                   help=f"release duration of the shaped release [s] (default {SPEC_RELEASE:g}, the spec's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the jitter draws (default 0)")
    p.add_argument("--replot", action="store_true",
                   help="redraw the figures from the tables already in --out, without solving")
    return p


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    args = common.resolve(parser().parse_args(argv), replicates=(16, 4), iterations=(6, 2),
                          gradient_samples=(32, 12))
    if args.replicates < 2:
        raise SystemExit("tradeoff: --replicates must be at least 2 (a standard error needs two)")
    if args.iterations < 0:
        raise SystemExit("tradeoff: --iterations must be non-negative")
    out = common.output_dir(args)
    start = time.perf_counter()
    base = base_scenario(args)
    if args.replot:
        records, title = load_records(out)
        common.report("tradeoff", plot(out, records, base, title), start)
        return 0
    tips, releases = ((0.1, SPEC_TIP_OUT), (SPEC_RELEASE, 0.1)) if args.quick else (TIP_OUT, RELEASE)

    t0 = time.perf_counter()
    levels, history = optimise_shape(base, args.shape_duration, args.iterations, args.gradient_samples, args.seed)
    t_shape = time.perf_counter() - t0

    designs = [design("a", t, SPEC_RELEASE) for t in tips]
    designs += [design("b", SPEC_TIP_OUT, r) for r in releases if r != SPEC_RELEASE]
    designs.append(design("b", SPEC_TIP_OUT, args.shape_duration))  # the shape's linear counterpart (deduplicated)
    designs.append(design("c", SPEC_TIP_OUT, args.shape_duration, levels))
    unique = []
    for d in designs:  # (b)'s spec release is (a)'s spec tip-out: one design; the shape stays (c) even
        # where the optimisation kept the linear levels
        if d["family"] == "c" or not any(all(d[p] == u[p] for p in DESIGN_PARAMS) for u in unique):
            unique.append(d)
    designs = unique
    spec = next(d for d in designs if d["throttle_tip_out_duration"] == SPEC_TIP_OUT
                and d["brake_release_duration"] == SPEC_RELEASE and d["family"] == "a")

    t0 = time.perf_counter()
    totals, draws, res = ensemble_clunk(base, designs, args.replicates, args.seed)
    t_sweep = time.perf_counter() - t0
    print(f"smoothed ensemble: {len(designs)} designs x {args.replicates} replicates in {t_sweep:.0f} s "
          f"({res.n_failed} failed)", flush=True)
    t0 = time.perf_counter()
    records = []
    for d, row in zip(designs, totals):
        m, se = common.mean_se(row)
        label = (f"tip-out {d['throttle_tip_out_duration']:g} s" if d["family"] == "a"
                 else f"release {d['brake_release_duration']:g} s" + (" shaped" if d["family"] == "c" else ""))
        records.append({**d, "label": label, **response_of(base, d, args.sample_dt), "clunk_smoothed_J": m,
                        "clunk_smoothed_se_J": se, "replicates": args.replicates})
    t_resp = time.perf_counter() - t0

    # exact check of the chosen designs: the spec's, the shape, and the knee of the linear
    # releases (the least expected clunk that is still clunk: slower ones have none)
    spec_rec = records[designs.index(spec)]
    rel = [r for r in records if in_family(r, "b") and r["clunk_smoothed_J"] > ENERGY_FLOOR]
    knee = min(rel, key=lambda r: r["clunk_smoothed_J"]) if rel else spec_rec
    shaped = next(r for r in records if r["family"] == "c")
    chosen = [spec_rec, knee, shaped]
    chosen = [c for i, c in enumerate(chosen) if all(c is not o for o in chosen[:i])]
    t0 = time.perf_counter()
    claims = []
    for r in chosen:
        i = records.index(r)
        ex = exact_clunk(base, r, draws[i], min(1e-3, 10 * args.sample_dt))
        r["clunk_exact_J"], r["clunk_exact_se_J"] = common.mean_se(ex)
        r["difference_J"], r["difference_se_J"] = common.mean_se(totals[i] - ex)
        r["exact_agrees"] = common.yes(agrees(r))
        claims.append({"claim": f"{r['label']}: the exact law confirms the smoothed expected clunk within 2 s.e.",
                       "numbers": f"smoothed {r['clunk_smoothed_J']:.4g} ± {r['clunk_smoothed_se_J']:.2g} J, exact "
                                  f"{r['clunk_exact_J']:.4g} ± {r['clunk_exact_se_J']:.2g} J (paired difference "
                                  f"{r['difference_J']:.3g} ± {r['difference_se_J']:.2g} J)",
                       "agrees": r["exact_agrees"]})
        print(f"exact {r['label']}: {claims[-1]['numbers']}", flush=True)
    t_exact = time.perf_counter() - t0

    tip = sorted((r for r in records if r["family"] == "a"), key=lambda r: r["throttle_tip_out_duration"])
    decel = [r["tip_out_deceleration_delay"] for r in tip]
    lags = [r["tip_out_wheel_torque_lag"] for r in tip if r["throttle_tip_out_duration"] >= 0.1]
    lin_b = sorted((r for r in records if in_family(r, "b")), key=lambda r: r["brake_release_duration"])
    delays = [r["release_acceleration_delay"] for r in lin_b]
    claims.append({"claim": "response: the deceleration delay after the tip-out grows with its duration",
                   "numbers": ", ".join("none" if v is None else f"{v:.3g} s" for v in decel),
                   "agrees": common.yes(None not in decel and all(np.diff(decel) > 0))})
    claims.append({"claim": "response: the wheel-torque lag grows with the tip-out duration from 0.1 s (faster "
                            "ramps end within the tap's own axle-torque transient)",
                   "numbers": ", ".join(f"{v:.3g} s" for v in lags),
                   "agrees": common.yes(all(np.diff(lags) > 0))})
    claims.append({"claim": "response: the acceleration delay after the release grows with its duration",
                   "numbers": ", ".join("none" if v is None else f"{v:.3g} s" for v in delays),
                   "agrees": common.yes(None not in delays and all(np.diff(delays) > 0))})
    slow_tip, fast_tip = tip[-1], tip[0]
    z_tip = (fast_tip["clunk_smoothed_J"] - slow_tip["clunk_smoothed_J"]) / math.hypot(
        fast_tip["clunk_smoothed_se_J"], slow_tip["clunk_smoothed_se_J"])
    claims.append({"claim": "the paper: a slower tip-out attenuates the clunk (expected clunk of the slowest tip-out "
                            "more than 2 s.e. below that of the fastest)",
                   "numbers": f"{slow_tip['label']}: {slow_tip['clunk_smoothed_J']:.4g} ± "
                              f"{slow_tip['clunk_smoothed_se_J']:.2g} J, {fast_tip['label']}: "
                              f"{fast_tip['clunk_smoothed_J']:.4g} ± {fast_tip['clunk_smoothed_se_J']:.2g} J "
                              f"({z_tip:.1f} s.e.)",
                   "agrees": common.yes(z_tip > 2)})
    clunk_b = [r["clunk_smoothed_J"] for r in lin_b]
    claims.append({"claim": "the paper: a slower brake release attenuates the clunk (expected clunk non-increasing "
                            "within 2 s.e.)",
                   "numbers": ", ".join(f"{r['brake_release_duration']:g} s: {r['clunk_smoothed_J']:.3g} ± "
                                        f"{r['clunk_smoothed_se_J']:.2g} J" for r in lin_b),
                   "agrees": common.yes(all(
                       b <= a + 2 * math.hypot(ra["clunk_smoothed_se_J"], rb["clunk_smoothed_se_J"])
                       for a, b, ra, rb in zip(clunk_b, clunk_b[1:], lin_b, lin_b[1:])))})
    lin = next(r for r in records if r["family"] != "c" and r["brake_release_duration"] == args.shape_duration
               and r["throttle_tip_out_duration"] == SPEC_TIP_OUT)
    sh = shaped
    z = (lin["clunk_smoothed_J"] - sh["clunk_smoothed_J"]) / math.hypot(lin["clunk_smoothed_se_J"],
                                                                        sh["clunk_smoothed_se_J"])
    claims.append({"claim": f"the shaped release has less expected clunk than the linear {args.shape_duration:g} s "
                            "ramp at no later response",
                   "numbers": f"{sh['clunk_smoothed_J']:.4g} ± {sh['clunk_smoothed_se_J']:.2g} J vs "
                              f"{lin['clunk_smoothed_J']:.4g} ± {lin['clunk_smoothed_se_J']:.2g} J ({z:.1f} s.e.); "
                              f"release delay {sh['release_acceleration_delay']:.3g} vs "
                              f"{lin['release_acceleration_delay']:.3g} s",
                   "agrees": common.yes(z > 2 and sh["release_acceleration_delay"]
                                        <= lin["release_acceleration_delay"] + 1e-3)})

    # does the shape beat the linear releases' trade-off? Their front, linear between the
    # designs, read at the shape's response delay
    xs = [r["release_acceleration_delay"] for r in lin_b]
    if None not in xs and sh["release_acceleration_delay"] is not None:
        front_at = float(np.interp(sh["release_acceleration_delay"], xs, [r["clunk_smoothed_J"] for r in lin_b]))
        below = sh["clunk_smoothed_J"] + 2 * sh["clunk_smoothed_se_J"] < front_at
        claims.append({"claim": "the shaped release lies below the linear releases' trade-off (their expected clunk, "
                                "linear between the designs, at the shape's release delay)",
                       "numbers": f"shape {sh['clunk_smoothed_J']:.4g} ± {sh['clunk_smoothed_se_J']:.2g} J at "
                                  f"{sh['release_acceleration_delay']:.3g} s; linear releases there {front_at:.4g} J",
                       "agrees": common.yes(below)})

    held = (f"D = {common.HIGH_DRAG:g} N m s/rad, tap {float(base.brake.tap_level):g} N m, "
            f"tip-out {SPEC_TIP_OUT:g} s / release {SPEC_RELEASE:g} s unless varied; "
            f"K = {args.replicates} replicates")
    note = (f"{common.horizon_note(base)}; {held}. Run times: shape optimisation {t_shape:.0f} s, smoothed ensemble "
            f"{t_sweep:.0f} s, response solves {t_resp:.0f} s, exact checks {t_exact:.0f} s.")
    paths = write_tables(out, records, claims, note, history, jitter(base))
    title = f"Expected clunk against response on the hill crest ({held})" + (" [--quick]" if args.quick else "")
    (out / "title.txt").write_text(title + "\n")
    paths += plot(out, records, base, title)
    common.report("tradeoff", paths, start, claims)
    return 0


if __name__ == "__main__":
    sys.exit(main())
