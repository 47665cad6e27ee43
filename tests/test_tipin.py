"""The tip-in scenario (`jaxclunk.tip_in`): it starts on the coast flanks with the
quasi-static coast load, every mesh crosses its whole clearance to the drive flank, the
smoothed law's first impact is the exact law's, bad input is named in one line, and the
CLI's `--scenario` builds it on every sub-command (the crest staying the default)."""

import json

import jax
import numpy as np
import pytest

import jaxclunk as jc
from jaxclunk.cli import main
from jaxclunk.model.contact import NEG_CONTACT, POS_CONTACT
from jaxclunk.model.assembled import assemble
from jaxclunk.solve import deformations, quasi_static_state, unflatten
from jaxclunk.solve.start import rigid_speeds
from jaxclunk.solve.smoothed import smoothed_lash_force

#: Horizon of the tests' solves [s]: both meshes re-engage by 0.41 s (transmission 0.379 s,
#: final drive 0.402 s), so 0.45 s holds the first impacts and little of the rattle after.
T1 = 0.45


def _lash_x(scenario, y):
    m = scenario.model
    s = unflatten(m.n_dofs, y)
    x, _ = deformations(assemble(m), s.q, s.qd)
    return np.asarray(x)[np.array(m.lash_elements)]


def _coast_loads(scenario):
    """The mesh forces [N] of the steady coast from the rigid-body balance alone, not from
    the model's static solve: every DOF i moves at ρ_i ω (ρ the rigid-body mode), so the
    common acceleration is a = Σ τ_i ρ_i / Σ J_i ρ_i², and the power balance of the DOFs
    upstream of a mesh (the chain's DOFs up to its driving gear a) gives its force,
    F = Σ_U ρ_i (τ_i − J_i ρ_i a) / (r_a ρ_a). Torques: the map's 0 % engine torque at the
    start's turbine speed (the drag acts on deviations from the mean speed only: none at
    the start), the road load on the vehicle (level road), no brake."""
    m = scenario.model
    rho = np.asarray(m.rigid_body_mode())
    J = np.asarray(m.inertia_vector())
    e, w = m.dof_index(scenario.engine_node), m.dof_index(scenario.wheel_node)
    tau = np.zeros(m.n_dofs)
    tau[e] = float(scenario.engine(0.0, rigid_speeds(scenario)[e]))
    tau[w] = -float(scenario.road_load)
    a = np.sum(tau * rho) / np.sum(J * rho**2)
    loads = []
    for i in m.lash_elements:
        mesh = m.elements[i]
        driving = m.dof_index(mesh.nodes[0])
        upstream = np.arange(driving + 1)  # the chain's DOF order: engine side first
        loads.append(np.sum(rho[upstream] * (tau[upstream] - J[upstream] * rho[upstream] * a))
                     / (float(mesh.base_radius) * rho[driving]))
    return np.array(loads), tau[e]


def test_starts_on_the_coast_flanks_with_the_coast_load():
    s = jc.tip_in()
    loads, engine = _coast_loads(s)
    assert engine == pytest.approx(-15.37, abs=0.01)  # the map's 0 % row at 1562 rpm: engine braking
    assert np.all(loads < 0)  # the car drags the engine: both meshes coast
    asm = assemble(s.model)
    k, lash = np.asarray(asm.lash_stiffness), np.asarray(asm.lash)
    for law, force in (("exact", None), ("smoothed", smoothed_lash_force(s))):
        y0, _ = quasi_static_state(s, force)
        x = _lash_x(s, y0)
        assert np.all(x < -0.5 * np.asarray(lash)), law
        # x + δ/2 = F/k on the coast flank, F from the balance above: rtol 1e-6 covers the
        # smoothed law's offset at ε = 1 nm against a ~1 µm deflection (e^(−1000)) and
        # round-off of x (~1e-3 m, so ~1e-19 m) against F/k (~1e-5 m)
        np.testing.assert_allclose(x + 0.5 * np.asarray(lash), loads / k, rtol=1e-6, err_msg=law)


def test_the_crest_still_starts_on_the_drive_flanks():
    s = jc.short_hill_crest()
    y0, _ = quasi_static_state(s)
    lash = assemble(s.model).lash
    assert np.all(_lash_x(s, y0) > 0.5 * np.asarray(lash))


@pytest.fixture(scope="module")
def solves():
    s = jc.tip_in(t1=T1)
    return s, jc.measure(s, "smoothed"), jc.measure(s, "exact")


def test_every_mesh_crosses_its_clearance(solves):
    s, (sol, metrics), _ = solves
    lash = assemble(s.model).lash
    for j, name in enumerate(sol.mesh_names):
        trans = [tr for tr in sol.transitions if tr.mesh == name]
        # leaves the coast flank into the clearance after the ramp opens at 0.3 s ...
        assert trans[0].before == NEG_CONTACT and trans[0].is_separation, name
        assert trans[0].t > float(jc.get_parameter(s, "throttle_tip_out_time")), name
        # ... and lands on the drive flank, closing at a positive rate
        first_onset = next(tr for tr in trans if tr.is_onset)
        assert first_onset.after == POS_CONTACT and first_onset.velocity > 0, name
        m = metrics["meshes"][name]
        assert m["first_reengagement_time"] == pytest.approx(first_onset.t)
        # the flight across δ: at least the time to cross it at the impact velocity
        # (the flanks accelerate apart, so they cross it at less than that on average)
        flight = m["first_reengagement_time"] - m["first_separation"]
        assert flight > float(lash[j]) / m["first_reengagement_velocity"], name


