"""The firmware's C++ core, built from firmware/ and loaded through ctypes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle_driver import protocol as p
from tentacle_driver.firmware_core import FirmwareCore, FirmwareDecoder
from tentacle_driver.line_noise import corrupt_frames, random_frames


def frames_of(core: FirmwareCore) -> list[tuple[str, dict]]:
    return [item.decode() for item in p.FrameDecoder().feed(core.take_output())
            if isinstance(item, p.Frame)]


def test_core_answers_hello_and_streams_the_tentacle_at_100_hz():
    core = FirmwareCore("tentacle")
    core.receive(p.encode_frame("hello", 0, {"protocol": 1}), 0)
    core.run(0, 1000)
    frames = frames_of(core)
    names = [name for name, _ in frames]
    assert names[0] == "hello_reply" and frames[0][1]["profile"] == p.PROFILES["tentacle"]
    assert names.count("tentacle_sample") == 100


def test_core_applies_duties_and_its_watchdog_zeroes_them():
    core = FirmwareCore("tentacle")
    core.receive(p.encode_frame("hello", 0, {"protocol": 1}), 0)
    core.receive(p.encode_frame("duty", 1, {"items": [(ch, 16384) for ch in range(12)]}), 0)
    core.run(0, 10)
    pwm, _ = core.outputs()
    assert pwm == pytest.approx([16384 / 65535] * 12, rel=1e-6)
    core.run(10_000, 140)
    assert core.outputs()[0][0] > 0.0
    core.run(150_000, 2)
    assert core.outputs()[0] == [0.0] * 12
    events = [fields for name, fields in frames_of(core) if name == "event"]
    assert [(p.EVENT_CODES[e["code"]], e["arg"]) for e in events] == [("watchdog", 150)]


def test_bench_core_filters_the_plant_inputs():
    core = FirmwareCore("bench")
    core.inputs.thermocouple_c = 41.25
    core.inputs.current_on_a = 3.0
    core.inputs.battery_v = 3.95
    core.inputs.encoder = -321
    core.set_inputs()
    core.receive(p.encode_frame("hello", 0, {"protocol": 1}), 0)
    # a DUTY every 100 ms: the firmware zeroes a duty not refreshed within 300 ms
    for k in range(10):
        # A live junction under heat: each 10 Hz read a KMeter step apart (a frozen one cuts the
        # heat).
        core.inputs.thermocouple_c = 41.25 + 0.25 * (k % 2)
        core.set_inputs()
        core.receive(p.encode_frame("duty", 1 + k, {"items": [(0, p.duty_raw(0.2))]}), k * 100_000)
        core.run(k * 100_000, 100)
    samples = [f for name, f in frames_of(core) if name == "bench_sample"]
    last = samples[-1]
    assert abs(last["temperature_cc"] - 4137.5) <= 1  # the mean of the reads
    assert abs(last["current_ma"] - 600) < 30  # 0.2 x 3 A through the 2000-sample average
    assert abs(last["battery_mv"] - 3950) < 10
    assert last["encoder"] == -321
    assert last["duty"] == p.duty_raw(0.2)


def test_both_decoders_accept_the_same_frames_of_a_corrupted_stream():
    rng = np.random.default_rng(11)
    frames = random_frames(rng, 3000)
    stream = corrupt_frames(frames, rng, ber=1e-3, garbage_probability=0.02,
                            truncate_probability=0.02)
    assert FirmwareDecoder().feed(stream.data) == p.accepted_frames(stream.data)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=80), st.sampled_from([
    p.encode_frame("heartbeat", 3), p.encode_frame("duty", 4, {"items": [(0, 5)]}),
    p.encode_frame("bench_sample", 5,
                   {"t_us": 1, "encoder": 2, "temperature_cc": 3, "current_ma": 4,
                    "battery_mv": 5, "duty": 6, "mode": 0, "state": 8})])), max_size=12))
def test_decoders_agree_on_arbitrary_bytes(chunks):
    data = b"".join(chunks)
    assert FirmwareDecoder().feed(data) == p.accepted_frames(data)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400))
def test_core_survives_arbitrary_host_bytes(data):
    core = FirmwareCore("bench")
    core.receive(data, 0)
    core.run(0, 30)
    for item in p.FrameDecoder().feed(core.take_output()):
        assert isinstance(item, p.Frame)  # whatever it hears, it only ever sends valid frames
        item.decode()
