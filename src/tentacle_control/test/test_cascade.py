"""The FF-FB cascade's rules (tentacle_control.cascade)."""

import math

import pytest

from tentacle_control.cascade import CascadeConfig, FfFbCascade
from tentacle_control.pid import Pid


def cascade(**config) -> FfFbCascade:
    strain_pid = Pid(30.0, 15.0, 0.0, u_clamp_max=15.0, u_clamp_min=-15.0,
                     antiwindup_strategy="conditional_integration")
    temperature_pi = Pid(0.05, 0.02, 0.0, u_clamp_max=1.0, u_clamp_min=0.0,
                         antiwindup_strategy="back_calculation")
    fallback = Pid(3.0, 0.5, 0.0, u_clamp_max=0.5, u_clamp_min=0.0)
    return FfFbCascade(strain_pid, temperature_pi, fallback, CascadeConfig(**config))


def test_without_feedforward_the_strain_pid_drives_the_duty():
    c = cascade()
    c.observe_temperature(30.0)
    assert c.compute(0.1, 0.025) == pytest.approx(0.3, abs=0.002)  # the fallback's p x error
    assert math.isnan(c.setpoint_c)


def test_feedback_idles_until_the_temperature_nears_the_feedforward():
    c = cascade(feedback_window_c=1.0)
    c.set_reference(1.2)
    c.observe_temperature(30.0)
    assert c.offer_feedforward(45.0, 1.2, 1.0)
    c.compute(0.2, 0.025)
    assert not c.feedback_active and c.setpoint_c == 45.0  # T_fb stays 0: no windup while heating
    c.observe_temperature(44.5)
    c.compute(0.2, 0.025)
    assert c.feedback_active and c.setpoint_c > 45.0


def test_a_jump_rearms_but_a_slow_reference_does_not():
    c = cascade(rearm_step=0.02)
    c.set_reference(1.0)
    c.observe_temperature(40.0)
    c.offer_feedforward(40.0, 1.0, 1.0)
    c.compute(0.01, 0.025)
    assert c.feedback_active
    c.set_reference(1.005, 0.1)  # a sine's increment
    assert c.feedback_active and c.reference_rate == pytest.approx(0.05)
    c.set_reference(1.2, 0.1)  # a step
    assert not c.feedback_active and c.reference_rate == 0.0


def test_conditional_update_refuses_a_wrong_way_feedforward():
    c = cascade(conditional_update=True)
    c.observe_temperature(40.0)
    assert c.offer_feedforward(42.0, 1.2, 1.1)
    # Reference above the strain but the model asks for cooling (a minor-loop artefact).
    assert not c.offer_feedforward(35.0, 1.2,
                                   1.1) and c.feedforward_c == 42.0 and c.rejected_updates == 1
    # Reference below the strain and the model asks for heating.
    assert not c.offer_feedforward(45.0, 1.0, 1.1)
    # Either direction is fine without the rule.
    free = cascade(conditional_update=False)
    free.observe_temperature(40.0)
    free.offer_feedforward(42.0, 1.2, 1.1)
    assert free.offer_feedforward(35.0, 1.2, 1.1) and free.feedforward_c == 35.0


def test_model_target_subtracts_the_bias_and_previews_the_slope():
    c = cascade(bias_time_constant_s=1.0, preview_s=2.0)
    c.set_reference(1.0)
    c.set_reference(1.001, 0.1)  # 0.01 /s
    c.observe_model_strain(1.00, 1.05, 0.025)  # the model reads 0.05 low
    assert c.bias == pytest.approx(0.05)
    assert c.model_target() == pytest.approx(1.001 + 2.0 * 0.01 - 0.05)
    for _ in range(400):  # the error goes away: the bias follows with its time constant
        c.observe_model_strain(1.0, 1.0, 0.025)
    assert abs(c.bias) < 1e-3


def test_dropping_the_feedforward_falls_back():
    c = cascade()
    c.observe_temperature(40.0)
    c.offer_feedforward(42.0, 1.2, 1.1)
    c.drop_feedforward()
    assert c.feedforward_c is None and c.compute(0.1, 0.025) > 0.0 and math.isnan(c.setpoint_c)


def test_coasting_holds_the_loops_instead_of_resetting_them():
    c = cascade(feedback_window_c=5.0)
    c.set_reference(1.2)
    c.observe_temperature(41.0)
    c.offer_feedforward(42.0, 1.2, 1.1)
    for _ in range(40):
        before = c.compute(0.05, 0.025)
    integral = c.temperature_pi.i_term
    assert c.feedback_active and integral > 0.0
    c.coast()
    assert c.duty == 0.0 and c.temperature_pi.i_term == integral and c.feedback_active
    assert c.compute(0.05, 0.025) == pytest.approx(before,
                                                   rel=0.05)  # resumes where it was, not from 0


@pytest.mark.parametrize("field, value",
                         [("feedback_window_c", 0.0), ("preview_s", -1.0), ("rearm_step", 0.0)])
def test_bad_configuration_is_refused(field, value):
    with pytest.raises(ValueError, match=field):
        cascade(**{field: value})
