"""
The feedforward-feedback cascade of thesis fig. 3.13, with the fixes its §3.5.3 asks for.

T_sp = T_ff + T_fb: the inverse hysteresis model gives T_ff when the strain reference
changes; a PID on the strain error gives T_fb; a PI on the temperature error gives the
duty (Appendix C). The thesis's problems and what this class does about them:

- windup (the undershoot of fig. 3.14a): both loops use ``Pid``'s anti-windup; the
  strain PID is idle (no integration) until the temperature is within
  ``feedback_window_c`` of T_ff after a reference jump, and holds T_fb while the heater is
  saturated the way the strain error pushes (duty 0 and still too long: cooling is the
  limit, so integrating would only wind up);
- the model contradicting the feedback after a minor loop (fig. 3.17): with
  ``conditional_update`` a T_ff that points the wrong way (reference above the strain
  but T_ff below the temperature, or the reverse) is not taken;
- the model's own error (4-5 % on minor loops): the model is asked for the reference
  minus a low-passed bias (measured - modelled strain, ``bias_time_constant_s``), the
  output-error correction of model-based control, so that T_ff comes from the branch
  the actuator is really on;
- the thermal lag (wire + thermocouple, seconds): the model is asked for the reference
  ``preview_s`` ahead along its current slope (a slowly moving reference only; a step
  is taken as it is);
- no model answer: ``feedforward`` stays None and the cascade falls back to the plain
  strain -> duty PID it is given, so the loop never waits on the service.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .pid import Pid


@dataclass(frozen=True)
class CascadeConfig:
    feedback_window_c: float = 1.0  # |T - T_ff| that wakes the strain PID after a jump, K
    rearm_step: float = 0.02  # a reference change at least this large is a jump (idles the PID)
    conditional_update: bool = False  # the §3.5.3 rule (measured worse with the bias correction)
    bias_time_constant_s: float = 2.0  # 0: no output-error correction
    preview_s: float = 2.0  # 0: no preview
    preview_max_rate: float = 0.05  # 1/s: faster reference changes are steps, not previewed

    def validate(self) -> None:
        for name in ("feedback_window_c", "rearm_step", "preview_max_rate"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("bias_time_constant_s", "preview_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


class FfFbCascade:
    """compute(strain_error, dt, error_dot) -> duty, like Pid; temperatures come in by method."""

    def __init__(self, strain_pid: Pid, temperature_pi: Pid, fallback: Pid, config: CascadeConfig):
        config.validate()
        self.strain_pid = strain_pid  # strain error -> T_fb, K
        self.temperature_pi = temperature_pi  # temperature error -> duty
        self.fallback = fallback  # strain error -> duty, while there is no feedforward
        self.config = config
        self.feedforward_c: float | None = None
        self.feedback_c = 0.0
        self.feedback_active = False
        self.temperature_c = math.nan
        self.setpoint_c = math.nan
        self.reference: float | None = None
        self.reference_rate = 0.0  # 1/s
        self.bias = 0.0  # measured - modelled strain, low-passed
        self._bias_started = False
        self.rejected_updates = 0
        self.duty = 0.0  # the last output, for the cascade's anti-windup

    # --- inputs -------------------------------------------------------------------------
    def observe_temperature(self, temperature_c: float) -> None:
        if math.isfinite(temperature_c):
            self.temperature_c = temperature_c

    def set_reference(self, reference: float, dt: float = 0.0) -> None:
        """
        Take a new strain reference.

        A jump idles the strain PID until the temperature nears the new T_ff; a slow change
        sets the slope the preview follows.
        """
        jump = self.reference is None or abs(reference - self.reference) >= self.config.rearm_step
        if jump:
            self.feedback_active = False
            self.strain_pid.reset()
            self.feedback_c = 0.0
            self.reference_rate = 0.0
        elif dt > 0.0:
            rate = (reference - self.reference) / dt
            self.reference_rate = rate if abs(rate) <= self.config.preview_max_rate else 0.0
        self.reference = reference

    def observe_model_strain(self, model_strain: float, measured_strain: float, dt: float) -> None:
        """Track the model's output error (both strains at the same sample)."""
        if self.config.bias_time_constant_s <= 0.0 or not (math.isfinite(model_strain)
                                                           and math.isfinite(measured_strain)):
            return
        error = measured_strain - model_strain
        if not self._bias_started:
            self.bias, self._bias_started = error, True
            return
        decay = math.exp(-max(dt, 0.0) / self.config.bias_time_constant_s)
        self.bias += (error - self.bias) * (1.0 - decay)

    def model_target(self) -> float | None:
        """Return the strain for the inverse model: the previewed reference less the bias."""
        if self.reference is None:
            return None
        return self.reference + self.config.preview_s * self.reference_rate - self.bias

    def offer_feedforward(self, temperature_c: float, reference: float, strain: float) -> bool:
        """Take the model's T_ff for ``reference`` unless the §3.5.3 rule rejects it."""
        if not math.isfinite(temperature_c):
            return False
        if self.config.conditional_update and self.feedforward_c is not None \
                and math.isfinite(self.temperature_c):
            wrong_way = ((reference > strain and temperature_c < self.temperature_c)
                         or (reference < strain and temperature_c > self.temperature_c))
            if wrong_way:
                self.rejected_updates += 1
                return False
        if self.feedforward_c is None:
            self.temperature_pi.reset()
        self.feedforward_c = temperature_c
        return True

    def drop_feedforward(self) -> None:
        """Drop the feedforward (the model's service is down): feedback only from here on."""
        self.feedforward_c = None
        self.feedback_active = False
        self.feedback_c = 0.0
        self.fallback.reset()

    # --- the step -----------------------------------------------------------------------
    def compute(self, strain_error: float, dt: float, error_dot: float | None = None) -> float:
        if self.feedforward_c is None or not math.isfinite(self.temperature_c):
            self.setpoint_c = math.nan
            return self.fallback.compute(strain_error, dt, error_dot=error_dot)
        if not self.feedback_active and abs(self.temperature_c
                                            - self.feedforward_c) <= self.config.feedback_window_c:
            self.feedback_active = True
        pi = self.temperature_pi.gains
        heater_saturated = (strain_error < 0.0 and self.duty <= pi.u_clamp_min) or \
            (strain_error > 0.0 and self.duty >= pi.u_clamp_max)
        if self.feedback_active and not heater_saturated:
            self.feedback_c = self.strain_pid.compute(strain_error, dt, error_dot=error_dot)
        self.setpoint_c = self.feedforward_c + self.feedback_c
        self.duty = self.temperature_pi.compute(self.setpoint_c - self.temperature_c, dt)
        return self.duty

    def coast(self) -> None:
        """
        Coast: duty 0 this step, decided outside (``tentacle_control.coasting``).

        Duty 0 this step, decided outside (``tentacle_control.coasting``): the cascade's loops
        hold their state; the fallback PID, if it is the one in use, drops its integral.
        """
        if self.feedforward_c is None:
            self.fallback.reset()
        self.duty = 0.0

    def reset(self) -> None:
        for pid in (self.strain_pid, self.temperature_pi, self.fallback):
            pid.reset()
        self.feedback_c = 0.0
        self.feedback_active = False
