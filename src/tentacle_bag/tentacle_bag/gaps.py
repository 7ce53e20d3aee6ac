"""Silences in sampled streams, found from the samples' stamps; the recorder marks them."""

from __future__ import annotations

import struct
from dataclasses import dataclass

# The recorder's gap marks on /diagnostics: a DiagnosticStatus of this name per silence.
GAP_STATUS_NAME = "recorder: gaps"


def header_stamp_ns(cdr: bytes) -> int:
    """
    Return the header stamp (ns) of a serialised message that starts with a std_msgs/Header.

    CDR: a 4-byte encapsulation header (byte 1 odd: little endian), then the Header's
    builtin_interfaces/Time (int32 sec, uint32 nanosec).
    """
    sec, nanosec = struct.unpack_from("<iI" if cdr[1] & 1 else ">iI", cdr, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass(frozen=True)
class Gap:
    """Samples missing from a stream: the last stamp before the silence and the first after, s."""

    topic: str
    last_s: float
    resumed_s: float

    @property
    def length_s(self) -> float:
        return self.resumed_s - self.last_s


class GapDetector:
    """
    Silences in sampled streams, found from their stamps.

    Finds silences in sampled streams from their stamps (not their arrival: a network outage,
    a driver stall and a dropped burst look the same, and it works under sim time too).
    """

    def __init__(self, threshold_s: float) -> None:
        if not threshold_s > 0.0:
            raise ValueError(f"gap threshold must be > 0 s, got {threshold_s}")
        self.threshold_s = threshold_s
        self._last_ns: dict[str, int] = {}
        self.gaps: list[Gap] = []

    def observe(self, topic: str, stamp_ns: int) -> Gap | None:
        """
        Observe a sample of ``topic`` stamped ``stamp_ns``; return the gap it ends, if any.

        A sample of ``topic`` stamped ``stamp_ns``; the gap it ends, if any (out-of-order ones
        are ignored).
        """
        last = self._last_ns.get(topic)
        if last is not None and stamp_ns <= last:
            return None
        self._last_ns[topic] = stamp_ns
        if last is None or (stamp_ns - last) * 1e-9 <= self.threshold_s:
            return None
        gap = Gap(topic, last * 1e-9, stamp_ns * 1e-9)
        self.gaps.append(gap)
        return gap
