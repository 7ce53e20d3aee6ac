import numpy as np
import pytest

from tentacle_control.metrics import (cooling_limited_split, count_excursions, direction_split,
                                      held_reference,
                                      tracking_metrics)
from tentacle_control.references import ReferenceError, parse_reference


def test_step_and_steps_levels_and_timing():
    ref = parse_reference("step:1.0:1.5", lead_s=10, hold_s=20)
    assert (ref.value(0), ref.value(9.99), ref.value(10), ref.value(29)) == (1.0, 1.0, 1.5, 1.5)
    assert ref.duration_s == 30 and ref.step_times_s == (10,)
    steps = parse_reference("steps:0.9:1.5:0.1", lead_s=5, hold_s=10)
    assert steps.levels == pytest.approx((0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5))
    assert steps.duration_s == 65
    assert steps.value(64.9) == pytest.approx(1.5)


def test_sine():
    ref = parse_reference("sine:1.25:0.25:120", lead_s=10, hold_s=240)
    assert ref.value(5) == 1.25
    assert ref.value(10 + 30) == pytest.approx(1.5)
    assert ref.step_times_s == ()


@pytest.mark.parametrize("spec",
                         ["ramp:1:2", "step:1", "steps:1:2:-0.1", "sine:1:0.2:0", "step:a:b",
                          "steps:1:2:0"])
def test_bad_specs_are_refused_with_the_spec_quoted(spec):
    with pytest.raises(ReferenceError, match="reference"):
        parse_reference(spec)


def test_held_reference_is_zero_order_hold():
    assert held_reference(np.array([0.5, 1.0, 1.5, 2.5]), np.array([1.0, 2.0]),
                          np.array([10.0, 20.0])).tolist() \
        == pytest.approx([np.nan, 10.0, 10.0, 20.0], nan_ok=True)


def test_metrics_of_a_known_step_response():
    t = np.arange(0, 20, 0.5)
    ref_t = np.array([0.0, 5.0])
    ref = np.array([1.0, 1.5])
    y = np.where(t < 5, 1.0, 1.5)
    y[(t >= 5) & (t < 8)] = 1.3      # 3 s outside the band
    y[t == 8] = 1.6                   # overshoot of 0.1 on a 0.5 step = 20 %
    m = tracking_metrics(t, y, ref_t, ref, temperature_t=t,
                         temperature_c=np.where(t > 15, 85.0, 40.0))
    assert m.settling_time_s == [pytest.approx(3.5)]   # first sample inside and staying: t = 8.5
    assert m.overshoot_pct == [pytest.approx(20.0)]
    assert m.max_abs_error == pytest.approx(0.2)
    assert m.peak_temperature_c == 85.0 and m.overheat_events == 1


def test_never_settled_is_none_and_excursions_are_counted():
    t = np.arange(0, 10, 1.0)
    m = tracking_metrics(t, np.zeros_like(t), np.array([0.0, 2.0]), np.array([0.0, 1.0]))
    assert m.settling_time_s == [None]
    assert count_excursions(np.array([0, 90, 90, 0, 95, 0]), 80) == 2


def test_cooling_limited_split_counts_only_duty_zero_samples_above_the_reference():
    t = np.arange(8.0)
    reference = np.zeros(8)
    measured = np.array([0.0, 3.0, 4.0, -2.0, 1.0, 1.0, 0.0, 2.0])
    duty_t = np.array([0.0, 1.0, 3.0, 5.0])
    duty = np.array([0.5, 0.0, 0.0, 0.3])  # 0 on samples 1..4; heating again from 5
    split = cooling_limited_split(t, measured, t, reference, duty_t, duty, t_from=1.0)
    # From t = 1: errors 3, 4, -2, 1, 1, 0, 2 -> cooling-limited 3, 4, 1 (sample 3 is below the
    # reference)
    assert split["share"] == pytest.approx(3 / 7)
    assert split["cooling_limited"] == pytest.approx(np.sqrt((9 + 16 + 1) / 7))
    assert split["rest"] == pytest.approx(np.sqrt((4 + 1 + 0 + 4) / 7))
    assert split["rmse"] ** 2 == pytest.approx(split["cooling_limited"] ** 2 + split["rest"] ** 2)
    assert cooling_limited_split(t, measured, t, reference, duty_t, duty, t_from=100.0) is None


def test_direction_split_weighs_the_falling_and_the_rising_samples_on_their_own():
    t = np.linspace(0.0, 20.0, 2001)
    reference = np.sin(2 * np.pi * t / 10.0)
    falling = np.gradient(reference, t) < 0.0
    # 3x the error while the reference falls, as a cooling-limited loop would
    measured = reference + np.where(falling, 0.03, 0.01)
    split = direction_split(t, measured, t, reference, t_from=2.0)
    assert split["falling"] == pytest.approx(0.03, rel=1e-6)
    assert split["rising"] == pytest.approx(0.01, rel=1e-6)
    assert split["ratio"] == pytest.approx(3.0, rel=1e-6)
    steps = np.where(t < 10.0, 1.0, 1.5)
    assert direction_split(t, steps, t, np.where(t < 10.0, 1.0, 1.5), t_from=11.0) is None
