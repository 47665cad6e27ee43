"""The studies run end to end at reduced size and write finite tables and the figures."""

import csv
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

STUDIES = Path(__file__).resolve().parent.parent / "studies"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"studies_{name}", STUDIES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


CREST_FIGURES = (
    "forcing", "road", "speeds", "input_shaft_twist", "driveshaft_twist", "mesh_displacement", "output_shaft_twist",
)


@pytest.fixture(scope="module")
def crest_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("crest")
    crest = _load("crest")
    assert crest.main(["--out", str(out), "--t1", "4.6", "--sample-dt", "1e-3"]) == 0
    return out


def test_crest_writes_figures_and_tables(crest_out):
    for name in CREST_FIGURES:
        png = crest_out / f"{name}.png"
        assert png.exists() and png.stat().st_size > 10_000, name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in ("metrics.md", "metrics.csv", "impacts.csv"):
        assert (crest_out / name).exists(), name


def test_crest_metrics_are_finite_and_checked(crest_out):
    rows = _rows(crest_out / "metrics.csv")
    assert {r["drag"] for r in rows} == {"2.0", "0.5"}
    numeric = [float(r["value"]) for r in rows if _is_number(r["value"])]
    assert len(numeric) > 20 and all(math.isfinite(v) for v in numeric)
    verdicts = {r["agrees"] for r in rows if r["claim"]}
    assert verdicts and verdicts <= {"yes", "NO"} | {v for v in verdicts if v.startswith("n/a")}
    first = [r for r in rows if r["drag"] == "2.0" and r["quantity"] == "first separation"]
    assert len(first) == 2 and all(4.0 < float(r["value"]) <= 4.6 for r in first)
    md = (crest_out / "metrics.md").read_text()
    assert "D = 2 N m s/rad" in md and "D = 0.5 N m s/rad" in md and "| agrees |" in md


def test_crest_impact_list(crest_out):
    rows = _rows(crest_out / "impacts.csv")
    assert rows, "the reduced run still has impacts after the brake release"
    for r in rows:
        for key in ("t_s", "velocity_m_s", "energy_J"):
            assert math.isfinite(float(r[key]))
        assert 0.0 <= float(r["t_s"]) <= 4.6 and float(r["velocity_m_s"]) >= 0
        assert r["mesh"] in ("transmission", "final_drive") and r["flank"] in ("drive", "coast")


def test_crest_rejects_bad_arguments():
    crest = _load("crest")
    with pytest.raises(SystemExit):
        crest.main(["--t1", "-1"])


def test_modal_study(tmp_path):
    modal = _load("modal")
    assert modal.main(["--out", str(tmp_path)]) == 0
    for name in ("modal.md", "modal.csv", "mode_shapes.png", "damping.png"):
        assert (tmp_path / name).exists(), name
    rows = _rows(tmp_path / "modal.csv")
    assert len(rows) == 9
    for r in rows:
        values = [float(v) for k, v in r.items() if k not in ("mode", "description")]
        assert all(math.isfinite(v) for v in values)
    assert abs(float(rows[0]["f_model_hz"]) - 7.00) < 0.01
    assert all(abs(float(r["f_diff_percent"])) < 1.0 for r in rows[1:])
    # the turbine drag damps shuffle
    assert float(rows[0]["zeta_D2_percent"]) > float(rows[0]["zeta_D0.5_percent"]) > float(rows[0]["zeta_D0_percent"])


