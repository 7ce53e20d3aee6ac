"""
Cutting the heat early on a falling reference (beyond the thesis; its §3.8 blames slow cooling).

An SMA actuator cools only passively, and after heating the strain holds still while the
wire crosses the hysteresis gap (several K). A feedback loop that waits for the strain to
pass a falling reference starts that descent late; where cooling is slow (close to
ambient: the trough of the 1/120 Hz sine at 2.0 N) it then lags the reference all the way
down, at duty 0, and nothing it does later can catch up. Coasting cuts the heat (the
law's ``coast`` in ``bench_loop``: pid and gs reset the PID's integral, ffb's cascade
holds its loops) while the reference falls and the strain is above
``reference - lead_s * |rate|``: the loop works ``lead_s`` ahead on falling references
only (heating is fast and needs no lead; a step is not a slope).

With ``excess_k`` > 0 the lead is cooling-aware: a free wire cools at a rate in proportion
to its excess over ambient (Newton), so the lead needed shrinks as that excess grows.
The full ``lead_s`` applies at or below ``excess_k`` above ambient and
``lead_s * excess_k / excess`` above it: a trough close to ambient (2.0 N) gets the lead,
the warmer troughs of heavier loads, which cool fast enough, hardly any. No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STEP_RATE = 0.05  # 1/s: a reference that moves faster between two messages is a step, not a slope


@dataclass
class FallingReferenceCoast:
    lead_s: float = 0.0  # 0: off
    excess_k: float = 0.0  # > 0: the lead shrinks as excess_k / (T - ambient) above this excess, K
    rate: float = 0.0  # the reference's slope, 1/s (0 after a step or before two references)
    _last: float | None = None  # the previous reference

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lead_s) and self.lead_s >= 0.0):
            raise ValueError(f"falling_lead_s must be >= 0, got {self.lead_s}")
        if not (math.isfinite(self.excess_k) and self.excess_k >= 0.0):
            raise ValueError(f"falling_lead_excess_k must be >= 0, got {self.excess_k}")

    def observe_reference(self, reference: float, interval_s: float) -> None:
        """Note a reference that arrived ``interval_s`` after the previous one."""
        if self._last is not None and interval_s > 0.0:
            rate = (reference - self._last) / interval_s
            self.rate = rate if abs(rate) <= STEP_RATE else 0.0
        self._last = reference

    def lead(self, excess_c: float = math.nan) -> float:
        """Return the lead in s with the wire ``excess_c`` K above ambient (NaN: the full lead)."""
        if self.excess_k > 0.0 and excess_c > self.excess_k:
            return self.lead_s * self.excess_k / excess_c
        return self.lead_s

    def coasting(self, error: float, excess_c: float = math.nan) -> bool:
        """Heat off now? ``error`` = reference - strain; ``excess_c``: wire - ambient, K."""
        return self.lead_s > 0.0 and self.rate < 0.0 and error < self.lead(excess_c) * -self.rate
