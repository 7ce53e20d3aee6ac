"""One tentacle axis's loop without ROS: an antagonistic law (thesis eq. 4.1–4.2) stepped once per
control period on the joint samples' stamps, at the axis's phase of the period (``schedule``).

The axis_controller node is a thin adapter around ``AxisLoop``; an offline run can step the
six loops on a plant's samples the same way.
"""

from __future__ import annotations

import math
import time

from .antagonistic import AntagonisticPid, PairCommand
from .schedule import control_slot


class AxisLoop:
    """``step(angle_rad, stamp_ns)`` -> (PairCommand, compute time) once per period, else None."""

    def __init__(self, law: AntagonisticPid, rate_hz: float, phase: float, limit_rad: float):
        if not (rate_hz > 0.0 and 0.0 <= phase < 1.0 and limit_rad >= 0.0):
            raise ValueError("need rate_hz > 0, 0 <= phase < 1 and limit_rad >= 0")
        self.law = law
        self.period_ns = round(1e9 / rate_hz)
        self.phase_ns = round(phase * self.period_ns)
        self.limit_rad = limit_rad
        self.reference: float | None = None
        self.last_slot: int | None = None
        self.last_stamp_s: float | None = None
        self.last_angle = math.nan

    def set_reference(self, reference_rad: float) -> float:
        """Take a reference, clamped to ±limit_rad; returns what was taken."""
        self.reference = min(max(reference_rad, -self.limit_rad), self.limit_rad)
        return self.reference

    def step(self, angle_rad: float, stamp_ns: int) -> tuple[PairCommand, float] | None:
        """The pair's command on the first sample of each control period (dt and the angle's
        rate from the stamps; a stamp that goes back counts as dt 0); None otherwise."""
        if self.reference is None or not math.isfinite(angle_rad):
            return None
        slot = control_slot(stamp_ns, self.period_ns, self.phase_ns)
        if slot == self.last_slot:
            return None  # this period's step is done
        stamp_s = stamp_ns * 1e-9
        dt = 0.0 if self.last_stamp_s is None else max(stamp_s - self.last_stamp_s, 0.0)
        rate = (angle_rad - self.last_angle) / dt if dt > 0.0 else 0.0
        self.last_slot = slot
        self.last_stamp_s, self.last_angle = stamp_s, angle_rad
        started = time.perf_counter()
        command = self.law.step(self.reference - angle_rad, dt, -rate)
        return command, time.perf_counter() - started

    def stale(self) -> None:
        """No samples for too long: the PID forgets."""
        self.law.pid.reset()
