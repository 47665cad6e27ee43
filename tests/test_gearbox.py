"""The four-speed Ravigneaux gearbox: planetary meshes, friction elements, locked gears.

Independent expectations: the Willis equations and the gear table's closed-form ratios, and
in each gear a hand assembly of the same physics (mass and stiffness matrices written here
from the line-of-action kinematics, constraints applied by an explicit 0/1 matrix) whose
eigenfrequencies must agree with the library's to 1e-10 (what floating-point eigensolvers
give on the same matrices; the two assemblies share no code).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from jaxclunk.model import modal_analysis
from jaxclunk.model.clutches import BandBrake, Clutch
from jaxclunk.model.friction import FrictionCoefficient, smoothed_friction_torque
from jaxclunk.model.constraints import locked
from jaxclunk.model.gearbox import GEARS, PUBLISHED_RATIOS, TEETH, four_speed, gear_ratio, in_gear, locked_gear
from jaxclunk.model.planetary import PlanetaryMesh

Z = TEETH
RATIO_CLOSED_FORM = {
    "1": Z["ring"] / Z["forward_sun"],
    "2": Z["ring"] * (Z["forward_sun"] + Z["reverse_sun"]) / (Z["forward_sun"] * (Z["reverse_sun"] + Z["ring"])),
    "3": 1.0,
    "4": Z["ring"] / (Z["reverse_sun"] + Z["ring"]),
    "R": -Z["ring"] / Z["reverse_sun"],
}


@pytest.fixture(scope="module")
def gearbox():
    return four_speed()


@pytest.mark.parametrize("gear", list(GEARS))
def test_gear_ratios_follow_the_willis_equations(gearbox, gear):
    ratio = gear_ratio(in_gear(gearbox, gear))
    assert ratio == pytest.approx(RATIO_CLOSED_FORM[gear], rel=1e-12)
    # the published ratios (Ford AOD) to their two decimals
    assert round(ratio, 2) == pytest.approx(PUBLISHED_RATIOS[gear], abs=1e-9)


def test_second_gear_is_the_spec_ratio(gearbox):
    assert round(gear_ratio(in_gear(gearbox, "2")), 2) == 1.47


def test_planetary_mesh_deformation_is_the_carrier_frame_kinematics():
    # x = r_a(θ_a − θ_c) ± r_p(θ_p − θ_c): a rigid rotation of the whole set deforms nothing
    ext = PlanetaryMesh("e", 0, 1, 2, gear_radius=0.03, planet_radius=0.012, stiffness=1e8)
    ring = PlanetaryMesh("r", 0, 1, 2, gear_radius=0.06, planet_radius=0.012, stiffness=1e8, internal=True)
    theta = np.array([0.7, -0.2, 0.3])
    assert float(np.asarray(ext.b()) @ theta) == pytest.approx(0.03 * 0.4 + 0.012 * (-0.5), rel=1e-14)
    assert float(np.asarray(ring.b()) @ theta) == pytest.approx(0.06 * 0.4 - 0.012 * (-0.5), rel=1e-14)
    assert float(np.asarray(ext.b()) @ np.ones(3)) == pytest.approx(0.0, abs=1e-16)
    assert float(np.asarray(ring.b()) @ np.ones(3)) == pytest.approx(0.0, abs=1e-16)


# --- independent assembly of each gear --------------------------------------------------

def _hand_matrices():
    """M and K of the free gearbox written out here: DOF order and values copied from the
    documented preset, every element's b from the kinematics, k b bᵀ summed by hand."""
    names = ["turbine", "clutch_drum", "forward_hub", "forward_sun", "reverse_sun", "short_pinion",
             "long_pinion", "carrier", "ring", "universal_joint", "pinion", "ring_gear", "right_hub",
             "left_hub", "vehicle"]
    J = [0.235, 1.32e-2, 0.30e-2, 2.36e-3, 3.0e-3, 6.0e-5, 1.2e-4, 4.0e-3, 6.60e-3, 8.53e-4, 3.86e-3,
         5.33e-2, 0.75, 0.75, 151.2]
    ix = {n: i for i, n in enumerate(names)}
    K = np.zeros((15, 15))

    def add(k, entries):
        b = np.zeros(15)
        for node, v in entries.items():
            b[ix[node]] += v
        K[:] += k * np.outer(b, b)

    def shaft(k, a, b):
        add(k, {a: 1.0, b: -1.0})

    r = {n: 1.75e-3 * z * math.cos(math.radians(20.0)) / 2 for n, z in Z.items()}
    shaft(20600.0, "turbine", "clutch_drum")
    shaft(40700.0, "forward_hub", "forward_sun")
    km = 5e8
    # sun–short pinion, short–long pinion (external), reverse sun–long pinion, ring–long pinion (internal)
    for gear, planet, internal in (("forward_sun", "short_pinion", False), ("short_pinion", "long_pinion", False),
                                   ("reverse_sun", "long_pinion", False), ("ring", "long_pinion", True)):
        s = -1.0 if internal else 1.0
        add(km, {gear: r[gear], planet: s * r[planet], "carrier": -(r[gear] + s * r[planet])})
    shaft(36600.0, "ring", "universal_joint")
    shaft(30600.0, "universal_joint", "pinion")
    add(5e8, {"pinion": 21.63e-3, "ring_gear": -3.45 * 21.63e-3})
    shaft(11100.0, "ring_gear", "right_hub")
    shaft(9390.0, "ring_gear", "left_hub")
    shaft(22000.0, "right_hub", "vehicle")
    shaft(22000.0, "left_hub", "vehicle")
    return names, np.diag(J), K


