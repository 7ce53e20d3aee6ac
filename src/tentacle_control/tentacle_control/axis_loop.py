"""
One tentacle axis's loop without ROS.

One tentacle axis's loop without ROS: an antagonistic law (thesis eq. 4.1–4.2) stepped once per
control period on the joint samples' stamps, at the axis's phase of the period (``schedule``).

With ``start_warm_s`` > 0 the loop starts gently. Near 0° a tentacle falls faster than a wire
can heat, so a PID engaged on springs still warming flings its axis from stop to stop. First the
springs warm at K_ff for ``start_warm_s`` with the PID held: its reference is wherever the axis
is. Then the reference is leashed: at most START_PULL_DUTY / P ahead of the measured angle, under
P alone, so an axis resting on a stop is drawn off it without an integrator wound up against the
stop. The start ends once the axis is that close to the given reference.

The axis_controller node is a thin adapter around ``AxisLoop``; an offline run can step the
six loops on a plant's samples the same way.
"""

from __future__ import annotations

import math
import time

from .antagonistic import AntagonisticPid, PairCommand
from .schedule import control_slot


# The leash's pull: the P action on the leashed error, a duty above K_ff that moves a warm axis
# off a stop within seconds without the kick of the full error.
START_PULL_DUTY = 0.15


class AxisLoop:
    """``step(angle_rad, stamp_ns)`` -> (PairCommand, compute time) once per period, else None."""

    def __init__(self, law: AntagonisticPid, rate_hz: float, phase: float, limit_rad: float,
                 start_warm_s: float = 0.0):
        if not (rate_hz > 0.0 and 0.0 <= phase < 1.0 and limit_rad >= 0.0 and start_warm_s >= 0.0):
            raise ValueError("need rate_hz > 0, 0 <= phase < 1, limit_rad >= 0 and start_warm_s "
                             ">= 0")
        self.start_warm_s = start_warm_s
        self.start_s: float | None = None  # the first step's stamp
        self.started = start_warm_s == 0.0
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
        """
        Return the pair's command on the first sample of each control period, else None.

        The pair's command on the first sample of each control period (dt and the angle's
        rate from the stamps; a stamp that goes back counts as dt 0); None otherwise.
        """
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
        if self.started or not self.starting(stamp_s, angle_rad):
            command = self.law.step(self.reference - angle_rad, dt, -rate)
        else:
            self.law.pid.reset()  # no integral against a stop, no derivative kick from a fall
            command = self.law.step(self.start_error(stamp_s, angle_rad), dt, 0.0)
        return command, time.perf_counter() - started

    def starting(self, stamp_s: float, angle_rad: float) -> bool:
        """Whether this step is still part of the gentle start (ends it once the axis is near)."""
        if self.start_s is None:
            self.start_s = stamp_s
        if stamp_s - self.start_s >= self.start_warm_s and abs(self.reference
                                                               - angle_rad) <= self.leash_rad:
            self.started = True
        return not self.started

    @property
    def leash_rad(self) -> float:
        p = self.law.pid.gains.p
        return START_PULL_DUTY / p if p > 0.0 else math.inf

    def start_error(self, stamp_s: float, angle_rad: float) -> float:
        """Return the start's error: none while the springs warm, then the leashed gap."""
        if stamp_s - self.start_s < self.start_warm_s:
            return 0.0
        leash = self.leash_rad
        return min(max(self.reference - angle_rad, -leash), leash)

    def stale(self) -> None:
        """
        Forget the PID after too long without samples.

        No samples for too long: the PID forgets (a gentle start is the first start's only: a
        gap of a second leaves the springs warm, and a held PID would let the axis fall).
        """
        self.law.pid.reset()
