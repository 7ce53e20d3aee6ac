"""
10^5 fuzzed frames through both decoders: the host's Python one and the firmware's C++ one.

    ./tentacle exec python benchmarks/fuzz_decoders.py [--frames 100000] [--ber 1e-3]

Random frames of every size class, sent through a line with bit errors, garbage bursts
and truncations (tentacle_driver.line_noise); then random bytes. Prints how many frames
arrived intact, how many each decoder accepted, how many accepted frames were corrupt
(bar: 0), how many intact ones were lost (bar: 0), and whether the decoders agree.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tentacle_driver import protocol as p
from tentacle_driver.firmware_core import FirmwareCore, FirmwareDecoder
from tentacle_driver.line_noise import corrupt_frames, random_frames


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--ber", type=float, default=1e-3)
    args = parser.parse_args()
    rng = np.random.default_rng(2026)
    frames = random_frames(rng, args.frames)
    stream = corrupt_frames(frames, rng, ber=args.ber)
    # seq repeats every 65536 frames: identify originals by position, walking forward.
    originals = [next(iter(p.FrameDecoder().feed(w))) for w in frames]
    start = time.perf_counter()
    py = p.accepted_frames(stream.data)
    py_s = time.perf_counter() - start
    start = time.perf_counter()
    cpp = FirmwareDecoder().feed(stream.data)
    cpp_s = time.perf_counter() - start
    index, corrupt, accepted_at = 0, 0, set()
    for frame in py:
        while index < len(originals) and originals[index].seq != frame[1]:
            index += 1
        if index == len(originals) or (originals[index].type, originals[index].seq,
                                       originals[index].payload) != frame:
            corrupt += 1
            continue
        accepted_at.add(index)
        index += 1
    lost = sum(1 for i, ok in enumerate(stream.intact) if ok and i not in accepted_at)
    print(f"{args.frames} frames, {len(stream.data)} bytes on a line with BER {args.ber:g}, 1 % "
          "garbage bursts, "
          f"1 % truncations: {sum(stream.intact)} arrived intact")
    print(f"python decoder: {len(py)} accepted in {py_s:.2f} s; corrupt accepted: {corrupt}; "
          f"intact lost: {lost}")
    print(f"firmware decoder (C++ via ctypes): {len(cpp)} accepted in {cpp_s:.3f} s; "
          f"same frames as python: {cpp == py}")
    noise = rng.integers(0, 256, 20_000_000, dtype=np.uint8).tobytes()
    py_noise, cpp_noise = p.accepted_frames(noise), FirmwareDecoder().feed(noise)
    print(f"20 MB of random bytes: python accepted {len(py_noise)} frames, firmware "
          f"{len(cpp_noise)}, "
          f"agree: {py_noise == cpp_noise}")
    core = FirmwareCore("bench")
    core.receive(stream.data + noise[:2_000_000], 0)
    core.run(0, 2000)
    bad_out = [i for i in p.FrameDecoder().feed(core.take_output()) if not isinstance(i, p.Frame)]
    print(f"the firmware core swallowed all of it and kept sending valid frames: {not bad_out}")
    return 0 if corrupt == 0 and lost == 0 and cpp == py else 1


if __name__ == "__main__":
    raise SystemExit(main())