def test_plotted_forcing_matches_the_dynamics(crest_out, tmp_path):
    # after the crest fixture the segment solve is compiled: a short run is cheap
    import jax.numpy as jnp

    from jaxclunk import plot as plotting
    from jaxclunk.scenario.crest import hill_crest
    from jaxclunk.solve.dynamics import external_torques
    from jaxclunk.solve.reference import event_driven_solve

    scenario = hill_crest(t1=0.05)
    sol = event_driven_solve(scenario, law="exact", sample_dt=1e-3)
    h = plotting.histories(scenario, sol)
    # the plotted torques add up to the dynamics' external torques on the engine and wheel
    m = scenario.model
    e, w = m.dof_index(scenario.engine_node), m.dof_index(scenario.wheel_node)
    for k in np.linspace(0, h.t.size - 1, 7).astype(int):
        tau, _, _ = external_torques(scenario, h.t[k], jnp.asarray(h.theta[k]), jnp.asarray(h.omega[k]),
                                     h.position[k], h.mean_speed[k])
        assert abs(float(tau[e]) - (h.engine_mean[k] + h.engine_harmonic[k] + h.turbine_drag[k])) < 1e-9
        assert abs(float(tau[w]) - (h.gradient[k] - h.road_load)) < 1e-9  # rounding of two sums [N m]
    assert h.x.shape == (h.t.size, len(scenario.model.elements)) and abs(h.position[0] + 50.0) < 1e-12
    paths = plotting.plot_road(scenario, sol, tmp_path)  # horizon shorter than the zoom: one column
    assert [Path(p).name for p in paths] == ["road.png"]


# --- convergence, brake release, drag vs axle damping (--quick: the manoeuvre moved to
# 0.3–0.8 s on a 1 s horizon; scenario leaves are arrays, so every study, crest included, shares
# one compiled exact segment, so only the first test in the module pays for it) -------
def _png(path):
    assert path.exists() and path.stat().st_size > 10_000, path.name
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _run_quick(name, tmp_path, figures):
    """Run study `name` with --quick into tmp_path; check its figures; (CSV rows, Markdown)."""
    assert _load(name).main(["--out", str(tmp_path), "--quick"]) == 0
    for fig in figures:
        _png(tmp_path / f"{fig}.png")
    md = (tmp_path / f"{name}.md").read_text()
    assert "| agrees |" in md and "## Claims" in md
    return _rows(tmp_path / f"{name}.csv"), md


def _finite_cells(rows, skip=()):
    """Every cell that reads as a number is finite; returns how many there were."""
    n = 0
    for r in rows:
        for k, v in r.items():
            if k in skip or not _is_number(v):
                continue
            assert math.isfinite(float(v)), (k, v)
            n += 1
    return n


@pytest.mark.slow  # 40-95 s: the script's own run; its ε -> 0 check of the smoothed law against the
# exact one is made in the default run by test_transient (first re-engagement, clunks, peaks)
def test_convergence_study(tmp_path):
    rows, md = _run_quick("convergence", tmp_path,
                          ("epsilon_error", "solver_error", "mesh_displacement_exact_vs_smoothed"))
    assert {r["group"] for r in rows} == {"reference", "epsilon"}
    assert {r["mesh"] for r in rows} == {"transmission", "final_drive"}
    assert _finite_cells(rows) > 30
    checked = [r for r in rows if r["agrees"]]
    assert checked and {r["agrees"] for r in checked} <= {"yes", "NO"}
    # ε = 1e-8 tracks the exact law: the first separation within 0.1 ms in both meshes
    first = [r for r in rows if r["group"] == "epsilon" and r["metric"] == "first separation"]
    assert len(first) == 2 and all(abs(float(r["difference"])) < 1e-4 for r in first)
    assert "ε = 1e-08 m" in md


@pytest.mark.slow  # 40 s: the script's own run. The default run keeps one study end to end (the crest,
# above), the response lag is smooth, and its clunk claim compares two single chaotic solves
def test_brake_release_study(tmp_path):
    rows, _ = _run_quick("brake_release", tmp_path,
                         ("release_duration", "tap_level", "deceleration", "mesh_displacement_fast_vs_slow"))
    assert [float(r["release_duration_s"]) for r in rows] == [0.02, 0.1]
    assert _finite_cells(rows) > 30
    assert rows[0]["agrees"] == "reference" and rows[1]["agrees"] in ("yes", "NO")
    # the cost: a slower release is a slower drop of the deceleration
    lags = [float(r["response.release_lag"]) for r in rows]
    assert 0 < lags[0] < lags[1]
    # ... and the gain: the 0.1 s release leaves the gears in mesh where 0.02 s clunks
    energy = [float(r["total.impact_energy"]) for r in rows]
    assert energy[0] > 0.1 and energy[1] < 0.5 * energy[0]


