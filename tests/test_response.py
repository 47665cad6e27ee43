"""Response metrics (jaxclunk.metrics.response) against closed-form signals, and the shaped
brake release (BrakeProfile.release_levels) against the linear one it generalises."""

import math

import jax
import numpy as np
import pytest

import jaxclunk as jc
from jaxclunk.metrics import response as rsp

TAU = 0.03  # s
START = 1.0  # s


def first_order(t, tau=TAU, start=START):
    """Unit step through a first-order lag: 1 − e^{−(t − t_s)/τ} after t_s, 0 before."""
    return np.where(t < start, 0.0, 1.0 - np.exp(-np.clip(t - start, 0, None) / tau))


def ramp(t, duration, start=START):
    return np.clip((t - start) / duration, 0.0, 1.0)


T = np.linspace(0.9, 1.5, 6001)  # 0.1 ms


def test_first_order_lag_reaches_90_percent_at_tau_ln10():
    y = first_order(T)
    assert rsp.time_to_fraction(T, y, START, change=1.0) == pytest.approx(TAU * math.log(10), rel=1e-5)
    # measured final value (the last 20 ms, e^{-16} of the way short of 1) and another fraction
    assert rsp.time_to_fraction(T, y, START) == pytest.approx(TAU * math.log(10), rel=1e-5)
    assert rsp.time_to_fraction(T, y, START, change=1.0, fraction=0.5) == pytest.approx(TAU * math.log(2), rel=1e-5)


def test_centroid_lag_of_a_first_order_lag_and_a_ramp():
    window = T[-1] - START
    assert rsp.centroid_lag(T, first_order(T), START, change=1.0) == pytest.approx(
        TAU * (1 - math.exp(-window / TAU)), rel=1e-5)
    assert rsp.centroid_lag(T, ramp(T, 0.2), START) == pytest.approx(0.1, rel=1e-6)


def test_a_slower_ramp_gives_a_longer_delay():
    delays = [rsp.time_to_fraction(T, ramp(T, d), START) for d in (0.02, 0.05, 0.2)]
    assert delays == pytest.approx([0.018, 0.045, 0.18], rel=1e-6)
    lags = [rsp.centroid_lag(T, ramp(T, d), START) for d in (0.02, 0.05, 0.2)]
    assert np.all(np.diff(lags) > 0)


def test_baseline_offset_and_a_falling_signal():
    # a deceleration: from 0.5 down by 3 through the lag; the baseline is the level before
    y = 0.5 - 3.0 * first_order(T)
    assert rsp.time_to_fraction(T, y, START, change=-3.0) == pytest.approx(TAU * math.log(10), rel=1e-5)
    assert rsp.time_to_fraction(T, y, START, end=START + 0.08, change=-3.0) == pytest.approx(TAU * math.log(10),
                                                                                             rel=1e-5)
    # not reached within the window: None
    assert rsp.time_to_fraction(T, y, START, end=START + 0.06, change=-3.0) is None


@pytest.mark.parametrize("kwargs, message", [
    ({"fraction": 1.5}, "fraction"),
    ({"fraction": 0.0}, "fraction"),
    ({"end": 0.95}, "end"),
    ({"baseline": -0.1}, "baseline"),
    ({"baseline": 0.5}, "within the samples"),
    ({"change": 0.0}, "change over the window is 0"),
    ({"change": float("nan")}, "change"),
    ({"final_window": 2.0}, "final_window"),
])
def test_time_to_fraction_rejects_bad_inputs(kwargs, message):
    with pytest.raises(ValueError, match=message):
        rsp.time_to_fraction(T, first_order(T), START, **kwargs)


def test_signal_shapes_are_checked():
    with pytest.raises(ValueError, match="t and y"):
        rsp.centroid_lag(T, first_order(T)[:-1], START)
    with pytest.raises(ValueError, match="strictly increasing"):
        rsp.centroid_lag(T[::-1], first_order(T), START)
    with pytest.raises(ValueError, match="start"):
        rsp.centroid_lag(T, first_order(T), "soon")


