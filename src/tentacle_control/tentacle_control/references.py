"""
Reference trajectories from spec strings (thesis §3.4.2 experiments).

Specs (values in the reference's own unit: strain for the bench, rad for the tentacle):
- ``step:A:B``           A for ``lead_s``, then B for ``hold_s``;
- ``steps:A:B:STEP``     A, A+STEP, …, B (incremental), ``lead_s`` at A, ``hold_s`` per step;
- ``levels:V1:V2:…``     V1 for ``lead_s``, then each further value for ``hold_s``
  (any order: a load profile such as ``levels:2.5:3.0:2.5``);
- ``sine:CENTER:AMPLITUDE:PERIOD_S``  CENTER for ``lead_s``, then
  CENTER + AMPLITUDE sin(2 pi (t - lead_s) / PERIOD_S) for ``hold_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# reference_generator logs this once, with the trajectory's time 0 (ns on the node's clock); a
# runner reads it from its log: the first reference a recorder hears can come seconds later
# (discovery), and scoring from it would skip the start of the run.
STARTED_MESSAGE = "reference started at ns"
# ... and this once its output has ``wait_for_subscribers`` subscribers, on the wall clock: under
# sim time a runner waits for it before the driver (and so the clock) starts, so that the
# reference's time 0 is the run's first sample and every listener has it from there.
LISTENING_MESSAGE = "reference heard by every listener"


class ReferenceError(ValueError):
    """A reference spec that cannot be parsed; the message quotes it."""


@dataclass(frozen=True)
class Reference:
    """A parsed reference; ``value(t)`` at seconds since its start."""

    spec: str
    kind: str
    levels: tuple[float, ...]  # step / steps / levels: the held values in order
    center: float = 0.0
    amplitude: float = 0.0
    period_s: float = 0.0
    lead_s: float = 20.0
    hold_s: float = 60.0

    @property
    def duration_s(self) -> float:
        if self.kind == "sine":
            return self.lead_s + self.hold_s
        return self.lead_s + self.hold_s * (len(self.levels) - 1)

    @property
    def step_times_s(self) -> tuple[float, ...]:
        """Times at which a step reference changes level (empty for a sine)."""
        if self.kind == "sine":
            return ()
        return tuple(self.lead_s + k * self.hold_s for k in range(len(self.levels) - 1))

    def value(self, t: float) -> float:
        if self.kind == "sine":
            if t < self.lead_s:
                return self.center
            return self.center + self.amplitude * math.sin(2.0 * math.pi
                                                           * (t - self.lead_s) / self.period_s)
        if t < self.lead_s:
            return self.levels[0]
        index = min(int((t - self.lead_s) // self.hold_s) + 1, len(self.levels) - 1)
        return self.levels[index]

    def values(self, t: np.ndarray) -> np.ndarray:
        return np.array([self.value(float(x)) for x in np.asarray(t, dtype=float)])


def _numbers(spec: str, parts: list[str], count: int) -> list[float]:
    if len(parts) != count:
        raise ReferenceError(f"reference '{spec}': expected {count} numbers after the kind, got "
                             f"{len(parts)}")
    try:
        values = [float(x) for x in parts]
    except ValueError:
        raise ReferenceError(f"reference '{spec}': '{':'.join(parts)}' are not all "
                             "numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise ReferenceError(f"reference '{spec}': numbers must be finite")
    return values


def parse_reference(spec: str, *, lead_s: float = 20.0, hold_s: float = 60.0) -> Reference:
    """Parse ``spec``; raises ReferenceError with the spec quoted when it is malformed."""
    if not (lead_s >= 0.0 and hold_s > 0.0):
        raise ReferenceError(f"reference '{spec}': lead_s must be >= 0 and hold_s > 0")
    kind, _, rest = spec.strip().partition(":")
    parts = rest.split(":") if rest else []
    if kind == "step":
        a, b = _numbers(spec, parts, 2)
        return Reference(spec, kind, (a, b), lead_s=lead_s, hold_s=hold_s)
    if kind == "steps":
        a, b, step = _numbers(spec, parts, 3)
        if step == 0.0 or (b - a) * step < 0.0:
            raise ReferenceError(f"reference '{spec}': STEP must be non-zero and point from A to "
                                 "B")
        count = int(math.floor(abs(b - a) / abs(step) + 1e-9)) + 1
        levels = tuple(round(a + k * step, 12) for k in range(count))
        if abs(levels[-1] - b) > 1e-9:
            levels = levels + (b,)
        return Reference(spec, kind, levels, lead_s=lead_s, hold_s=hold_s)
    if kind == "levels":
        if len(parts) < 2:
            raise ReferenceError(f"reference '{spec}': levels needs at least 2 values")
        return Reference(spec, kind, tuple(_numbers(spec, parts, len(parts))), lead_s=lead_s,
                         hold_s=hold_s)
    if kind == "sine":
        center, amplitude, period = _numbers(spec, parts, 3)
        if period <= 0.0:
            raise ReferenceError(f"reference '{spec}': PERIOD_S must be > 0")
        return Reference(spec, kind, (), center, amplitude, period, lead_s=lead_s, hold_s=hold_s)
    raise ReferenceError(f"reference '{spec}': unknown kind '{kind}' (step, steps, levels, sine)")
