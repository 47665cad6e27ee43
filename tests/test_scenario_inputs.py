"""Bad scenario input is rejected with a ValueError that names the offending parameter."""

import re

import jax.numpy as jnp
import numpy as np
import pytest

import jaxclunk
from jaxclunk.scenario.excitations import BrakeProfile, EngineMap, PiecewiseLinear, ThrottleProfile
from jaxclunk.scenario.parameters import get_parameter, parameter_names, set_parameter, set_parameters
from jaxclunk.scenario.crest import hill_crest


@pytest.fixture(scope="module")
def scenario():
    return hill_crest()


# --- knot profiles --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["brake", "throttle"])
def test_piecewise_linear_unsorted_knots(name):
    with pytest.raises(ValueError, match=rf"{name}: knot times .*sorted"):
        PiecewiseLinear([0.0, 4.0, 3.9, 5.0], [0.0, 0.0, 1500.0, 800.0], name=name)


@pytest.mark.parametrize("name", ["brake", "throttle"])
def test_piecewise_linear_negative_knots(name):
    with pytest.raises(ValueError, match=rf"{name}: knot times .*negative"):
        PiecewiseLinear([-0.1, 4.0], [0.0, 10.0], name=name)


def test_piecewise_linear_bad_values_and_shapes():
    with pytest.raises(ValueError, match="brake: knot values .*finite"):
        PiecewiseLinear([0.0, 1.0], [0.0, np.nan], name="brake")
    with pytest.raises(ValueError, match=r"brake: knot times \(3,\) and values \(2,\)"):
        PiecewiseLinear([0.0, 1.0, 2.0], [0.0, 1.0], name="brake")
    with pytest.raises(ValueError, match="brake: knot times .*non-empty"):
        PiecewiseLinear([], [], name="brake")


def test_piecewise_linear_accepts_repeated_knots():
    """A repeated time is a step, not an error; the profile holds its end values."""
    p = PiecewiseLinear([0.0, 1.0, 1.0, 2.0], [0.0, 0.0, 5.0, 5.0], name="brake")
    np.testing.assert_allclose(np.asarray(p(jnp.array([-1.0, 0.5, 1.5, 3.0]))), [0.0, 0.0, 5.0, 5.0])


def test_brake_release_before_end_of_tap(scenario):
    """The tap ends at tap_time + tap_rise = 4.1 s: releasing at 4.05 s unsorts the knots."""
    with pytest.raises(ValueError, match="brake") as info:
        set_parameters(scenario, {"brake_release_time": 4.05})
    assert "release_time" in str(info.value)
    with pytest.raises(ValueError, match="release_time"):
        BrakeProfile(release_time=3.0)


def test_brake_timings_moved_together_are_valid(scenario):
    """set_parameters validates the combination: an early tap with an early release is fine."""
    s = set_parameters(scenario, {"brake_tap_time": 0.3, "brake_release_time": 0.78})
    times, values = s.brake.knots()
    np.testing.assert_allclose(np.asarray(times), [0.0, 0.3, 0.4, 0.78, 0.8, 0.85, 0.95])
    np.testing.assert_allclose(np.asarray(values), [0, 0, 1500, 1500, 0, 0, 800])
    # one at a time, the intermediate state (release before the tap) is rejected
    with pytest.raises(ValueError, match="release_time"):
        set_parameter(scenario, "brake_release_time", 0.78)


