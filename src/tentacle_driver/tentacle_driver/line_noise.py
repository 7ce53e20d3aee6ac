"""Simulated line faults: bit errors, garbage and truncation, with a record of what survived.

Used by the virtual device (``--ber``), the fault tests and the decoder benchmark, so
all three corrupt a stream the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def flip_bits(data: bytes, ber: float, rng: np.random.Generator) -> tuple[bytes, int]:
    """``data`` with each bit flipped with probability ``ber``; (bytes, bits flipped)."""
    if ber <= 0.0 or not data:
        return data, 0
    flips = rng.random(len(data) * 8) < ber
    count = int(flips.sum())
    if count == 0:
        return data, 0
    return (np.frombuffer(data, np.uint8) ^ np.packbits(flips)).tobytes(), count


@dataclass
class CorruptedStream:
    """The bytes a receiver sees, and which of the sender's frames arrived untouched."""

    data: bytes
    intact: list[bool] = field(default_factory=list)


def corrupt_frames(frames: list[bytes], rng: np.random.Generator, *, ber: float = 1e-3,
                   garbage_probability: float = 0.01, truncate_probability: float = 0.01,
                   max_garbage: int = 40) -> CorruptedStream:
    """Concatenate wire frames with line faults. A frame counts as intact when none of its
    bytes changed, nothing was inserted before it and the delimiter before it survived:
    a correct receiver must accept exactly those (and may accept a frame that a fault left
    byte-identical, never one that differs)."""
    out = bytearray()
    intact: list[bool] = []
    previous_delimiter_ok = True
    for wire in frames:
        clean = previous_delimiter_ok
        if rng.random() < garbage_probability:
            out += rng.integers(0, 256, int(rng.integers(1, max_garbage + 1)), dtype=np.uint8).tobytes()
            clean = False
        sent, flipped = flip_bits(wire, ber, rng)
        clean = clean and flipped == 0
        if rng.random() < truncate_probability:
            sent = sent[:int(rng.integers(0, len(sent)))]
            clean = False
        previous_delimiter_ok = len(sent) == len(wire) and sent[-1:] == b"\x00"
        intact.append(clean)
        out += sent
    out += b"\x00"
    return CorruptedStream(bytes(out), intact)
