"""
The antagonistic mapping of the tentacle's axis controllers (thesis eq. 4.1–4.2).

One PID per axis on the angle error; its output u drives the pair as
u_A = K_ff + u, u_B = K_ff − u, each clamped to 0 … duty_max. K_ff heats both springs a
little so that the axis is stiff where the error is small (0° is unstable without it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .pid import Pid


@dataclass(frozen=True)
class PairCommand:
    u_pid: float
    duty_a: float
    duty_b: float
    saturated: bool


class AntagonisticPid:
    """``step(error_rad, dt)`` -> PairCommand; the PID's own clamps bound u to ±duty_max."""

    def __init__(self, pid: Pid, k_ff: float, duty_max: float):
        if not 0.0 <= duty_max <= 1.0:
            raise ValueError(f"duty_max must lie in 0..1, got {duty_max}")
        if not 0.0 <= k_ff <= duty_max:
            raise ValueError(f"k_ff must lie in 0..duty_max ({duty_max}), got {k_ff}")
        self.pid = pid
        self.k_ff = k_ff
        self.duty_max = duty_max

    def map(self, u: float, k_ff: float | None = None) -> PairCommand:
        k = self.k_ff if k_ff is None else k_ff
        raw_a, raw_b = k + u, k - u
        duty_a = min(max(raw_a, 0.0), self.duty_max)
        duty_b = min(max(raw_b, 0.0), self.duty_max)
        return PairCommand(u, duty_a, duty_b, duty_a != raw_a or duty_b != raw_b)

    def step(self, error_rad: float, dt: float, error_rate: float | None = None) -> PairCommand:
        """Take one control step as Pid.compute does: dt = 0 repeats, a non-finite error is 0."""
        u = self.pid.compute(error_rad, dt, error_rate)
        return self.map(u if math.isfinite(u) else 0.0)


@dataclass(frozen=True)
class PairThermals:
    """What the guard knows of one channel at full on-time: its heat into wire and MOSFET."""

    wire_power_w: float
    mosfet_power_w: float


class GuardedAntagonisticPid(AntagonisticPid):
    """
    The antagonistic PID with a thermal guard on each spring's wire and MOSFET.

    The antagonistic PID with a thermal guard on each spring's wire and MOSFET (the thesis's
    §4.4 proposal for the tentacle): first-order estimates from the commanded duties keep
    both below their limits, so the gains and K_ff can be higher than the thesis dared.
    """

    def __init__(self, pid: Pid, k_ff: float, duty_max: float, full_power: PairThermals,
                 wires: tuple, mosfets: tuple):
        super().__init__(pid, k_ff, duty_max)
        self.full_power = full_power
        self.wires = wires      # (LumpedHeater A, LumpedHeater B)
        self.mosfets = mosfets  # (LumpedHeater A, LumpedHeater B)
        self._last = (0.0, 0.0)

    def step(self, error_rad: float, dt: float, error_rate: float | None = None) -> PairCommand:
        # The estimates advance with the duties that were applied over the last dt.
        for duty, wire, mosfet in zip(self._last, self.wires, self.mosfets):
            wire.predict(duty * self.full_power.wire_power_w, dt)
            mosfet.predict(duty * self.full_power.mosfet_power_w, dt)
        command = super().step(error_rad, dt, error_rate)
        duties = []
        for duty, wire, mosfet in zip((command.duty_a, command.duty_b), self.wires, self.mosfets):
            duty = wire.apply(duty, self.full_power.wire_power_w)
            duties.append(mosfet.apply(duty, self.full_power.mosfet_power_w))
        self._last = (duties[0], duties[1])
        capped = duties[0] < command.duty_a or duties[1] < command.duty_b
        return PairCommand(command.u_pid, duties[0], duties[1], command.saturated or capped)

    @property
    def cap_events(self) -> int:
        return sum(h.events for h in (*self.wires, *self.mosfets))
