"""Brake-release study: clunk vs release duration and tap level, and what it costs in response.

Published claim (issue text): "the brake release and the axle modes trigger the first
separations; ... slower tip-in/out or brake application reduces clunk at the cost of
response." Tested here for the brake: on the default hill crest (high turbine drag
D = 2 N m s/rad, exact event-driven reference `measure(s, "exact")`), the brake-release
ramp duration is swept (default 0.01, 0.02 [the spec's], 0.05, 0.1, 0.2 s) at the
spec's 1500 N m tap, and the tap level (750, 1500, 2250 N m) at the spec's 0.02 s
release. Everything else (tap at 4.0 s, release at 4.48 s, re-apply 0.05 s after the
release ends, 800 N m hold) is the spec's §6.

Clunk: per mesh the §7 metrics (first separation, clunk events, peak impact velocity,
impact energy, time in clearance) and the vehicle's peak fore-aft jerk.
Response, from the vehicle deceleration a = −dv/dt with v = r_w θ̇_vehicle (the wheel /
vehicle DOF speed of the solution, `jaxclunk.solve.state.unflatten` + `absolute`):

- release lag: time from the start of the release until the deceleration has dropped by
  half the tap's rigid-body deceleration (tap level × r_w / J_eq, J_eq the driveline's
  rigid-body inertia at the wheel);
- mean deceleration over the 0.2 s after the release starts (the vehicle still braking
  after the driver has let go);
- time to the hold level: from the start of the release until the deceleration first
  reaches 90 % of its hold-level value (its mean over the last 0.1 s of the horizon)
  after the re-apply begins.

Checked: each slower release than the spec's has less total impact energy and no higher
peak impact velocity than the spec's 0.02 s (and a faster one more); the release lag
and the time to the hold level grow with the duration (the cost; the second partly by
construction, as the re-apply follows the end of the release after a fixed 0.05 s). For the tap level (no published number): a lighter
tap releases less torque, so the expectation is less clunk and less deceleration.

Writes into `--out` (default out/brake_release): `brake_release.md`, `brake_release.csv`,
`release_duration.png` (clunk and response vs duration), `tap_level.png`,
`deceleration.png` (vehicle deceleration and brake torque histories of every run) and
`mesh_displacement_fast_vs_slow.png` (the spec's release against the slowest).

    python studies/brake_release.py [--out DIR] [--t1 T] [--sample-dt DT] [--quick]
        [--durations S ...] [--tap-levels NM ...] [--drag D]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

DEFAULT_OUT = "out/brake_release"
DURATIONS = (0.01, 0.02, 0.05, 0.1, 0.2)  # s
TAP_LEVELS = (750.0, 1500.0, 2250.0)  # N m
SPEC_DURATION = 0.02
SPEC_TAP = 1500.0
PRE_WINDOW = 0.05  # s before the release: the tap's deceleration
RELEASE_WINDOW = 0.2  # s after the release starts: mean deceleration
HOLD_WINDOW = 0.1  # s at the end of the horizon: hold-level deceleration
HOLD_FRACTION = 0.9


# --- running ---------------------------------------------------------------------------
def run(base, duration: float, tap: float, sample_dt: float) -> dict:
    from jaxclunk import set_parameters

    s = set_parameters(base, {"brake_release_duration": duration, "brake_tap_level": tap})
    res = common.measure_run(s, "exact", sample_dt, f"release {duration:g} s, tap {tap:g} N m",
                             duration=duration, tap=tap)
    res["response"] = response(s, res["sol"])
    return res


# --- response --------------------------------------------------------------------------
def deceleration(scenario, sol):
    """(t, v, a_dec): vehicle speed v [m/s] (`jaxclunk.vehicle_speed`) and deceleration
    −dv/dt [m/s²] on the dense samples."""
    import numpy as np

    from jaxclunk import vehicle_speed

    t, v = vehicle_speed(scenario, sol.ts, sol.ys)
    return t, v, -np.gradient(v, t)


def response(scenario, sol) -> dict:
    """The response numbers of the module docstring (None where the horizon is too short)."""
    import numpy as np

    from jaxclunk import equivalent_inertia

    t, v, dec = deceleration(scenario, sol)
    b = scenario.brake
    t_rel = float(b.release_time)
    t_reapply = t_rel + float(b.release_duration) + float(b.reapply_delay)
    t_hold = t_reapply + float(b.reapply_rise)
    t1 = float(scenario.t1)

    def mean_over(lo, hi):
        sel = (t >= lo) & (t <= hi)
        return float(np.mean(dec[sel])) if sel.sum() >= 2 and hi <= t1 + 1e-12 else None

    def first_after(lo, cond):
        idx = np.nonzero((t >= lo) & cond)[0]
        return float(t[idx[0]]) if idx.size else None

    d_pre = mean_over(t_rel - PRE_WINDOW, t_rel)
    tap_dec = float(b.tap_level) * float(scenario.rolling_radius) / equivalent_inertia(scenario)  # J_eq at the wheel
    lag = None
    if d_pre is not None:
        t50 = first_after(t_rel, dec <= d_pre - 0.5 * tap_dec)
        lag = None if t50 is None else t50 - t_rel
    d_window = mean_over(t_rel, t_rel + RELEASE_WINDOW)
    d_hold = mean_over(t1 - HOLD_WINDOW, t1) if t1 - HOLD_WINDOW >= t_hold + 0.05 else None
    to_hold = None
    if d_hold is not None and d_hold > 0:
        th = first_after(t_reapply, dec >= HOLD_FRACTION * d_hold)
        to_hold = None if th is None else th - t_rel
    return {"decel_before_release": d_pre, "tap_rigid_decel": tap_dec, "release_lag": lag,
            "mean_decel_after_release": d_window, "hold_decel": d_hold, "time_to_hold": to_hold,
            "speed_at_end": float(v[-1]) if v.size else None}


# --- table -----------------------------------------------------------------------------
RESPONSE = (
    ("decel_before_release", "deceleration before the release", "m/s²"),
    ("release_lag", "release lag (deceleration down by ½ tap)", "s"),
    ("mean_decel_after_release", f"mean deceleration {RELEASE_WINDOW:g} s after the release starts", "m/s²"),
    ("hold_decel", "hold-level deceleration", "m/s²"),
    ("time_to_hold", f"time to {HOLD_FRACTION:.0%} of the hold level (from the release)", "s"),
    ("speed_at_end", "speed at the end", "m/s"),
)


def summary(res: dict) -> dict:
    """One flat record per run: release, tap, clunk (`common.clunk_record`), response."""
    rec = {"release_duration_s": res["duration"], "tap_level_N_m": res["tap"],
           "release_time_s": float(res["scenario"].brake.release_time), **common.clunk_record(res["metrics"])}
    rec.update({f"response.{key}": res["response"][key] for key, _, _ in RESPONSE})
    return rec


def less_clunk(a: dict, b: dict) -> bool:
    """Run a has less clunk than run b: lower total impact energy, peak velocity no higher."""
    ea, eb = a["total.impact_energy"], b["total.impact_energy"]
    va, vb = a["max.peak_impact_velocity"], b["max.peak_impact_velocity"]
    return (ea < eb or (ea == eb == 0)) and va <= vb


def _non_increasing(values) -> bool:
    return all(b <= a + 1e-12 for a, b in zip(values, values[1:]))


def _early(rec: dict) -> str:
    return common.early_separation(rec, rec["release_time_s"])


def _clunk_numbers(r: dict) -> str:
    return (f"{r['total.impact_energy']:.3g} J / {r['max.peak_impact_velocity']:.3g} m/s / "
            f"{r['total.n_events']} events{_early(r)}")


def verdicts(records: list[dict]) -> tuple[dict, list[dict]]:
    """Per-run 'agrees' cells and the claim rows (claim, numbers, agrees)."""
    fmt, yes = common.fmt, common.yes
    dur = sorted((r for r in records if r["tap_level_N_m"] == SPEC_TAP), key=lambda r: r["release_duration_s"])
    tap = sorted((r for r in records if r["release_duration_s"] == SPEC_DURATION), key=lambda r: r["tap_level_N_m"])
    ref = next((r for r in dur if r["release_duration_s"] == SPEC_DURATION), None)
    cells, claims = {}, []
    if ref is not None:
        for r in dur:
            key = (r["release_duration_s"], r["tap_level_N_m"])
            if r is ref:
                cells[key] = "reference"
            elif r["release_duration_s"] > SPEC_DURATION:
                cells[key] = yes(less_clunk(r, ref))
            else:
                cells[key] = yes(not less_clunk(r, ref) and r["total.impact_energy"] >= ref["total.impact_energy"])
    if len(dur) >= 2:
        ok = (_non_increasing([r["total.impact_energy"] for r in dur])
              and _non_increasing([r["max.peak_impact_velocity"] for r in dur]))
        claims.append({"claim": "slower brake release reduces clunk (total impact energy and peak impact velocity "
                                "do not grow with the release duration)",
                       "numbers": ", ".join(f"{r['release_duration_s']:g} s: {_clunk_numbers(r)}" for r in dur),
                       "agrees": yes(ok)})
        lags = [r["response.release_lag"] for r in dur]
        holds = [r["response.time_to_hold"] for r in dur]
        ok = all(x is not None for x in lags) and all(b >= a for a, b in zip(lags, lags[1:]))
        if all(x is not None for x in holds):  # unavailable on a short horizon
            ok = ok and all(b >= a for a, b in zip(holds, holds[1:]))
        nums = ", ".join(f"{r['release_duration_s']:g} s: lag {fmt(r['response.release_lag'])} s, mean decel "
                         f"{fmt(r['response.mean_decel_after_release'])} m/s², hold reached "
                         f"{fmt(r['response.time_to_hold'])} s" for r in dur)
        claims.append({"claim": "... at the cost of response (the release lag and the time to the hold level grow "
                                "with the duration)", "numbers": nums, "agrees": yes(ok)})
    if len(tap) >= 2:
        e = [r["total.impact_energy"] for r in tap]
        v = [r["max.peak_impact_velocity"] for r in tap]
        d = [r["response.decel_before_release"] for r in tap]
        ok = _non_increasing(e[::-1]) and _non_increasing(v[::-1])
        cost = all(x is not None for x in d) and _non_increasing(d[::-1])
        nums = ", ".join(f"{r['tap_level_N_m']:g} N m: {_clunk_numbers(r)}, decel "
                         f"{fmt(r['response.decel_before_release'])} m/s²" for r in tap)
        claims.append({"claim": "a lower tap level reduces clunk (total impact energy and peak impact velocity "
                                "grow with the tap level)", "numbers": nums, "agrees": yes(ok)})
        claims.append({"claim": "... at the cost of deceleration (less deceleration during the tap)",
                       "numbers": ", ".join(f"{r['tap_level_N_m']:g} N m: {fmt(r['response.decel_before_release'])}"
                                            " m/s²" for r in tap), "agrees": yes(cost)})
    return cells, claims


# --- writing ---------------------------------------------------------------------------
def write_tables(results: list[dict], out: Path) -> tuple[list[str], list[dict]]:
    records = [summary(r) for r in results]
    cells, claims = verdicts(records)
    for r in records:
        r["agrees"] = cells.get((r["release_duration_s"], r["tap_level_N_m"]), "")
    meshes = list(results[0]["sol"].mesh_names)
    columns = [("release_duration_s", "release [s]"), ("tap_level_N_m", "tap [N m]"),
               *common.mesh_columns(meshes, ("first_separation", "n_events", "peak_impact_velocity",
                                             "impact_energy", "time_in_clearance")),
               ("total.impact_energy", "total energy [J]"), ("vehicle.peak_jerk", "peak jerk [m/s³]"),
               ("response.decel_before_release", "decel before [m/s²]"),
               ("response.release_lag", "release lag [s]"),
               ("response.mean_decel_after_release", f"mean decel {RELEASE_WINDOW:g} s after [m/s²]"),
               ("response.time_to_hold", "to hold [s]"), ("agrees", "agrees")]
    s = results[0]["scenario"]
    md = ["# Brake release: clunk vs release duration and tap level", "",
          "Published claim: slower tip-in/out or brake application reduces clunk at the cost of response. "
          f"Hill crest, D = {float(s.turbine_drag.drag):g} N m s/rad, exact law, {common.horizon_note(s)}. "
          "Generated by `studies/brake_release.py`.", "",
          "'agrees' per run: a slower release than the spec's 0.02 s has less total impact energy and no higher "
          "peak impact velocity (a faster one: more). Response from the vehicle deceleration −dv/dt, "
          "v = r_w θ̇_vehicle; release lag = time from the start of the release until the deceleration has "
          "dropped by half the tap's rigid-body deceleration; 'to hold' = time from the start of the release to "
          f"{HOLD_FRACTION:.0%} of the hold-level deceleration (mean over the last {HOLD_WINDOW:g} s).", ""]
    for title, sel in ((f"Release duration (tap {SPEC_TAP:g} N m)", lambda r: r["tap_level_N_m"] == SPEC_TAP),
                       (f"Tap level (release {SPEC_DURATION:g} s)",
                        lambda r: r["release_duration_s"] == SPEC_DURATION)):
        rows = sorted((r for r in records if sel(r)), key=lambda r: (r["release_duration_s"], r["tap_level_N_m"]))
        if rows:
            md += [f"## {title}", "", *common.markdown_table([c[1] for c in columns],
                                                             [[r[k] for k, _ in columns] for r in rows]), ""]
    md += common.claims_table(claims)
    md += ["## Runs", "", *common.markdown_table(
        ["release [s]", "tap [N m]", "result", "steps", "wall time [s]"],
        [[f"{r['duration']:g}", f"{r['tap']:g}", r["metrics"]["solver"]["result"], r["metrics"]["solver"]["n_steps"],
          f"{r['seconds']:.1f}"] for r in results])]
    return common.write_tables(out, "brake_release", records, md), claims


def _plot_metric_panels(axes, x, recs, meshes, xlabel, logx):
    """Three panels: impact energy + peak velocity; events + jerk; response times."""
    import numpy as np

    def col(key):
        return np.array([np.nan if r[key] is None else r[key] for r in recs], dtype=float)

    def legend(ax, twin):
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = twin.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7)

    for k, mesh in enumerate(meshes):
        axes[0].plot(x, col(f"{mesh}.impact_energy"), "o-", color=f"C{k}",
                     label=f"impact energy, {mesh.replace('_', ' ')}")
    axes[0].plot(x, col("total.impact_energy"), "s-", color="k", label="impact energy, total")
    axes[0].set_ylabel("impact energy [J] (solid)")
    ax2 = axes[0].twinx()
    for k, mesh in enumerate(meshes):
        ax2.plot(x, col(f"{mesh}.peak_impact_velocity"), "^:", color=f"C{k}",
                 label=f"peak impact velocity, {mesh.replace('_', ' ')}")
    ax2.set_ylabel("peak impact velocity [m/s] (dotted)")
    legend(axes[0], ax2)
    axes[0].set_title("clunk: impact energy and peak impact velocity", fontsize=10)

    for k, mesh in enumerate(meshes):
        axes[1].plot(x, col(f"{mesh}.n_events"), "o-", color=f"C{k}", label=f"clunk events, {mesh.replace('_', ' ')}")
    axes[1].set_ylabel("clunk events [-] (solid)")
    ax3 = axes[1].twinx()
    ax3.plot(x, col("vehicle.peak_jerk"), "d--", color="C3", label="vehicle peak jerk")
    ax3.set_ylabel("peak fore-aft jerk [m/s³] (dashed)")
    legend(axes[1], ax3)
    axes[1].set_title("clunk events and vehicle jerk", fontsize=10)

    axes[2].plot(x, col("response.release_lag"), "o-", color="C4", label="release lag (decel. down by ½ tap)")
    axes[2].plot(x, col("response.time_to_hold"), "s-", color="C5", label=f"time to {HOLD_FRACTION:.0%} of hold decel.")
    axes[2].set_ylabel("time from the release start [s] (solid)")
    ax4 = axes[2].twinx()
    ax4.plot(x, col("response.mean_decel_after_release"), "^:", color="C6",
             label=f"mean decel. {RELEASE_WINDOW:g} s after release")
    ax4.plot(x, col("response.decel_before_release"), "v:", color="C7", label="decel. before release")
    ax4.set_ylabel("deceleration [m/s²] (dotted)")
    legend(axes[2], ax4)
    axes[2].set_title("response (the cost)", fontsize=10)
    for ax in axes:
        if logx:
            common.log_ticks(ax, x)
        else:
            ax.set_xticks(x)
            ax.set_xticklabels([f"{v:g}" for v in x])
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)


def plot_sweeps(results: list[dict], out: Path) -> list[str]:
    import numpy as np

    plt = common.pyplot()
    records = [summary(r) for r in results]
    meshes = list(results[0]["sol"].mesh_names)
    paths = []
    for name, sel, xkey, xlabel, logx, title in (
        ("release_duration", lambda r: r["tap_level_N_m"] == SPEC_TAP, "release_duration_s",
         "brake-release duration [s]", True, f"Clunk and response vs brake-release duration (tap {SPEC_TAP:g} N m)"),
        ("tap_level", lambda r: r["release_duration_s"] == SPEC_DURATION, "tap_level_N_m", "brake tap level [N m]",
         False, f"Clunk and response vs brake tap level (release {SPEC_DURATION:g} s)"),
    ):
        recs = sorted((r for r in records if sel(r)), key=lambda r: r[xkey])
        fig, axes = plt.subplots(1, 3, figsize=(16, 4.6), constrained_layout=True)
        _plot_metric_panels(axes, np.array([r[xkey] for r in recs], dtype=float), recs, meshes, xlabel, logx)
        fig.suptitle(title)
        paths += common.save(fig, out / f"{name}.png")
    return paths


def plot_deceleration(results: list[dict], out: Path) -> list[str]:
    """Vehicle deceleration and brake torque around the release, every run."""
    import jax
    import numpy as np

    plt = common.pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(14, 7), sharex=True, constrained_layout=True)
    t_rel = float(results[0]["scenario"].brake.release_time)
    lo, hi = t_rel - 0.25, min(t_rel + 0.52, float(results[0]["scenario"].t1))
    for c, (title, sel, lab) in enumerate((
        (f"release duration (tap {SPEC_TAP:g} N m)", lambda r: r["tap"] == SPEC_TAP,
         lambda r: f"release {r['duration']:g} s"),
        (f"tap level (release {SPEC_DURATION:g} s)", lambda r: r["duration"] == SPEC_DURATION,
         lambda r: f"tap {r['tap']:g} N m"),
    )):
        runs = sorted((r for r in results if sel(r)), key=lambda r: (r["duration"], r["tap"]))
        for k, r in enumerate(runs):
            t, v, dec = deceleration(r["scenario"], r["sol"])
            win = (t >= lo) & (t <= hi)
            axes[0, c].plot(t[win], dec[win], color=f"C{k}", lw=1.0, label=lab(r))
            brake = np.asarray(jax.vmap(r["scenario"].brake)(t[win]))
            axes[1, c].plot(t[win], brake, color=f"C{k}", lw=1.0, label=lab(r))
            lag = r["response"]["release_lag"]
            if lag is not None:
                axes[0, c].axvline(t_rel + lag, color=f"C{k}", lw=0.7, ls=":")
        axes[0, c].set_title(title, fontsize=10)
        axes[0, c].set_ylabel("vehicle deceleration −dv/dt [m/s²]")
        axes[1, c].set_ylabel("total brake torque [N m]")
        axes[1, c].set_xlabel("time t [s]")
        for ax in axes[:, c]:
            ax.axvline(t_rel, color="0.4", lw=0.8, ls="--")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    axes[0, 0].set_xlim(lo, hi)
    fig.suptitle("Vehicle deceleration around the brake release (dotted: release lag reached; dashed: release start)")
    return common.save(fig, out / "deceleration.png")


# --- command line ----------------------------------------------------------------------
def parser():
    p = common.parser("brake_release", __doc__, DEFAULT_OUT,
                      quick="releases 0.02 and 0.1 s, the spec's tap only (unless given)")
    p.add_argument("--durations", type=common.positive, nargs="+", default=None,
                   help=f"release durations [s] (default {' '.join(map(str, DURATIONS))}; {SPEC_DURATION:g} is added)")
    p.add_argument("--tap-levels", type=common.positive, nargs="+", default=None,
                   help=f"tap levels [N m] (default {' '.join(f'{v:g}' for v in TAP_LEVELS)}; {SPEC_TAP:g} is added)")
    p.add_argument("--drag", type=common.positive, default=common.HIGH_DRAG,
                   help=f"turbine drag D [N m s/rad] (default {common.HIGH_DRAG:g})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = common.resolve(parser().parse_args(argv), durations=(DURATIONS, (SPEC_DURATION, 0.1)),
                          tap_levels=(TAP_LEVELS, (SPEC_TAP,)))
    durations = sorted(set(args.durations) | {SPEC_DURATION})
    taps = sorted(set(args.tap_levels) | {SPEC_TAP})
    out = common.output_dir(args)
    start = time.perf_counter()
    base = common.base_scenario(args, args.drag)
    results = [run(base, d, SPEC_TAP, args.sample_dt) for d in durations]
    results += [run(base, SPEC_DURATION, tap, args.sample_dt) for tap in taps if tap != SPEC_TAP]
    paths, claims = write_tables(results, out)
    paths += plot_sweeps(results, out)
    paths += plot_deceleration(results, out)
    spec = next(r for r in results if r["duration"] == SPEC_DURATION and r["tap"] == SPEC_TAP)
    slow = max((r for r in results if r["tap"] == SPEC_TAP), key=lambda r: r["duration"])
    paths += common.mesh_comparison(out, spec, slow, [f"release {spec['duration']:g} s",
                                                      f"release {slow['duration']:g} s"],
                                    "mesh_displacement_fast_vs_slow")
    common.report("brake-release", paths, start, claims)
    return 0


if __name__ == "__main__":
    sys.exit(main())
