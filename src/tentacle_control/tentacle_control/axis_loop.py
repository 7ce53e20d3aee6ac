"""One tentacle axis's loop without ROS: an antagonistic law (thesis eq. 4.1–4.2) stepped once per
control period on the joint samples' stamps, at the axis's phase of the period (``schedule``).

The loop starts gently, in two stages of ``start_ramp_s`` each: first K_ff rises from 0 while
the reference follows the measured angle (no error, so no heating beyond K_ff: cold springs
cannot hold the unstable 0°, and a PID pushing them there swings the axis from stop to stop
while they warm); then the reference moves from where the axis is to the one given.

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

    def __init__(self, law: AntagonisticPid, rate_hz: float, phase: float, limit_rad: float,
                 start_ramp_s: float = 0.0):
        if not (rate_hz > 0.0 and 0.0 <= phase < 1.0 and limit_rad >= 0.0 and start_ramp_s >= 0.0):
            raise ValueError("need rate_hz > 0, 0 <= phase < 1, limit_rad >= 0 and start_ramp_s >= 0")
        self.start_ramp_s = start_ramp_s
        self.start: tuple[float, float] | None = None  # (first step's stamp s, the start's pose rad)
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
        reference, k_ff = self.gentle_start(stamp_s, angle_rad)
        command = self.law.step(reference - angle_rad, dt, -rate, k_ff=k_ff)
        return command, time.perf_counter() - started

    def gentle_start(self, stamp_s: float, angle_rad: float) -> tuple[float, float]:
        """(reference, K_ff) for this step of the start (the given ones once it is over)."""
        ramp = self.start_ramp_s
        if self.start is None:
            self.start = (stamp_s, angle_rad)
        elapsed = stamp_s - self.start[0]
        if ramp == 0.0 or elapsed >= 2.0 * ramp:
            return self.reference, self.law.k_ff
        k_ff = self.law.k_ff * min(max(elapsed / ramp, 0.0), 1.0)
        if elapsed < ramp:
            self.start = (self.start[0], angle_rad)  # the pose the reference will leave from
            return angle_rad, k_ff
        share = (elapsed - ramp) / ramp
        return self.start[1] + share * (self.reference - self.start[1]), k_ff

    def stale(self) -> None:
        """No samples for too long: the PID forgets, and the next start is gentle again."""
        self.law.pid.reset()
        self.start = None
