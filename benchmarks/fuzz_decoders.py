"""10^5 fuzzed frames through both decoders: the host's Python one and the firmware's C++ one.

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
from tentacle_driver.line_noise import corrupt_frames


def python_accepts(data: bytes) -> list[tuple[int, int, bytes]]:
    out = []
    for item in p.FrameDecoder().feed(data):
        if isinstance(item, p.Frame):
            try:
                item.decode()
            except p.ProtocolError:
                continue
            out.append((item.type, item.seq, item.payload))
    return out


def random_frames(rng: np.random.Generator, count: int) -> list[bytes]:
    frames = []
    for seq in range(count):
        kind = int(rng.integers(0, 4))
        if kind == 0:
            frames.append(p.encode_frame("heartbeat", seq))
        elif kind == 1:
            n = int(rng.integers(0, 13))
            frames.append(p.encode_frame("duty", seq, {"items": [(c, int(rng.integers(0, 65536))) for c in range(n)]}))
        elif kind == 2:
            frames.append(p.encode_frame("bench_sample", seq, {
                "t_us": int(rng.integers(0, 2**62)), "encoder": int(rng.integers(-2**31, 2**31)),
                "temperature_cc": int(rng.integers(-3000, 15000)), "current_ma": int(rng.integers(0, 6000)),
                "battery_mv": int(rng.integers(3000, 4200)), "duty": int(rng.integers(0, 65536)), "mode": 0,
                "state": 8}))
        else:
            frames.append(p.encode_frame("tentacle_sample", seq, {
                "t_us": int(rng.integers(0, 2**62)), "hall": rng.integers(0, 65536, 6).tolist(),
                "duty": rng.integers(0, 65536, 12).tolist(), "state": 8}))
    return frames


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
    py = python_accepts(stream.data)
    py_s = time.perf_counter() - start
    start = time.perf_counter()
    cpp = FirmwareDecoder().feed(stream.data)
    cpp_s = time.perf_counter() - start
    index, corrupt, accepted_at = 0, 0, set()
    for frame in py:
        while index < len(originals) and originals[index].seq != frame[1]:
            index += 1
        if index == len(originals) or (originals[index].type, originals[index].seq, originals[index].payload) != frame:
            corrupt += 1
            continue
        accepted_at.add(index)
        index += 1
    lost = sum(1 for i, ok in enumerate(stream.intact) if ok and i not in accepted_at)
    print(f"{args.frames} frames, {len(stream.data)} bytes on a line with BER {args.ber:g}, 1 % garbage bursts, "
          f"1 % truncations: {sum(stream.intact)} arrived intact")
    print(f"python decoder: {len(py)} accepted in {py_s:.2f} s; corrupt accepted: {corrupt}; intact lost: {lost}")
    print(f"firmware decoder (C++ via ctypes): {len(cpp)} accepted in {cpp_s:.3f} s; "
          f"same frames as python: {cpp == py}")
    noise = rng.integers(0, 256, 20_000_000, dtype=np.uint8).tobytes()
    py_noise, cpp_noise = python_accepts(noise), FirmwareDecoder().feed(noise)
    print(f"20 MB of random bytes: python accepted {len(py_noise)} frames, firmware {len(cpp_noise)}, "
          f"agree: {py_noise == cpp_noise}")
    core = FirmwareCore("bench")
    core.receive(stream.data + noise[:2_000_000], 0)
    core.run(0, 2000)
    bad_out = [i for i in p.FrameDecoder().feed(core.take_output()) if not isinstance(i, p.Frame)]
    print(f"the firmware core swallowed all of it and kept sending valid frames: {not bad_out}")
    return 0 if corrupt == 0 and lost == 0 and cpp == py else 1


if __name__ == "__main__":
    raise SystemExit(main())