# --- the shaped release -----------------------------------------------------------------
def test_linear_release_levels_reproduce_the_default_brake():
    s = jc.hill_crest()
    shaped = jc.shaped_release(s, [0.75, 0.5, 0.25])
    t = np.linspace(3.9, 4.8, 1801)
    np.testing.assert_allclose(jax.vmap(shaped.brake)(t), jax.vmap(s.brake)(t), atol=1e-9)
    assert float(jc.get_parameter(shaped, "brake_release_level_2")) == 0.5
    moved = jc.set_parameters(shaped, {"brake_release_level_1": 0.2})
    # the first interior knot at a quarter of the release: 0.2 × 1500 N m
    assert float(moved.brake(4.48 + 0.005)) == pytest.approx(300.0)


def test_release_levels_are_validated_by_name():
    s = jc.shaped_release(jc.hill_crest(), [0.75, 0.5, 0.25])
    with pytest.raises(ValueError, match="brake_release_level_2"):
        jc.set_parameters(s, {"brake_release_level_2": 1.2})
    with pytest.raises(ValueError, match="brake_release_level_3"):
        jc.set_parameters(s, {"brake_release_level_3": -0.1})
    with pytest.raises(ValueError, match="unknown scenario parameter 'brake_release_level_4'"):
        jc.set_parameters(s, {"brake_release_level_4": 0.1})
    with pytest.raises(ValueError, match="levels"):
        jc.shaped_release(s, [])
    with pytest.raises(ValueError, match="levels"):
        jc.shaped_release(s, "fast")


def test_equivalent_inertia_is_the_rigid_body_inertia_at_the_wheel():
    s = jc.hill_crest()
    m = s.model
    # vehicle + both hubs + the ring gear and everything upstream, through the gear ratios
    ratio = {"ring_gear": 1.0, "pinion": 3.45, "universal_joint": 3.45, "transmission_driven": 3.45}
    upstream = 3.45 * 1.47
    j = sum(i.inertia for i in m.inertias if i.name in ("vehicle", "right_hub", "left_hub"))
    j += sum(i.inertia * ratio[i.name] ** 2 for i in m.inertias if i.name in ratio)
    j += sum(i.inertia * upstream**2 for i in m.inertias
             if i.name in ("turbine", "clutch_drum", "transmission_driving"))
    assert rsp.equivalent_inertia(s) == pytest.approx(float(j), rel=1e-9)
    assert rsp.axle_elements(s) == ("right_driveshaft", "left_driveshaft")


def test_response_metrics_on_the_short_crest():
    """A dense smoothed solve of the short crest: the release delay grows with the
    release duration, by about 0.9 x the extra duration (the input's own 90 % point)."""
    base = jc.shaped_release(jc.short_hill_crest(t1=0.9), [0.75, 0.5, 0.25])
    ts = np.arange(0.2, 0.9, 2e-4)
    out = {}
    for d in (0.02, 0.06):
        s = jc.set_parameters(base, {"brake_release_duration": d})
        sim = jc.simulate(s, ts)
        assert bool(sim.ok)
        out[d] = jc.response_metrics(s, ts, sim.ys)
    assert set(out[0.02]) == set(rsp.RESPONSE_METRICS)
    fast, slow = out[0.02]["release_acceleration_delay"], out[0.06]["release_acceleration_delay"]
    assert 0.0 < fast < 0.03
    assert slow - fast == pytest.approx(0.9 * 0.04, abs=0.01)
    # the tip-out is the same in both
    assert out[0.02]["tip_out_wheel_torque_lag"] == pytest.approx(out[0.06]["tip_out_wheel_torque_lag"], abs=1e-6)
    with pytest.raises(ValueError, match="cover"):
        jc.response_metrics(s, ts[ts > 0.5], sim.ys[ts > 0.5])


def test_release_levels_are_listed_and_batched():
    """The levels are in the vocabulary (read, set, validated element-wise in a batch)."""
    from jaxclunk.scenario.parameters import parameter_names

    s = jc.shaped_release(jc.hill_crest(), [0.75, 0.5, 0.25])
    names = parameter_names(s)
    assert [n for n in names if n.startswith("brake_release_level_")] == [
        "brake_release_level_1", "brake_release_level_2", "brake_release_level_3"]
    assert not any(n.startswith("brake_release_level_") for n in parameter_names(jc.hill_crest()))
    batch = jc.set_parameters(s, {"brake_release_level_1": [0.6, 0.7]})
    assert jc.get_parameter(batch, "brake_release_level_1").shape == (2,)
    with pytest.raises(ValueError, match="brake_release_level_1"):
        jc.set_parameters(s, {"brake_release_level_1": [0.6, 1.7]})
