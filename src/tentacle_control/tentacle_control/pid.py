"""
PID with output clamp and anti-windup, with the semantics of control_toolbox's ``Pid``.

One step of ``compute(error, dt)``:
1. dt == 0 returns the previous command unchanged; dt < 0 raises ValueError; a
   non-finite error (or error_dot) leaves the state untouched and returns the
   output clamp's value closest to 0 — a heater never sees NaN.
2. u_unsat = Kp e + I + Kd e_dot, with I the integral accumulated *before* this step
   (forward Euler) and e_dot = (e - e_prev) / dt unless given (derivative on
   measurement: pass ``error_dot = -d(measurement)/dt``).
3. u = clamp(u_unsat, u_clamp_min, u_clamp_max).
4. Unless |e| <= error_deadband, the integral is updated by the strategy:
   ``none``: I += dt Ki e; ``conditional_integration``: the same, skipped while the
   output is saturated in the direction the error pushes; ``back_calculation``:
   I += dt (Ki e + (u - u_unsat) / Tt), Tt = tracking_time_constant, where 0 means
   sqrt(Kd / Ki), or Kp / Ki without D. Then I is clamped to [i_clamp_min, i_clamp_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

AntiWindup = Literal["none", "back_calculation", "conditional_integration"]
ANTIWINDUP_STRATEGIES: tuple[str, ...] = ("none", "back_calculation", "conditional_integration")


@dataclass(frozen=True)
class PidGains:
    """A validated gain set; construct through ``PidGains.validated``."""

    p: float
    i: float
    d: float
    u_clamp_max: float = math.inf
    u_clamp_min: float = -math.inf
    i_clamp_max: float = math.inf
    i_clamp_min: float = -math.inf
    antiwindup_strategy: AntiWindup = "none"
    tracking_time_constant: float = 0.0
    error_deadband: float = 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first invalid field."""
        for name in ("p", "i", "d", "tracking_time_constant", "error_deadband"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"PID gain '{name}' must be finite, got {getattr(self, name)}")
        for name in ("u_clamp_max", "u_clamp_min", "i_clamp_max", "i_clamp_min"):
            if math.isnan(getattr(self, name)):
                raise ValueError(f"PID limit '{name}' must not be NaN")
        if self.u_clamp_min > self.u_clamp_max:
            raise ValueError(f"u_clamp_min ({self.u_clamp_min}) > u_clamp_max "
                             f"({self.u_clamp_max})")
        if self.i_clamp_min > self.i_clamp_max:
            raise ValueError(f"i_clamp_min ({self.i_clamp_min}) > i_clamp_max "
                             f"({self.i_clamp_max})")
        if self.antiwindup_strategy not in ANTIWINDUP_STRATEGIES:
            raise ValueError(f"antiwindup_strategy '{self.antiwindup_strategy}' is not one of "
                             f"{', '.join(ANTIWINDUP_STRATEGIES)}")
        if self.tracking_time_constant < 0.0:
            raise ValueError("tracking_time_constant must be >= 0")
        if self.error_deadband < 0.0:
            raise ValueError("error_deadband must be >= 0")

    @property
    def effective_tracking_time_constant(self) -> float:
        """Tt for back-calculation: the given one, else sqrt(Kd/Ki), else Kp/Ki."""
        if self.tracking_time_constant > 0.0 or self.i == 0.0:
            return self.tracking_time_constant
        if self.d != 0.0:
            return math.sqrt(abs(self.d / self.i))
        return abs(self.p / self.i)


class Pid:
    """Discrete PID controller; no ROS, no clocks: the caller passes dt in seconds."""

    def __init__(self, p: float, i: float, d: float, *, u_clamp_max: float = math.inf,
                 u_clamp_min: float = -math.inf, i_clamp_max: float = math.inf,
                 i_clamp_min: float = -math.inf, antiwindup_strategy: AntiWindup = "none",
                 tracking_time_constant: float = 0.0, error_deadband: float = 0.0):
        gains = PidGains(float(p), float(i), float(d), float(u_clamp_max), float(u_clamp_min),
                         float(i_clamp_max), float(i_clamp_min), antiwindup_strategy,
                         float(tracking_time_constant), float(error_deadband))
        gains.validate()
        self._gains = gains
        self.reset()

    @property
    def gains(self) -> PidGains:
        return self._gains

    def set_gains(self, gains: PidGains) -> None:
        """Swap in a whole gain set, or raise ValueError and keep the old one."""
        gains.validate()
        self._gains = gains

    def reset(self) -> None:
        """Zero the integral, the last error and the last command."""
        self.i_term = 0.0
        self.last_error = 0.0
        self.error_dot = 0.0
        self.command = 0.0
        self.command_unsaturated = 0.0

    @property
    def _safe_command(self) -> float:
        g = self._gains
        return min(max(0.0, g.u_clamp_min), g.u_clamp_max)

    def compute(self, error: float, dt: float, error_dot: float | None = None) -> float:
        """One control step; see the module docstring for the exact semantics."""
        if dt == 0.0:
            return self.command
        if dt < 0.0 or not math.isfinite(dt):
            raise ValueError(f"Pid.compute called with dt = {dt} s")
        if error_dot is None:
            if not math.isfinite(error):
                return self._safe_command
            error_dot = (error - self.last_error) / dt
        if not (math.isfinite(error) and math.isfinite(error_dot)):
            return self._safe_command
        g = self._gains
        self.last_error = error
        self.error_dot = error_dot
        unsaturated = g.p * error + self.i_term + g.d * error_dot
        command = min(max(unsaturated, g.u_clamp_min), g.u_clamp_max)
        if abs(error) > g.error_deadband:
            if g.antiwindup_strategy == "back_calculation":
                if g.i != 0.0:
                    tt = g.effective_tracking_time_constant
                    correction = (command - unsaturated) / tt if tt > 0.0 else 0.0
                    self.i_term += dt * (g.i * error + correction)
            elif g.antiwindup_strategy == "conditional_integration":
                pushing_past_limit = ((unsaturated > g.u_clamp_max and error > 0.0)
                                      or (unsaturated < g.u_clamp_min and error < 0.0))
                if not pushing_past_limit:
                    self.i_term += dt * g.i * error
            else:
                self.i_term += dt * g.i * error
            self.i_term = min(max(self.i_term, g.i_clamp_min), g.i_clamp_max)
        self.command_unsaturated = unsaturated
        self.command = command
        return command
