"""`jaxclunk modes`: natural frequencies, damping ratios and mode shapes of the preset.
"""

from __future__ import annotations

import json


# --- modes ------------------------------------------------------------------------------
def run(args) -> int:
    import numpy as np

    from ..model import presets
    from ..model import modal_analysis, normalised_shapes
    from .common import scenario_from_args

    # the powertrain of `--scenario` (the crest and the tip-in share the second-gear
    # preset); linear analysis needs only its model, with `--drag` as an absolute damper
    model = scenario_from_args(args).model
    if model.friction_elements:  # a gearbox: every gear's modes, its clutches locked
        return _gear_table(model, args)
    modes = modal_analysis(model, turbine_drag=args.drag, drag_node="turbine")
    f = np.asarray(modes.frequencies_hz)
    zeta = np.asarray(modes.damping_ratios)
    if args.json:
        shapes = np.asarray(normalised_shapes(modes.mode_shapes))
        out = {
            "frequencies_hz": [float(v) for v in f],
            "damping_ratios": [float(v) for v in zeta],
            "mode_shapes": [[float(v) for v in shapes[:, r]] for r in range(shapes.shape[1])],
            "dof_names": list(model.dof_names),
            "turbine_drag": args.drag,
            "scenario": args.scenario,
        }
        print(json.dumps(out, indent=2))
        return 0
    pub = presets.PUBLISHED_FREQUENCIES_HZ
    where = "" if args.scenario == "crest" else f" ({args.scenario} scenario)"
    print(f"Reduced AT powertrain, 2nd gear{where}: turbine drag D = {args.drag:g} N m s/rad")
    print(f"{'mode':>4}  {'description':<30} {'f [Hz]':>9} {'published':>9} {'diff':>7} {'zeta [%]':>8}")
    for r in range(len(f)):
        diff = (f[r] - pub[r]) / pub[r] * 100
        print(
            f"{r + 1:>4}  {presets.MODE_DESCRIPTIONS[r]:<30} {f[r]:9.2f} {pub[r]:9g}"
            f" {diff:+6.2f}% {zeta[r] * 100:8.2f}"
        )
    print(
        "Shuffle comes out at 7.00 Hz: the published 6.54 Hz is not reachable from the\n"
        "published parameters (docs/model.md §3); one rigid-body mode (0 Hz) is not listed."
    )
    return 0


def _gear_table(model, args) -> int:
    """The per-gear table of a gearbox (`jaxclunk.model.gearbox.modes_by_gear`)."""
    from ..model.gearbox import modes_by_gear

    rows = modes_by_gear(model, turbine_drag=args.drag)
    if args.json:
        out = [{"gear": r["gear"], "ratio": r["ratio"], "shuffle_hz": r["shuffle_hz"],
                "shuffle_zeta": r["shuffle_zeta"], "axle_hz": list(r["axle_hz"]), "axle_zeta": list(r["axle_zeta"]),
                "frequencies_hz": [m["hz"] for m in r["modes"]], "damping_ratios": [m["zeta"] for m in r["modes"]]}
               for r in rows]
        print(json.dumps({"gears": out, "turbine_drag": args.drag, "scenario": args.scenario}, indent=2))
        return 0
    print(f"Four-speed gearbox ({args.scenario} scenario), each gear's shift elements locked: "
          f"turbine drag D = {args.drag:g} N m s/rad")
    print(f"{'gear':>4} {'ratio':>7} {'shuffle [Hz]':>13} {'zeta [%]':>9} {'axle modes [Hz]':>20}")
    for r in rows:
        axle = ", ".join(f"{f:.2f}" for f in r["axle_hz"])
        print(f"{r['gear']:>4} {r['ratio']:7.3f} {r['shuffle_hz']:13.2f} {r['shuffle_zeta'] * 100:9.2f} {axle:>20}")
    return 0