def test_smoothed_first_impact_is_the_exact_one(solves):
    _, (_, smoothed), (_, exact) = solves
    vs = smoothed["meshes"]["transmission"]["first_reengagement_velocity"]
    ve = exact["meshes"]["transmission"]["first_reengagement_velocity"]
    assert ve == pytest.approx(0.1542, abs=5e-4)  # the nominal tip-in's clunk (docs/tipin.md)
    # 1e-3 relative covers the smoothing width (ε = 1 nm against the µm deflections) and
    # both solves' tolerances (rtol 1e-8): measured 1e-5 (docs/tipin.md)
    assert vs == pytest.approx(ve, rel=1e-3)
    te = exact["meshes"]["transmission"]["first_reengagement_time"]
    assert smoothed["meshes"]["transmission"]["first_reengagement_time"] == pytest.approx(te, abs=1e-5)


def test_bad_input_is_named_in_one_line():
    for kwargs, word in (({"ramp_duration": 0.0}, "ramp_duration"), ({"ramp_duration": -0.1}, "ramp_duration"),
                         ({"ramp_duration": float("nan")}, "ramp_duration"), ({"throttle_final": -5}, "throttle_final"),
                         ({"ramp_time": 2.0}, "ramp_time")):
        with pytest.raises(ValueError, match=word) as err:
            jc.tip_in(**kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="tip_out_duration"):
        jc.set_parameter(jc.tip_in(), "throttle_tip_out_duration", -0.1)
    with pytest.raises(ValueError, match="crest, tipin, upshift") as err:
        jc.scenario_by_name("downhill")
    assert "\n" not in str(err.value)


def test_the_jitter_leaves_the_closed_throttle_alone():
    s = jc.tip_in()
    bands = jc.tip_in_bands(s)
    assert "throttle_initial" not in bands and not any(n.startswith("brake_") for n in bands)
    assert bands["throttle_tip_out_duration"] == pytest.approx(0.05)  # 0.2 ± 0.05 s
    assert "lash_transmission" not in jc.tip_in_bands(s, exclude=("lash_transmission",))
    # the closed throttle has no band (its floor, the pedal's stop), on the crest's 10 % it keeps ± 1 %
    assert "throttle_initial" not in jc.tolerance_bands(s)
    assert jc.tolerance_bands(jc.hill_crest(), ["throttle_initial"])["throttle_initial"] == 1.0
    with pytest.raises(ValueError, match="'throttle_initial' is at its floor 0"):
        jc.tolerance_bands(s, ["throttle_initial"])
    # every jittered draw of jitter="bands" is a valid scenario (the whole band, both ends)
    for sign in (-1, 1):
        jc.set_parameters(s, {n: float(jc.get_parameter(s, n)) + sign * h
                              for n, h in jc.tolerance_bands(s).items()})


# --- the command line ---------------------------------------------------------------------
def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_default_scenario_is_the_crest():
    from jaxclunk.cli import _build_parser
    from jaxclunk.cli.common import scenario_from_args

    parser = _build_parser()
    for command in ("modes", "simulate", "sweep", "sensitivity"):
        args = parser.parse_args([command] + (["--drag", "2"] if command == "modes" else []))
        assert args.scenario == "crest", command
    args = parser.parse_args(["simulate"])
    same = jax.tree_util.tree_map(lambda a, b: bool(np.array_equal(a, b)), scenario_from_args(args),
                                  jc.hill_crest())
    assert all(jax.tree_util.tree_leaves(same))
    tip = scenario_from_args(parser.parse_args(["sweep", "--scenario", "tipin", "--drag", "0.5"]))
    assert float(tip.throttle.initial) == 0.0 and float(tip.t1) == 1.0 and float(tip.turbine_drag.drag) == 0.5


def test_cli_simulate_tipin_json(capsys, solves):
    _, (_, smoothed), (_, exact) = solves
    # the reference's solver and tolerances (Kvaerno5 at 0.01x): the fixture's compiled program
    code, out, err = run(capsys, "simulate", "--scenario", "tipin", "--json", "--t1", str(T1), "--no-surrogates",
                         "--solver", "kvaerno5", "--tolerance-scale", "0.01")
    assert code == 0, err
    data = json.loads(out)
    v = data["meshes"]["transmission"]["first_reengagement_velocity"]
    # the same scenario, solver and options as `measure(jc.tip_in(t1=T1), "smoothed")`: the
    # same number (1e-9 relative leaves room for nothing but the last bits of another call)
    assert v == pytest.approx(smoothed["meshes"]["transmission"]["first_reengagement_velocity"], rel=1e-9)
    # and the exact law's within the 1e-3 of test_smoothed_first_impact_is_the_exact_one
    assert v == pytest.approx(exact["meshes"]["transmission"]["first_reengagement_velocity"], rel=1e-3)


def test_cli_modes_tipin(capsys):
    code, out, _ = run(capsys, "modes", "--scenario", "tipin", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["scenario"] == "tipin"
    assert data["frequencies_hz"][0] == pytest.approx(7.00, abs=0.05)  # the same powertrain: shuffle at 7 Hz
    code, out, _ = run(capsys, "modes", "--scenario", "tipin")
    assert code == 0 and "(tipin scenario)" in out.splitlines()[0]


@pytest.mark.parametrize("command", ["modes", "simulate", "sweep", "sensitivity"])
def test_cli_bad_scenario_is_one_line_status_2(capsys, command):
    code, out, err = run(capsys, command, "--scenario", "downhill")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--scenario" in err and "tipin" in err
