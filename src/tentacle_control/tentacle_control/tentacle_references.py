"""
Reference trajectories of the tentacle's experiments (thesis §4.3.1), all six axes at once.

Specs (angles in degrees at this user-facing edge; ``values`` returns rad, x1 y1 x2 y2 x3 y3):
- ``sway:x:A:B``         the x axes (or y) at A for ``lead_s``, then B, A, B, … (``hold_s`` each,
                         ``switches`` changes), the other group at 0 — the thesis's sway, A = −25,
B = 25;
- ``incremental:x:A:B:STEP``  the x axes (or y) A, A+STEP, …, B, the other group at 0 (fig. 4.6);
- ``conical:CONE_DEG:PERIOD_S``  eq. 4.5 for x1 y1 (cone half-angle β, ω = 2π/PERIOD_S),
                         x2 = −x1, y2 = −y1, the top section at 0 (fig. 4.8); ``lead_s`` at t = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tentacle_model.topics import TENTACLE_AXES

from .references import ReferenceError, _numbers

AXES = TENTACLE_AXES
JOINT_LIMIT_DEG = 30.0


@dataclass(frozen=True)
class TentacleReference:
    spec: str
    kind: str
    group: str  # 'x' or 'y' for steps/incremental
    levels_rad: tuple[float, ...] = ()
    cone_rad: float = 0.0
    period_s: float = 0.0
    lead_s: float = 20.0
    hold_s: float = 30.0

    @property
    def duration_s(self) -> float:
        if self.kind == "conical":
            return self.lead_s + self.hold_s
        return self.lead_s + self.hold_s * (len(self.levels_rad) - 1)

    @property
    def step_times_s(self) -> tuple[float, ...]:
        if self.kind == "conical":
            return ()
        return tuple(self.lead_s + k * self.hold_s for k in range(len(self.levels_rad) - 1))

    def values(self, t: float) -> np.ndarray:
        """Return the six references (rad) at ``t`` s."""
        out = np.zeros(len(AXES))
        if self.kind == "conical":
            phase = 2.0 * math.pi * max(t - self.lead_s, 0.0) / self.period_s
            x1 = math.atan(-math.tan(self.cone_rad) * math.sin(phase))
            y1 = math.asin(math.sin(self.cone_rad) * math.cos(phase))
            out[:4] = (x1, y1, -x1, -y1)
            return out
        if t < self.lead_s:
            level = self.levels_rad[0]
        else:
            level = self.levels_rad[min(int((t - self.lead_s) // self.hold_s) + 1,
                                        len(self.levels_rad) - 1)]
        first = 0 if self.group == "x" else 1
        out[first::2] = level
        return out


def parse_tentacle_reference(spec: str, *, lead_s: float = 20.0, hold_s: float = 30.0,
                             switches: int = 4) -> TentacleReference:
    """Parse ``spec`` (degrees); ReferenceError quoting it when malformed or beyond ±30°."""
    if not (lead_s >= 0.0 and hold_s > 0.0 and switches >= 1):
        raise ReferenceError(f"reference '{spec}': lead_s >= 0, hold_s > 0 and switches >= 1 "
                             "needed")
    kind, _, rest = spec.strip().partition(":")
    parts = rest.split(":") if rest else []

    def check(angles_deg):
        beyond = [a for a in angles_deg if abs(a) > JOINT_LIMIT_DEG + 1e-9]
        if beyond:
            raise ReferenceError(f"reference '{spec}': {beyond[0]:g} deg is beyond the joints' "
                                 f"±{JOINT_LIMIT_DEG:g}")

    if kind == "steps":
        raise ReferenceError(f"reference '{spec}': the tentacle's back-and-forth is sway:{rest} "
                             "(steps: is the "
                             "bench's staircase)")
    if kind in ("sway", "incremental"):
        if not parts or parts[0] not in ("x", "y"):
            raise ReferenceError(f"reference '{spec}': the axis group after '{kind}:' must be x "
                                 "or y")
        group = parts[0]
        if kind == "sway":
            a, b = _numbers(spec, parts[1:], 2)
            levels = [a] + [b if k % 2 == 0 else a for k in range(switches)]
        else:
            a, b, step = _numbers(spec, parts[1:], 3)
            if step == 0.0 or (b - a) * step < 0.0:
                raise ReferenceError(f"reference '{spec}': STEP must be non-zero and point from A "
                                     "to B")
            count = int(math.floor(abs(b - a) / abs(step) + 1e-9)) + 1
            levels = [a + k * step for k in range(count)]
        check(levels)
        return TentacleReference(spec, kind, group, tuple(math.radians(v) for v in levels),
                                 lead_s=lead_s, hold_s=hold_s)
    if kind == "conical":
        cone, period = _numbers(spec, parts, 2)
        if period <= 0.0:
            raise ReferenceError(f"reference '{spec}': PERIOD_S must be > 0")
        check([cone])
        return TentacleReference(spec, kind, "", cone_rad=math.radians(cone), period_s=period,
                                 lead_s=lead_s, hold_s=hold_s)
    raise ReferenceError(f"reference '{spec}': unknown kind '{kind}' (sway:x:A:B, "
                         "incremental:x:A:B:STEP, "
                         f"conical:CONE_DEG:PERIOD_S)")
