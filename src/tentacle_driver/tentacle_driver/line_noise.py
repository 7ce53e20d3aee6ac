"""
Simulated line faults: bit errors, garbage and truncation, with a record of what survived.

Used by the virtual device (``--ber``), the fault tests and the decoder benchmark, so
all three corrupt a stream the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .protocol import encode_frame


def flip_bits(data: bytes, ber: float, rng: np.random.Generator) -> tuple[bytes, int]:
    """Flip each bit of ``data`` with probability ``ber``; return (bytes, bits flipped)."""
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
    """
    Concatenate wire frames with line faults.

    A frame counts as intact when none of its bytes changed, nothing was inserted before it and the
    delimiter before it survived: a correct receiver must accept exactly those (and may accept a
    frame that a fault left byte-identical, never one that differs).
    """
    out = bytearray()
    intact: list[bool] = []
    previous_delimiter_ok = True
    for wire in frames:
        clean = previous_delimiter_ok
        if rng.random() < garbage_probability:
            out += rng.integers(0, 256, int(rng.integers(1, max_garbage + 1)),
                                dtype=np.uint8).tobytes()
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


def random_frames(rng: np.random.Generator, count: int) -> list[bytes]:
    """Return ``count`` random wire frames (seq = index mod 2^16) of every size class."""
    frames = []
    for seq in range(count):
        kind = int(rng.integers(0, 4))
        if kind == 0:
            frames.append(encode_frame("heartbeat", seq))
        elif kind == 1:
            n = int(rng.integers(0, 13))
            frames.append(encode_frame("duty", seq,
                                       {"items": [(c,
                                                   int(rng.integers(0,
                                                                    65536))) for c in range(n)]}))
        elif kind == 2:
            frames.append(encode_frame("bench_sample", seq, {
                "t_us": int(rng.integers(0, 2**62)), "encoder": int(rng.integers(-2**31, 2**31)),
                "temperature_cc": int(rng.integers(-3000, 15000)),
                "current_ma": int(rng.integers(0, 6000)),
                "battery_mv": int(rng.integers(3000, 4200)), "duty": int(rng.integers(0, 65536)),
                "mode": 0,
                "state": 8}))
        else:
            frames.append(encode_frame("tentacle_sample", seq, {
                "t_us": int(rng.integers(0, 2**62)), "hall": rng.integers(0, 65536, 6).tolist(),
                "duty": rng.integers(0, 65536, 12).tolist(), "state": 8}))
    return frames
