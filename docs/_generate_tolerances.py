"""Writes docs/tolerances.md from the tolerance table (rerun when the table changes; tests/test_ensembles.py checks it)."""
import jaxclunk as jc
from jaxclunk.scenario import NO_BAND, TOLERANCE_BANDS
from jaxclunk.scenario.upshift import power_on_upshift
sc = jc.hill_crest()
lines = ["# Tolerance bands", "",
"A sensitivity, a map or a ranking asks how the clunk moves when a parameter moves **across the band it really varies in**:",
"its manufacturing tolerance, its spread with temperature and wear, the scatter of a driver's timing. Over 1 % of a",
"parameter the chaotic rattle totals move more by chance than by trend; over these bands the trends stand out.",
"",
"The hill-crest preset's bands are `jaxclunk.scenario.TOLERANCE_BANDS` (by name, or by a pattern of dotted names: the",
"first match wins). `jaxclunk.tolerance_bands(scenario)` gives the half-width h of each band at the scenario's values,",
"in the parameter's own unit; the band of p is [p − h, p + h]. `jaxclunk sensitivity` takes them by default",
"(`--band NAME=H` overrides one, `--scale S` replaces them by a relative normal jitter), and",
"`jaxclunk sweep --jitter NAME=bands` or `--jitter bands` jitters over them.",
"",
"## The bands and their sources", "",
"| parameter | band | source or reasoning |", "|---|---|---|"]
up = power_on_upshift()


def unit_of(pattern):  # the crest's unit, or the upshift's for its own parameters
    try:
        return jc.parameter_unit(sc, pattern)
    except ValueError:
        return jc.parameter_unit(up, pattern.replace("*", "direct_clutch"))


for pattern, band in TOLERANCE_BANDS.items():
    unit = "" if band.relative is not None else " " + unit_of(pattern)
    lines.append(f"| `{pattern}` | {band.describe()}{unit} | {band.source} |")
lines += ["", "Relative bands (± r %) are taken at the parameter's value; absolute ones (± h) are in the parameter's unit",
"(s for the timings, % of pedal travel for the throttle, m/s for the speed).", "",
"The rows from `direct_clutch_transfer_pressure` to `element.*_mesh.lash` are the 2→3 upshift's",
"(`jaxclunk.scenario.upshift.power_on_upshift` on the four-speed gearbox; its composite parameters,",
"`jaxclunk.scenario.upshift_parameters`). None of them is a parameter of the hill crest, whose bands",
"are unchanged.", "",
"## Parameters without a band", "", "| parameter | why |", "|---|---|"]
for pattern, why in NO_BAND.items():
    lines.append(f"| `{pattern}` | {why} |")
lines += ["", "A relative band of a parameter that is 0 at the preset has no width: the right driveshaft's damping (0 in the",
"spec's table) is left out of the band-default sensitivities; give it a half-width (`--band`) to include it.", "",
"## The tip-in", "",
"The tip-in (`jaxclunk.tip_in`, [its page](tipin.md)) takes the same table. Its closed throttle (`throttle_initial` = 0 %)",
"sits on the band's floor, the pedal's stop, so it has no band there. `jaxclunk.tip_in_bands` also leaves out what has no",
"effect on a tip-in:", "", "| parameter | why |", "|---|---|",
*[f"| `{pattern}` | {why} |" for pattern, why in __import__("jaxclunk").scenario.TIPIN_FIXED.items()], "",
"## At the preset's values", "", "| parameter | value | half-width h | unit |", "|---|---|---|---|"]
for r in jc.band_table(sc):
    h = "none" if r["half_width"] is None or r["half_width"] == 0 else f"{r['half_width']:.4g}"
    lines.append(f"| `{r['parameter']}` | {r['value']:.6g} | {h} | {r['unit']} |")
open(__import__("pathlib").Path(__file__).resolve().parent / "tolerances.md", "w").write("\n".join(lines) + "\n")
