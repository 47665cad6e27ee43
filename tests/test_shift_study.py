"""The per-gear modal table of the four-speed gearbox (`modes_by_gear`) and the shift study.

Independent expectations: the shuffle as two inertias (the turbine referred to the wheel
through the gear and final drive, against the vehicle) on the series stiffness of the
driveline; each axle mode as a wheel hub between its half-shaft and its tyre, the ring gear
and the vehicle held; the second gear against the 10-DOF preset, which is the same
driveline with the gear set reduced to one ratio.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from jaxclunk.model import at_second_gear, modal_analysis
from jaxclunk.model.gearbox import GEARS, PUBLISHED_RATIOS, four_speed, gear_modes, in_gear, modes_by_gear

FINAL_DRIVE = 3.45
SHAFTS_AT_RING = (36600.0, 30600.0)  # output and propeller shafts [N m/rad], ring side of the final drive
AXLES = {"right": (11100.0, 22000.0), "left": (9390.0, 22000.0)}  # half-shaft, tyre [N m/rad]
HUB = 0.75  # kg m²
TURBINE, VEHICLE = 0.235, 151.2


@pytest.fixture(scope="module")
def table():
    return modes_by_gear(four_speed(), turbine_drag=2.0)


def test_table_has_every_gear_with_its_ratio(table):
    assert [r["gear"] for r in table] == list(GEARS)
    for r in table:
        assert round(r["ratio"], 2) == pytest.approx(PUBLISHED_RATIOS[r["gear"]], abs=1e-9)
        assert r["modes"][0]["kind"] == "shuffle" and r["shuffle_hz"] == r["modes"][0]["hz"]
        assert len(r["axle_hz"]) == 2, r["gear"]  # the right and the left hub


def test_shuffle_is_two_inertias_on_the_series_stiffness(table):
    """ω² = k (1/J₁ + 1/J_v): J₁ everything upstream of the half-shafts moving rigidly in
    the gear, referred to the wheel (Σ J_i ρ_i², ρ the rigid-body mode per unit wheel
    speed), against the vehicle; k the half-shafts in parallel in series with the tyres in
    parallel, the output and propeller shafts referred through the final drive and the input
    shaft through the whole ratio. The hubs sit between the two springs and are left out:
    2 %, the full model lower."""
    for r in table:
        geared = in_gear(four_speed(), r["gear"])
        rho = np.asarray(geared.rigid_body_mode())
        J = np.asarray(geared.inertia_vector())
        names = geared.dof_names
        rho = rho / rho[names.index("vehicle")]
        j1 = sum(J[k] * rho[k] ** 2 for k, n in enumerate(names) if n not in ("vehicle", "right_hub", "left_hub"))
        i = abs(r["ratio"]) * FINAL_DRIVE
        compliance = 1 / sum(a for a, _ in AXLES.values()) + 1 / sum(t for _, t in AXLES.values())
        compliance += sum(1 / (k * FINAL_DRIVE**2) for k in SHAFTS_AT_RING) + 1 / (20600.0 * i**2)
        f = math.sqrt((1 / compliance) * (1 / j1 + 1 / VEHICLE)) / (2 * math.pi)
        assert r["shuffle_hz"] == pytest.approx(f, rel=0.02), r["gear"]
        assert r["shuffle_hz"] < f
        assert j1 == pytest.approx(TURBINE * i**2, rel=0.4)  # the turbine dominates J₁


def test_shuffle_rises_as_the_ratio_falls(table):
    by_ratio = sorted(table, key=lambda r: -abs(r["ratio"]))
    freqs = [r["shuffle_hz"] for r in by_ratio]
    assert freqs == sorted(freqs)
    # and it is better damped the more the turbine drag is geared up to the wheels
    zetas = [r["shuffle_zeta"] for r in by_ratio]
    assert zetas == sorted(zetas, reverse=True)


def test_axle_modes_are_a_hub_between_its_half_shaft_and_tyre(table):
    """ω² = (k_shaft + k_tyre)/J_hub with the ring gear and vehicle held: 2 % (the ring gear
    and vehicle do move a little)."""
    expected = sorted(math.sqrt((a + t) / HUB) / (2 * math.pi) for a, t in AXLES.values())
    for r in table:
        np.testing.assert_allclose(r["axle_hz"], expected, rtol=0.02)
        assert all(0.04 < z < 0.06 for z in r["axle_zeta"])
        for m in r["modes"]:
            if m["kind"] == "axle":
                assert m["axle_strain_share"] > 0.9 and m["hub_kinetic_share"] > 0.9


def test_damping_ratios_pair_with_their_frequencies(table):
    """The damped frequency of the ζ paired with each mode is ω √(1 − ζ²) to 0.5 %."""
    for r in table:
        for m in r["modes"]:
            assert m["damped_hz"] == pytest.approx(m["hz"] * math.sqrt(1 - m["zeta"] ** 2), rel=5e-3), r["gear"]


def test_second_gear_is_the_preset(table):
    """The gearbox in second is the 10-DOF preset with the set split into its members: the
    shuffle and axle modes agree to 0.5 %."""
    preset = modal_analysis(at_second_gear(), turbine_drag=2.0, drag_node="turbine")
    second = next(r for r in table if r["gear"] == "2")
    f = np.asarray(preset.frequencies_hz)
    assert second["shuffle_hz"] == pytest.approx(float(f[0]), rel=5e-3)
    np.testing.assert_allclose(second["axle_hz"], f[1:3], rtol=5e-3)
    assert second["shuffle_zeta"] == pytest.approx(float(np.asarray(preset.damping_ratios)[0]), rel=0.02)


def test_without_drag_the_shuffle_loses_most_of_its_damping():
    low = gear_modes(in_gear(four_speed(), "1"), turbine_drag=0.0)[0]
    high = gear_modes(in_gear(four_speed(), "1"), turbine_drag=2.0)[0]
    assert low["kind"] == "shuffle" and low["zeta"] < 0.5 * high["zeta"]


def test_unknown_gear_is_refused():
    with pytest.raises(ValueError, match="no gear"):
        modes_by_gear(gears=("5",))


# --- the study ------------------------------------------------------------------------

STUDIES = Path(__file__).resolve().parent.parent / "studies"
SHIFT_FIGURES = ("speeds", "clutches", "mesh_deformation", "vehicle_acceleration", "friction_law")


def _load(name):
    spec = importlib.util.spec_from_file_location(f"studies_{name}", STUDIES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def shift_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("shift")
    assert _load("shift").main(["--out", str(out), "--quick"]) == 0
    return out


@pytest.mark.slow  # ~60-90 s on the shared machine: one smoothed upshift solve (shortened) and its crossings
def test_shift_study_writes_figures_and_tables(shift_out):
    for name in SHIFT_FIGURES:
        png = shift_out / f"{name}.png"
        assert png.exists() and png.stat().st_size > 10_000, name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(shift_out / "modes_by_gear.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["gear"] for r in rows] == list(GEARS)
    assert all(math.isfinite(float(r["shuffle_hz"])) and float(r["shuffle_hz"]) > 0 for r in rows)
    metrics = json.loads((shift_out / "metrics.json").read_text())
    assert set(metrics) >= {"clutches", "vehicle", "meshes", "solver"}
    assert set(metrics["meshes"]) == {"forward_sun_mesh", "pinion_mesh", "reverse_sun_mesh", "ring_mesh",
                                      "final_drive"}
    assert math.isfinite(metrics["vehicle"]["peak_jerk"])
    assert metrics["clutches"]["direct_clutch"]["peak_slip_speed"] > 10.0


def test_shift_study_rejects_bad_arguments():
    shift = _load("shift")
    with pytest.raises(SystemExit):
        shift.main(["--t1", "-1"])


def test_shift_study_calls_the_judder_study_when_present(tmp_path, monkeypatch, capsys):
    """`studies/_shift_judder.py` is written separately: with it the study calls
    `judder_study(out_dir, quick=...)`; without it it says so and goes on."""
    import sys
    import types

    shift = _load("shift")
    calls = []
    fake = types.ModuleType("_shift_judder")
    fake.judder_study = lambda out_dir, quick=False: calls.append((out_dir, quick)) or {"threshold": 1.0}
    monkeypatch.setitem(sys.modules, "_shift_judder", fake)
    assert shift.judder(tmp_path, True) == {"threshold": 1.0} and calls == [(tmp_path, True)]
    monkeypatch.setitem(sys.modules, "_shift_judder", None)  # import fails as if the file were missing
    assert shift.judder(tmp_path, False) is None
    assert "not available" in capsys.readouterr().out