@pytest.mark.slow  # 40 s: the script's own run; its modal claims are checked in the default run by
# tests/test_linear.py (drag damps shuffle; damping ratios against the element dampings)
def test_drag_vs_axle_damping_study(tmp_path):
    rows, _ = _run_quick("drag_vs_axle_damping", tmp_path,
                         ("clunk_vs_damping", "modal_damping", "mesh_displacement_axle_damping"))
    grid = {(float(r["turbine_drag_N_m_s_rad"]), float(r["axle_damping_scale"])): r for r in rows}
    assert set(grid) == {(1.0, 1.0), (2.0, 1.0), (1.0, 2.0), (2.0, 2.0)}
    assert _finite_cells(rows) > 40
    # doubling the driveshaft/tyre damping doubles the axle-mode damping; the drag damps shuffle
    z = {k: (float(r["zeta_shuffle"]), float(r["zeta_mode2"])) for k, r in grid.items()}
    assert abs(z[(1.0, 2.0)][1] / z[(1.0, 1.0)][1] - 2.0) < 0.05
    assert z[(2.0, 1.0)][0] > z[(1.0, 1.0)][0] and abs(z[(2.0, 1.0)][1] - z[(1.0, 1.0)][1]) < 1e-3
    # the published remark, on the shortened manoeuvre: doubling the axle damping cuts the impact energy
    energy = {k: float(r["total.impact_energy"]) for k, r in grid.items()}
    assert all(energy[(d, 2.0)] < 0.8 * energy[(d, 1.0)] for d in (1.0, 2.0)), energy


def test_new_studies_reject_bad_arguments():
    for name, argv in (("convergence", ["--epsilons", "-1"]), ("brake_release", ["--durations", "0"]),
                       ("drag_vs_axle_damping", ["--drags", "nan"])):
        with pytest.raises(SystemExit):
            _load(name).main(argv)


