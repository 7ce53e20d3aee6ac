"""
The plants' one clock: driver periods split into whole physics substeps.

A plant integrates in fixed substeps, but a driver asks for whatever its sample period is
(25 ms at 40 Hz, 10 ms at 100 Hz, or 1/33 s). ``SubstepClock`` owes the plant what a period
did not fill and pays it in the next one, so after any number of periods the plant's time
equals the driver's to within one substep and never drifts. Every plant steps through it.
"""

from __future__ import annotations

import math

# A period that lands within this fraction of a substep of a whole number counts as whole:
# 0.025 / 0.01 is 2.4999999999999996 in binary floating point, not 2.5.
_ROUNDING_SLACK = 1e-9


class SubstepClock:
    """Turns requested durations into a whole number of substeps, carrying the remainder."""

    __slots__ = ("substep_s", "_owed_s")

    def __init__(self, substep_s: float):
        if not (math.isfinite(substep_s) and substep_s > 0.0):
            raise ValueError(f"substep must be a positive number of seconds, got {substep_s!r}")
        self.substep_s = substep_s
        self._owed_s = 0.0

    @property
    def owed_s(self) -> float:
        """Time requested but not yet integrated (always below one substep)."""
        return self._owed_s

    def substeps(self, duration_s: float) -> int:
        """How many substeps to integrate now for ``duration_s`` more seconds of driver time."""
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ValueError("a plant advances by a finite, non-negative duration, got "
                             f"{duration_s!r} s")
        owed = self._owed_s + duration_s
        count = int(math.floor(owed / self.substep_s + _ROUNDING_SLACK))
        self._owed_s = max(0.0, owed - count * self.substep_s)
        return count
