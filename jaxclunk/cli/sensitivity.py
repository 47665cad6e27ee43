"""`jaxclunk sensitivity`: sensitivities of clunk metrics to scenario parameters, pointwise
or smoothed over a jitter, as a table, JSON or a map figure.
"""

from __future__ import annotations

import json

from .common import (
    UsageError,
    check_outputs,
    cpu_devices,
    parse_set,
    scenario_from_args,
    split_spec,
)


# --- sensitivity ------------------------------------------------------------------------------
def run(args) -> int:
    import numpy as np

    if args.map:
        check_outputs("sensitivity", figure=(args.figure or "sensitivity_map.png", False))
    from ..sensitivity import Smoothing  # numpy only: JAX's backend has not started yet

    bands = {name: value for name, (value,) in (split_spec("--band", item, 1, "sensitivity") for item in args.band)}
    if args.scale is not None and (bands or args.jitter_dist != "uniform"):
        raise UsageError("jaxclunk sensitivity: error: --band and --jitter-dist apply at the tolerance bands, "
                          "not with --scale (a relative normal jitter)")
    smoothing = None if args.pointwise else Smoothing(
        scale=args.scale, samples=args.samples, estimator=args.estimator, seed=args.seed, design=args.design,
        distribution=args.jitter_dist, bands=bands or None)
    if smoothing is not None and args.mode == "reverse":
        raise UsageError("jaxclunk sensitivity: error: --mode reverse applies to the pointwise derivative "
                          "only (add --pointwise)")
    if smoothing is not None and not smoothing.tangents:
        # the zeroth-order lanes are a sweep: split over every core. Before importing
        # jaxclunk.sensitivity, whose module-level solver options start the backend.
        cpu_devices(None)
    from ..sensitivity import GRADIENT_EPSILON, gradient
    from ..sensitivity import sensitivity_map

    scenario = scenario_from_args(args)
    # the gradients' smoothing width, unless the user sets one
    epsilon = None if "epsilon" in parse_set(args.set) else GRADIENT_EPSILON
    if args.map:
        if args.param or args.json:
            raise UsageError("jaxclunk sensitivity: error: --map differentiates by its two axes; "
                              "--param and --json apply to the point table only")
        if len(args.map) != 2:
            raise UsageError("jaxclunk sensitivity: error: --map needs exactly two axes NAME=START:STOP:N")
        axes = {}
        for item in args.map:
            name, (start, stop, n) = split_spec("--map", item, 3, "sensitivity")
            if n != int(n) or n < 2:
                raise UsageError(f"jaxclunk sensitivity: error: --map {name}: N must be a whole number >= 2")
            if stop <= start:
                raise UsageError(f"jaxclunk sensitivity: error: --map {name}: STOP must be above START")
            axes[name] = np.linspace(start, stop, int(n))
        figure = args.figure or "sensitivity_map.png"
        smap = sensitivity_map(scenario, args.metric, axes, mode=args.mode, progress=not args.quiet,
                               epsilon=epsilon, smoothing=smoothing)
        from ..plot import plot_sensitivity_map

        path = plot_sensitivity_map(smap, figure)
        failed = int(np.sum(~smap.sensitivity.ok))
        print(f"sensitivity map of {args.metric} over {' x '.join(smap.names)}: "
              f"{smap.value.size} points, {failed} failed; figure written to {path}")
        return 0 if failed == 0 else 1
    params = args.param or None  # None: every parameter (with a smoothing, every one that is not 0)
    sens = gradient(scenario, args.metric, params, mode=args.mode, epsilon=epsilon, smoothing=smoothing,
                    progress=not args.quiet and not args.json)
    if args.json:
        print(json.dumps(sens.to_json(), indent=2))
    else:
        print(sens.table(top=args.top))
    return 0 if bool(sens.ok[0]) else 1
