"""
When each of the tentacle's axis controllers steps.

When each of the tentacle's axis controllers steps: on the first sample of each of its
control periods, the six axes spread over the period so that one sample wakes two or three
control laws, not all six at once (on two cores that burst is the loop's latency).
"""

from __future__ import annotations

from .tentacle_references import AXES


def axis_phase(axis: str) -> float:
    """Return the default phase of ``axis`` in its control period: i/6 for axis i."""
    return AXES.index(axis) / len(AXES)


def control_slot(stamp_ns: int, period_ns: int, phase_ns: int) -> int:
    """
    Return the control period a sample stamped ``stamp_ns`` falls in.

    The control period a sample stamped ``stamp_ns`` falls in, on a grid shifted by
    ``phase_ns``. A controller steps on the first sample in a slot other than its last
    step's: after a gap, or a jump back in time, that is the first sample.
    """
    return (stamp_ns - phase_ns) // period_ns
