"""Pid against hand-computed sequences (control_toolbox semantics) and its guards."""

import math

import pytest

from tentacle_control.pid import Pid, PidGains


def run(pid, errors, dt=0.1):
    return [pid.compute(e, dt) for e in errors]


def test_p_only_is_proportional():
    pid = Pid(2.0, 0.0, 0.0)
    assert run(pid, [1.0, -0.5, 0.25]) == pytest.approx([2.0, -1.0, 0.5])


def test_integral_uses_the_value_accumulated_before_the_step():
    # Forward Euler: u_k = Ki * sum_{j<k} e_j dt.
    pid = Pid(0.0, 1.0, 0.0)
    assert run(pid, [1.0, 1.0, 1.0]) == pytest.approx([0.0, 0.1, 0.2])
    assert pid.i_term == pytest.approx(0.3)


def test_derivative_from_error_difference_and_from_error_dot():
    pid = Pid(0.0, 0.0, 0.5)
    # e: 0 -> 1 -> 1 ; de/dt = 10, 0
    assert run(pid, [0.0, 1.0, 1.0]) == pytest.approx([0.0, 5.0, 0.0])
    pid = Pid(1.0, 0.0, 0.5)
    assert pid.compute(1.0, 0.1, error_dot=-2.0) == pytest.approx(1.0 - 1.0)


def test_none_strategy_winds_up_while_saturated():
    pid = Pid(1.0, 1.0, 0.0, u_clamp_max=0.5, u_clamp_min=0.0, antiwindup_strategy="none")
    out = run(pid, [1.0, 1.0, 1.0], dt=1.0)
    assert out == pytest.approx([0.5, 0.5, 0.5])
    assert pid.i_term == pytest.approx(3.0)


def test_conditional_integration_stops_while_pushing_past_the_limit():
    pid = Pid(1.0, 1.0, 0.0, u_clamp_max=0.5, u_clamp_min=0.0,
              antiwindup_strategy="conditional_integration")
    # step 1: u_unsat = 1 > 0.5 and e > 0: no integration.
    assert pid.compute(1.0, 1.0) == pytest.approx(0.5)
    assert pid.i_term == 0.0
    # step 2: e = 0.2 -> u_unsat = 0.2, not saturated: integrate.
    assert pid.compute(0.2, 1.0) == pytest.approx(0.2)
    assert pid.i_term == pytest.approx(0.2)
    # step 3: e = -0.5 -> u_unsat = -0.3 < 0 and e < 0: no integration.
    assert pid.compute(-0.5, 1.0) == pytest.approx(0.0)
    assert pid.i_term == pytest.approx(0.2)
    # step 4: e = -0.1 with u_unsat = 0.1 inside the limits: integrate.
    assert pid.compute(-0.1, 1.0) == pytest.approx(0.1)
    assert pid.i_term == pytest.approx(0.1)


def test_back_calculation_sequence_with_given_tracking_time():
    pid = Pid(1.0, 1.0, 0.0, u_clamp_max=0.5, u_clamp_min=0.0,
              antiwindup_strategy="back_calculation",
              tracking_time_constant=2.0)
    # step 1: u_unsat = 1, u = 0.5; I += 1 * (1*1 + (0.5 - 1)/2) = 0.75
    assert pid.compute(1.0, 1.0) == pytest.approx(0.5)
    assert pid.i_term == pytest.approx(0.75)
    # step 2: u_unsat = 1 + 0.75 = 1.75, u = 0.5; I += 1 + (0.5 - 1.75)/2 = 0.375 -> 1.125
    assert pid.compute(1.0, 1.0) == pytest.approx(0.5)
    assert pid.i_term == pytest.approx(1.125)


def test_back_calculation_default_tracking_time():
    assert PidGains(2.0, 0.5, 0.0).effective_tracking_time_constant == pytest.approx(4.0)  # Kp/Ki
    assert PidGains(2.0, 0.5,
                    0.125).effective_tracking_time_constant == pytest.approx(0.5)  # sqrt(Kd/Ki)


def test_integral_clamp_applies_after_the_update():
    pid = Pid(0.0, 1.0, 0.0, i_clamp_max=0.15, i_clamp_min=-0.15)
    assert run(pid, [1.0, 1.0, 1.0]) == pytest.approx([0.0, 0.1, 0.15])
    assert pid.i_term == pytest.approx(0.15)


def test_error_deadband_freezes_integration():
    pid = Pid(0.0, 1.0, 0.0, error_deadband=0.05)
    run(pid, [0.04, -0.05, 0.06], dt=1.0)
    assert pid.i_term == pytest.approx(0.06)


def test_dt_zero_returns_previous_command_and_negative_dt_raises():
    pid = Pid(1.0, 0.0, 0.0)
    assert pid.compute(0.3, 0.1) == pytest.approx(0.3)
    assert pid.compute(5.0, 0.0) == pytest.approx(0.3)
    with pytest.raises(ValueError):
        pid.compute(1.0, -0.01)


def test_non_finite_error_never_reaches_the_output():
    pid = Pid(1.0, 1.0, 0.0, u_clamp_max=1.0, u_clamp_min=0.0)
    pid.compute(0.5, 0.1)
    i_before = pid.i_term
    for bad in (math.nan, math.inf, -math.inf):
        assert pid.compute(bad, 0.1) == 0.0
        assert pid.compute(0.1, 0.1, error_dot=bad) == 0.0
    assert pid.i_term == i_before


def test_invalid_gains_are_rejected_and_the_old_ones_kept():
    with pytest.raises(ValueError, match="u_clamp_min"):
        Pid(1.0, 0.0, 0.0, u_clamp_max=0.0, u_clamp_min=1.0)
    with pytest.raises(ValueError, match="antiwindup_strategy"):
        Pid(1.0, 0.0, 0.0, antiwindup_strategy="clamping")
    pid = Pid(1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        pid.set_gains(PidGains(math.nan, 0.0, 0.0))
    assert pid.gains.p == 1.0


def test_reset_clears_state():
    pid = Pid(1.0, 1.0, 1.0)
    run(pid, [1.0, 2.0])
    pid.reset()
    assert (pid.i_term, pid.last_error, pid.command) == (0.0, 0.0, 0.0)
