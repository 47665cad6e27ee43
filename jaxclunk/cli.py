"""The `jaxclunk` command line.

Every sub-command uses the public API only. Bad arguments print one line on stderr and
exit with status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        raise _UsageError(f"{self.prog}: error: {message}")


class _UsageError(Exception):
    pass


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def _nonneg_float(text: str) -> float:
    value = _finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be non-negative: {text!r}")
    return value


# --- modes ------------------------------------------------------------------------------
def _cmd_modes(args) -> int:
    import numpy as np

    from . import presets
    from .linear import modal_analysis, normalised_shapes

    model = presets.at_second_gear()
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
        }
        print(json.dumps(out, indent=2))
        return 0
    pub = presets.PUBLISHED_FREQUENCIES_HZ
    print(f"Reduced AT powertrain, 2nd gear: turbine drag D = {args.drag:g} N m s/rad")
    print(f"{'mode':>4}  {'description':<30} {'f [Hz]':>9} {'published':>9} {'diff':>7} {'zeta [%]':>8}")
    for r in range(len(f)):
        diff = (f[r] - pub[r]) / pub[r] * 100
        print(
            f"{r + 1:>4}  {presets.MODE_DESCRIPTIONS[r]:<30} {f[r]:9.2f} {pub[r]:9g}"
            f" {diff:+6.2f}% {zeta[r] * 100:8.2f}"
        )
    print(
        "Shuffle comes out at 7.00 Hz: the published 6.54 Hz is not reachable from the\n"
        "published parameters (spec §3); one rigid-body mode (0 Hz) is not listed."
    )
    return 0


def _build_parser() -> _Parser:
    parser = _Parser(prog="jaxclunk", description="Driveline clunk and shuffle analysis.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    p = sub.add_parser("modes", help="natural frequencies, damping ratios and mode shapes")
    p.add_argument("--drag", type=_nonneg_float, default=0.0, help="turbine drag D [N m s/rad]")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_modes)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.error("a command is required (try 'jaxclunk --help')")
        return args.func(args)
    except _UsageError as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"jaxclunk: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
