"""Cutting the heat early on a falling reference (beyond the thesis; its §3.8 blames slow cooling).

An SMA actuator cools only passively, and after heating the strain holds still while the
wire crosses the hysteresis gap (several K). A feedback loop that waits for the strain to
pass a falling reference starts that descent late; where cooling is slow (close to
ambient: the trough of the 1/120 Hz sine at 2.0 N) it then lags the reference all the way
down, at duty 0, and nothing it does later can catch up. Coasting cuts the heat, and
resets the loop's integral, while the reference falls and the strain is above
``reference - lead_s * |rate|``: the loop works ``lead_s`` ahead on falling references
only (heating is fast and needs no lead; a step is not a slope). No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STEP_RATE = 0.05  # 1/s: a reference that moves faster between two messages is a step, not a slope


@dataclass
class FallingReferenceCoast:
    lead_s: float = 0.0  # 0: off
    rate: float = 0.0  # the reference's slope, 1/s (0 after a step or before two references)
    _last: float | None = None  # the previous reference

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lead_s) and self.lead_s >= 0.0):
            raise ValueError(f"falling_lead_s must be >= 0, got {self.lead_s}")

    def observe_reference(self, reference: float, interval_s: float) -> None:
        """A reference arrived ``interval_s`` after the previous one (the node's clock)."""
        if self._last is not None and interval_s > 0.0:
            rate = (reference - self._last) / interval_s
            self.rate = rate if abs(rate) <= STEP_RATE else 0.0
        self._last = reference

    def coasting(self, error: float) -> bool:
        """Heat off now? ``error`` = reference - strain."""
        return self.lead_s > 0.0 and self.rate < 0.0 and error < self.lead_s * -self.rate