#: What each applied element does to the coordinates: merge two members, or hold one.
LOCKS = {
    "forward_clutch": ("merge", "clutch_drum", "forward_hub"),
    "direct_clutch": ("merge", "clutch_drum", "carrier"),
    "reverse_clutch": ("merge", "clutch_drum", "reverse_sun"),
    "intermediate_band": ("hold", "reverse_sun"),
    "low_reverse_band": ("hold", "carrier"),
}


def _hand_frequencies(gear):
    names, M, K = _hand_matrices()
    group = {n: n for n in names}
    held = set()
    for element in GEARS[gear]:
        kind, *nodes = LOCKS[element]
        if kind == "hold":
            held.add(nodes[0])
        else:
            a, b = nodes
            ga, gb = group[a], group[b]
            for n in names:
                if group[n] == gb:
                    group[n] = ga
    reps = [n for n in names if group[n] == n and n not in held and not any(group[m] == n and m in held
                                                                            for m in names)]
    T = np.zeros((15, len(reps)))
    for i, n in enumerate(names):
        if group[n] in reps:
            T[i, reps.index(group[n])] = 1.0
    Kr, Mr = T.T @ K @ T, T.T @ M @ T
    w2, phi = scipy.linalg.eigh(Kr, Mr)
    # refined as Rayleigh quotients φᵀKφ/φᵀMφ (an eigensolver's ω² errs by ~ε λ_max, 1e-9 of
    # the shuffle's; the quotient errs by the square of the eigenvector's error)
    phi = phi[:, 1:]
    w2 = np.einsum("ij,ij->j", phi, Kr @ phi) / np.einsum("ij,ij->j", phi, Mr @ phi)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)


@pytest.mark.parametrize("gear", list(GEARS))
def test_locked_gear_frequencies_match_an_independent_assembly(gearbox, gear):
    library = np.asarray(modal_analysis(in_gear(gearbox, gear)).frequencies_hz)
    hand = _hand_frequencies(gear)
    assert library.shape == hand.shape
    np.testing.assert_allclose(library, hand, rtol=1e-10)


def test_second_gear_shuffle_is_the_ten_dof_presets(gearbox):
    # the planetary set replaces the preset's lumped pair: the shuffle (vehicle against the
    # turbine through the ratio) moves by less than 0.5 % (7.00 Hz in the preset)
    from jaxclunk.model import at_second_gear

    four = float(modal_analysis(in_gear(gearbox, "2")).frequencies_hz[0])
    ten = float(modal_analysis(at_second_gear()).frequencies_hz[0])
    assert four == pytest.approx(ten, rel=5e-3)


# --- bad input ----------------------------------------------------------------------------

def test_an_impossible_gear_is_refused_by_name(gearbox):
    with pytest.raises(ValueError, match="no gear 5; gears are"):
        in_gear(gearbox, 5)
    with pytest.raises(ValueError, match="keeps 1 free motion"):
        locked_gear(gearbox, ("forward_clutch",))
    with pytest.raises(ValueError, match="ties up"):
        locked_gear(gearbox, ("forward_clutch", "direct_clutch", "intermediate_band"))
    with pytest.raises(ValueError, match="not a friction element"):
        locked(gearbox, ("ring_mesh",))


def test_friction_elements_validate_their_inputs():
    with pytest.raises(ValueError, match="kinetic"):
        FrictionCoefficient(kinetic=-0.1)
    with pytest.raises(ValueError, match="static"):
        FrictionCoefficient(static=float("nan"))
    with pytest.raises(ValueError, match="piston_area"):
        Clutch("c", 0, 1, piston_area=0.0, friction_radius=0.06, n_faces=8)
    with pytest.raises(ValueError, match="n_faces"):
        BandBrake("b", 0, piston_area=1e-3, friction_radius=0.08, n_faces=0)
    with pytest.raises(ValueError, match="ring .* larger than its planet"):
        PlanetaryMesh("r", 0, 1, 2, gear_radius=0.01, planet_radius=0.02, stiffness=1e8, internal=True)
    with pytest.raises(ValueError, match="lash"):
        PlanetaryMesh("e", 0, 1, 2, gear_radius=0.03, planet_radius=0.01, stiffness=1e8, lash=0.0)


def test_references_must_match_the_free_motions():
    from jaxclunk.model import Inertia, Model

    from jaxclunk.model.gearbox import four_speed as fs

    m = fs()
    with pytest.raises(ValueError, match="leave 3 rigid-body mode"):
        Model(m.inertias, m.elements, reference=("vehicle", "reverse_sun"))


def test_capacity_and_the_smoothed_law():
    c = Clutch("c", 0, 1, piston_area=7e-3, friction_radius=0.065, n_faces=8,
               friction=FrictionCoefficient(static=0.13, kinetic=0.12, stribeck_speed=10.0, slope=0.0))
    p = 4e5
    assert float(c.capacity(p)) == pytest.approx(8 * 0.065 * 7e-3 * 4e5, rel=1e-14)
    assert float(c.torque_capacity(p)) == pytest.approx(0.13 * 8 * 0.065 * 7e-3 * 4e5, rel=1e-14)
    # far from stick, tanh(v/w) = 1 to double precision: the smoothed law is the exact C μ(v)
    v = 50.0
    mu = 0.12 + 0.01 * math.exp(-5.0)
    assert float(smoothed_friction_torque(v, c.capacity(p), c.friction, 0.01)) == pytest.approx(
        float(c.capacity(p)) * mu, rel=1e-14)
    assert float(c.friction.derivative(v)) == pytest.approx(-0.001 * math.exp(-5.0), rel=1e-12)