@pytest.mark.slow  # 90-105 s: the script's own scans; the classes it measured are what
# jaxclunk.metrics.names.METRIC_CLASSES holds, and the smoothed first re-engagement against its
# central difference is checked in the default run by test_smoothing
def test_roughness_study(tmp_path):
    # issue 11: --quick scans turbine drag at D = 2 on the shortened crest (11 points at ±1 % and
    # ±10 %, ±2σ acceptance scan, horizons 0.81 / 0.86 / 1 s), no exact scan
    rows, md = _run_quick("roughness", tmp_path, ("scan_final_drive.first_reengagement_velocity",
                                                  "scan_transmission.impact_energy", "roughness_vs_t1"))
    by = {r["metric"]: r for r in rows}
    assert {r["parameter"] for r in rows} == {"turbine_drag"} and len(by) == 15
    assert {r["class"] for r in rows} <= {"smooth", "rough", "chaotic", "flat", "constant"}
    assert _finite_cells(rows, skip=("dq_0.01",)) > 200
    # the first re-engagement comes before any bounce: smooth, and the ±1 % scan slope, the
    # difference quotient at 1e-3 and the smoothed sensitivity agree (≈ −0.12 m/s per N m s/rad)
    fd = by["final_drive.first_reengagement_velocity"]
    assert fd["class"] == "smooth" and float(fd["R_1pct"]) < 0.1
    slope = float(fd["slope_1pct"])
    assert -0.2 < slope < -0.05
    assert abs(float(fd["dq_0.001"]) - slope) < 0.05 * abs(slope)
    assert abs(float(fd["smoothed"]) - slope) < 3 * float(fd["smoothed_se"]) + 0.1 * abs(slope)
    # the acceptance check (reduced: one parameter): 4 metrics x 2 meshes, each with its verdict
    acc = _rows(tmp_path / "acceptance.csv")
    assert len(acc) == 8 and {r["passes"] for r in acc} <= {"yes", "NO"}
    assert _finite_cells(acc) > 100
    for r in acc:
        tol = 2 * math.hypot(float(r["smoothed_se"]), float(r["scan_slope_se"])) + 0.1 * abs(float(r["scan_slope"]))
        assert math.isclose(float(r["tolerance"]), tol, rel_tol=1e-9)
        assert (r["passes"] == "yes") == (abs(float(r["smoothed"]) - float(r["scan_slope"])) <= tol)
    assert next(r for r in acc if r["metric"] == "final_drive.first_reengagement_velocity")["passes"] == "yes"
    # when the chaos starts: before the final drive re-engages (t1 = 0.81 s) its impact energy is
    # smooth in the drag (constant: no bounce has reached the band 0.4 µm before the flank);
    # with the rattle in the horizon (1 s) it is not
    hz = {(float(r["t1"]), r["metric"]): r for r in _rows(tmp_path / "horizon.csv")}
    assert {t for t, _ in hz} == {0.81, 0.86, 1.0}
    early = hz[(0.81, "final_drive.impact_energy")]
    assert early["class"] == "constant" or float(early["R_1pct"]) < 0.3, early
    assert float(hz[(1.0, "final_drive.impact_energy")]["R_1pct"]) > 0.6
    assert "## Acceptance" in md and "solves" in md
    # the honesty check added to the saved run: 2 seeds, 8 metrics x the one parameter
    assert _load("roughness").main(["--out", str(tmp_path), "--quick", "--replot", "--honesty", "2"]) == 0
    honest = _rows(tmp_path / "honesty.csv")
    assert len(honest) == 8 and {r["seeds"] for r in honest} == {"2"}
    for r in honest:
        assert math.isclose(float(r["ratio"]), float(r["spread"]) / float(r["mean_se"]), rel_tol=1e-9)
    assert "the standard errors are honest (" in (tmp_path / "roughness.md").read_text()


def test_roughness_rejects_bad_arguments():
    roughness = _load("roughness")
    for argv in (["--points", "2"], ["--params", "nonsense"], ["--drags", "-2"], ["--honesty", "1"],
                 ["--honesty", "3", "--params", "brake_tap_level"]):
        with pytest.raises(SystemExit):
            roughness.main(argv)


@pytest.mark.slow  # 190 s: the script's own run (a two-step shape optimisation, 5 designs x K = 4 smoothed
# replicates, 3 x 4 exact solves); the response metrics are checked in the default run by test_response
def test_tradeoff_study(tmp_path):
    rows, md = _run_quick("tradeoff", tmp_path, ("pareto", "shape"))
    by = {r["label"]: r for r in rows}
    assert {"tip-out 0.1 s", "tip-out 0.2 s", "release 0.1 s", "release 0.02 s shaped"} <= set(by)
    assert _finite_cells(rows, skip=("clunk_exact_J", "clunk_exact_se_J")) > 40
    # the cost: a slower tip-out lags the wheel torque, a slower release the vehicle's acceleration
    lags = [float(by[f"tip-out {d} s"]["tip_out_wheel_torque_lag"]) for d in (0.1, 0.2)]
    assert lags[0] < lags[1]
    fast, slow = (float(by[k]["release_acceleration_delay"]) for k in ("tip-out 0.2 s", "release 0.1 s"))
    assert 0 < fast < 0.03 and slow > fast + 0.05
    # ... and the gain: the spec's release clunks, the 0.1 s one does not
    assert float(by["tip-out 0.2 s"]["clunk_smoothed_J"]) > 0.1 > float(by["release 0.1 s"]["clunk_smoothed_J"])
    # the exact law over the same replicates confirms every chosen design within 2 s.e.
    checked = [r for r in rows if r["exact_agrees"] != "none"]
    assert len(checked) >= 2 and all(r["exact_agrees"] == "yes" for r in checked), checked
    for r in checked:
        diff = abs(float(r["clunk_smoothed_J"]) - float(r["clunk_exact_J"]))
        assert diff <= 2 * math.hypot(float(r["clunk_smoothed_se_J"]), float(r["clunk_exact_se_J"])) + 1e-9
    assert "## Shape optimisation" in md


