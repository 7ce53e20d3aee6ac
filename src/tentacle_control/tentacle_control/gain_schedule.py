"""
PID whose loop gain follows the hysteresis model's dε/dT (thesis §3.6–3.7).

The plant's gain from duty to strain is roughly (dε/dT)·(dT/dduty); where the model says
the strain is sensitive (37–45 °C on heating) the controller should push less, where it
is insensitive (near saturation) more. The error fed to the PID is scaled by
``slope_reference / dε/dT`` (clamped to [gain_min, gain_max]), which scales Kp, Kd and the
integral's increments together; the slope is taken from the model's current state in
the direction the error asks for (heating for e > 0). No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tentacle_model.hysteresis import PreisachModel

from .pid import Pid


@dataclass(frozen=True)
class Schedule:
    slope_reference: float  # dε/dT at which the PID's own gains apply, 1/K
    gain_min: float = 0.3
    gain_max: float = 4.0
    slope_floor: float = 1e-4  # 1/K: below this the model is taken as saturated

    def validate(self) -> None:
        if not (self.slope_reference > 0 and 0 < self.gain_min <= self.gain_max
                and self.slope_floor > 0):
            raise ValueError("schedule: need slope_reference > 0 and 0 < gain_min <= gain_max")


class GainScheduledPid:
    """``Pid`` with the scheduled error; ``observe_temperature`` keeps the model's state."""

    def __init__(self, pid: Pid, model: PreisachModel, schedule: Schedule,
                 load_n: float | None = None,
                 standby_margin_c: float = 0.0, standby_gain: float = 0.1):
        schedule.validate()
        if standby_margin_c < 0.0 or standby_gain < 0.0:
            raise ValueError("standby_margin_c and standby_gain must be >= 0")
        self.pid, self.model, self.schedule, self.load_n = pid, model, schedule, load_n
        self.factor = 1.0
        self.standby_margin_c, self.standby_gain = standby_margin_c, standby_gain
        self._onset_c: float | None = None

    def observe_temperature(self, temperature_c: float) -> None:
        if math.isfinite(temperature_c):
            self.model.update(temperature_c, self.load_n)

    def gain(self, error: float) -> float:
        s = self.schedule
        slope = self.model.slope(self.load_n, upward=error >= 0.0)
        return min(max(s.slope_reference / max(abs(slope), s.slope_floor), s.gain_min), s.gain_max)

    def reset(self) -> None:
        self.pid.reset()

    ONSET_STRAIN = 0.01  # what counts as the strain starting to move off cold saturation

    def standby_duty(self, temperature_c: float) -> float:
        """
        Return the pre-heating duty while the model says the wire is fully martensite.

        Pre-heating while the model says the wire is fully martensite: a P loop holds the
        temperature ``standby_margin_c`` below where heating starts to move the strain, so that
        the next upward step does not first spend a second warming the wire from ambient.
        0 when off, when the material has left cold saturation, or without a temperature.
        """
        if self.standby_margin_c <= 0.0 or not math.isfinite(temperature_c):
            return 0.0
        cold = self.model.saturation_strains(self.load_n)[0]
        strain = self.model.strain(self.load_n)
        if strain > cold + self.ONSET_STRAIN:
            self._onset_c = None
            return 0.0
        if self._onset_c is None:  # the state is frozen while saturated: once per visit
            self._onset_c = self.model.inverse_detail(strain + self.ONSET_STRAIN,
                                                      self.load_n).temperature_c
        return min(max(self.standby_gain * (self._onset_c - self.standby_margin_c - temperature_c),
                       0.0), 1.0)

    def compute(self, error: float, dt: float, error_dot: float | None = None) -> float:
        if math.isfinite(error):
            self.factor = self.gain(error)
        scaled_dot = None if error_dot is None else self.factor * error_dot
        return self.pid.compute(self.factor * error, dt, error_dot=scaled_dot)