@pytest.mark.parametrize(
    "name, value, match",
    [
        ("brake_tap_time", -0.5, "brake: tap_time"),
        ("brake_tap_level", -1.0, "brake: tap_level"),
        ("brake_hold_level", -1.0, "brake: hold_level"),
        ("brake_tap_rise", 0.0, "brake: tap_rise"),
        ("brake_release_duration", -0.01, "brake: release_duration"),
        ("brake_reapply_delay", -0.01, "brake: reapply_delay"),
        ("throttle_tip_out_time", -1.0, "throttle: tip_out_time"),
        ("throttle_tip_out_duration", 0.0, "throttle: tip_out_duration"),
        ("throttle_initial", -5.0, "throttle: initial"),
        ("throttle_final", np.nan, "throttle: final"),
    ],
)
def test_profile_parameters(scenario, name, value, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        set_parameter(scenario, name, value)


def test_throttle_profile_direct():
    with pytest.raises(ValueError, match="throttle: tip_out_duration"):
        ThrottleProfile(tip_out_duration=-0.2)
    with pytest.raises(ValueError, match="throttle: tip_out_time"):
        ThrottleProfile(tip_out_time=-4.0)


# --- lash, smoothing width, horizon ----------------------------------------------------------
@pytest.mark.parametrize("lash", [0.0, -2e-3, np.inf, np.nan])
def test_lash_must_be_positive(scenario, lash):
    for name, element in (("lash_transmission", "transmission_mesh"), ("lash_final_drive", "final_drive_mesh")):
        with pytest.raises(ValueError, match=rf"element '{element}': lash must be positive"):
            set_parameter(scenario, name, lash)
    with pytest.raises(ValueError, match="lash must be positive"):
        jaxclunk.GearMesh("m", 0, 1, base_radius=0.02, ratio=2.0, stiffness=5e8, lash=lash)
    with pytest.raises(ValueError, match="lash must be positive"):
        jaxclunk.at_second_gear(lash_transmission=lash)


@pytest.mark.parametrize("eps", [0.0, -1e-7, np.inf, np.nan])
def test_epsilon_must_be_positive(scenario, eps):
    with pytest.raises(ValueError, match="scenario: epsilon must be positive"):
        set_parameter(scenario, "epsilon", eps)
    with pytest.raises(ValueError, match="scenario: epsilon must be positive"):
        hill_crest(epsilon=eps)


@pytest.mark.parametrize("t1", [0.0, -1.0, np.inf, np.nan])
def test_horizon_must_end_after_it_starts(t1):
    with pytest.raises(ValueError, match="scenario: horizon t1 .* after t0"):
        hill_crest(t1=t1)


def test_horizon_t0_negative():
    import equinox as eqx

    s = eqx.tree_at(lambda s: s.t0, hill_crest(), -1.0)
    with pytest.raises(ValueError, match="scenario: t0"):
        s.validate()


# --- engine map -------------------------------------------------------------------------------
def test_engine_map_wrong_shape():
    with pytest.raises(ValueError, match=r"engine map: torque table must have shape .*\(3, 2\), got \(2, 3\)"):
        EngineMap([0.0, 50.0, 100.0], [1000.0, 2000.0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="engine map: throttle and speed axes"):
        EngineMap([0.0], [1000.0, 2000.0], np.zeros((1, 2)))


def test_engine_map_axes_and_values():
    with pytest.raises(ValueError, match="engine map: speed axis .*strictly increasing"):
        EngineMap([0.0, 100.0], [2000.0, 1000.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="engine map: throttle axis"):
        EngineMap([0.0, np.nan], [1000.0, 2000.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="engine map: torque .*finite"):
        EngineMap([0.0, 100.0], [1000.0, 2000.0], [[0.0, 1.0], [np.inf, 2.0]])


def test_engine_map_csv_ragged_row(tmp_path):
    path = tmp_path / "map.csv"
    path.write_text("throttle,1000,2000\n0,10,20\n100,30\n")
    with pytest.raises(ValueError, match="engine map .*map.csv.*every row needs 3 values"):
        EngineMap.from_csv(path)


# --- parameter names -------------------------------------------------------------------------
def test_unknown_parameter_lists_valid_names(scenario):
    with pytest.raises(ValueError) as info:
        set_parameter(scenario, "lash_transmision", 1e-3)
    msg = str(info.value)
    assert "'lash_transmision'" in msg
    for valid in ("lash_transmission", "lash_final_drive", "turbine_drag", "epsilon", "brake_release_time",
                  "element.input_shaft.stiffness", "inertia.turbine"):
        assert valid in msg
    with pytest.raises(ValueError, match="unknown scenario parameter 'element.no_such_shaft.stiffness'"):
        set_parameters(scenario, {"turbine_drag": 0.5, "element.no_such_shaft.stiffness": 1.0})
    with pytest.raises(ValueError, match="unknown scenario parameter 'element.input_shaft.name'"):
        get_parameter(scenario, "element.input_shaft.name")


def test_every_listed_name_round_trips(scenario):
    """Every name `parameter_names` lists can be read and set to its own value."""
    names = parameter_names(scenario)
    assert len(names) == len(set(names))
    for name in names:
        value = get_parameter(scenario, name)
        s = set_parameter(scenario, name, value)
        np.testing.assert_array_equal(np.asarray(get_parameter(s, name)), np.asarray(value))


def test_parameters_set_are_validated_elementwise(scenario):
    """Batched values are checked element-wise: one bad member is enough."""
    with pytest.raises(ValueError, match="turbine_drag: drag"):
        set_parameter(scenario, "turbine_drag", [2.0, 0.5, -0.1])
    s = set_parameter(scenario, "turbine_drag", [2.0, 0.5])
    assert get_parameter(s, "turbine_drag").shape == (2,)


# --- scenarios with knot-list profiles -------------------------------------------------------
@pytest.fixture(scope="module")
def knot_scenario():
    import equinox as eqx

    s = hill_crest()
    s = eqx.tree_at(lambda s: s.brake, s, PiecewiseLinear([0.0, 4.0, 4.1], [0.0, 0.0, 900.0], name="brake"))
    return eqx.tree_at(lambda s: s.throttle, s, PiecewiseLinear([0.0, 4.0], [10.0, 5.0], name="throttle"))


def test_profile_parameter_not_in_a_knot_profile(knot_scenario):
    """`brake_tap_time` names a field of `BrakeProfile`: on a knot-list brake it is a
    ValueError naming the parameter, not an AttributeError."""
    for name in ("brake_tap_time", "throttle_tip_out_time"):
        with pytest.raises(ValueError, match=rf"scenario parameter '{name}' does not apply"):
            set_parameter(knot_scenario, name, 1.0)
        with pytest.raises(ValueError, match=rf"scenario parameter '{name}' does not apply"):
            get_parameter(knot_scenario, name)


@pytest.mark.parametrize("part", ["brake", "throttle"])
def test_edited_knot_profile_revalidated_by_name(knot_scenario, part):
    """An `eqx.tree_at` edit that unsorts a knot list is caught by `validate()`, and the
    message says which profile."""
    import equinox as eqx

    unsorted = {"brake": [0.0, 4.1, 4.0], "throttle": [4.0, 0.0]}[part]
    s = eqx.tree_at(lambda s: getattr(s, part).times, knot_scenario, jnp.array(unsorted))
    with pytest.raises(ValueError, match=rf"^{part}: knot times"):
        s.validate()


# --- surrogate settings ----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["width", "peak_width", "clearance_width", "exponent", "velocity_scale",
                                  "jerk_scale", "first_width", "arm_depth", "arm_time", "first_decay"])
@pytest.mark.parametrize("bad", [0.0, -1e-7, float("nan"), float("inf")])
def test_surrogate_widths_and_scales_must_be_positive(name, bad):
    from jaxclunk.metrics.surrogates import Surrogates

    with pytest.raises(ValueError, match=rf"surrogates: {name} must be positive and finite"):
        Surrogates(**{name: bad})


def test_surrogate_clearance_offset_must_be_nonnegative():
    from jaxclunk.metrics.surrogates import Surrogates

    with pytest.raises(ValueError, match=r"surrogates: clearance_offset"):
        Surrogates(clearance_offset=-1.0)
    assert float(Surrogates(clearance_offset=0.0).clearance_offset) == 0.0