def test_tradeoff_rejects_bad_arguments():
    for argv in (["--replicates", "1"], ["--shape-duration", "0"], ["--iterations", "-1"]):
        with pytest.raises(SystemExit):
            _load("tradeoff").main(argv)


def test_tipin_slope_estimators():
    """The tip-in study's slopes against independent expectations: a straight line gives its
    slope exactly; the WLS s.e. at equal s.e. s is s/√Σ(x − x̄)² (the textbook formula); the
    paired slope of replicates that differ only by an offset is the line's, with no spread."""
    tipin = _load("tipin")
    x = np.array([1.5, 1.75, 2.0, 2.25, 2.5])
    slope, se = tipin.wls_slope(x, 0.1 + 0.04 * x, np.full(5, 0.002))
    assert slope == pytest.approx(0.04, rel=1e-12)
    assert se == pytest.approx(0.002 / math.sqrt(np.sum((x - x.mean()) ** 2)), rel=1e-12)
    values = 0.1 + 0.04 * x[:, None] + np.array([0.0, 0.01, -0.02])[None, :]  # [cells, replicates]
    p_slope, p_se = tipin.paired_slope(x, values)
    assert p_slope == pytest.approx(0.04, rel=1e-12) and p_se == pytest.approx(0.0, abs=1e-12)
    c, c_se = tipin.paired_curvature(x, values + 0.01 * x[:, None] ** 2)
    assert c == pytest.approx(0.01, rel=1e-9) and c_se == pytest.approx(0.0, abs=1e-9)


def test_tipin_rejects_bad_arguments():
    for argv in (["--replicates", "1"], ["--cells", "1"], ["--exact", "0"], ["--replicates", "3", "--exact", "4"]):
        with pytest.raises(SystemExit):
            _load("tipin").main(argv)


@pytest.mark.slow  # ~85 s: the script's own run (2 x 3 cells x K = 4 smoothed, 4 exact solves); the
# tip-in's smoothed-vs-exact first impact and its crossing are checked in the default run by test_tipin
def test_tipin_study(tmp_path):
    rows, md = _run_quick("tipin", tmp_path, ("tipin",))
    assert _finite_cells(rows) >= 2 * 3 * 4 * 3
    v = {}
    for r in rows:
        v.setdefault((r["factor"], float(r["x"])), []).append(float(r["transmission.first_reengagement_velocity"]))
    # every replicate impacts, at 0.1-0.2 m/s (the nominal tip-in: 0.154 m/s)
    assert all(0.08 < u < 0.25 for vals in v.values() for u in vals)
    # more lash, a faster ramp: a harder first impact, in every replicate (common draws)
    lash = sorted(x for f, x in v if f == "lash")
    ramp = sorted(x for f, x in v if f == "ramp")
    assert all(a < b for a, b in zip(v[("lash", lash[0])], v[("lash", lash[-1])]))
    assert all(a < b for a, b in zip(v[("ramp", ramp[0])], v[("ramp", ramp[-1])]))
    exact = _rows(tmp_path / "tipin_exact.csv")
    assert len(exact) == 4
    for r in exact:  # the exact law at the band ends: the smoothed value within 1e-3 (test_tipin)
        assert float(r["smoothed"]) == pytest.approx(float(r["exact"]), rel=1e-3)
