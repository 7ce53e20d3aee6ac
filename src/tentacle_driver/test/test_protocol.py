"""The Python codec against the golden frames the firmware's tests also read, and its rules."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle_driver import protocol as p
from tentacle_driver.line_noise import corrupt_frames, random_frames

GOLDEN = Path(__file__).resolve().parents[3] / "firmware" / "golden_frames.txt"


def golden_lines() -> list[tuple[str, str, bytes, dict[str, str]]]:
    lines = []
    for text in GOLDEN.read_text().splitlines():
        if not text or text.startswith("#"):
            continue
        name, direction, hex_bytes, *pairs = text.split()
        lines.append((name, direction, bytes.fromhex(hex_bytes),
                      dict(pair.split("=", 1) for pair in pairs)))
    return lines


def parse_value(text: str, decoded: object) -> object:
    """Return a field as the golden file writes it, in the decoded value's shape."""
    if isinstance(decoded, list) and (not decoded or isinstance(decoded[0], tuple)):
        return [] if text == "-" else [tuple(int(v) for v in item.split(":"))
                                       for item in text.split(";")]
    if isinstance(decoded, list):
        return [int(v) for v in text.split(",")]
    return float(text) if isinstance(decoded, float) else int(text)


FRAMES = [line for line in golden_lines() if line[1] != "reject"]
REJECTS = [line for line in golden_lines() if line[1] == "reject"]


def test_the_golden_file_covers_every_message_type():
    assert {name for name, *_ in FRAMES} == set(p.LAYOUTS)
    assert {fields["reason"] for *_, fields in REJECTS} == {"crc", "version", "short", "cobs",
                                                            "length", "type"}


@pytest.mark.parametrize("name,direction,wire,fields", FRAMES,
                         ids=[f"{n}-{f['seq']}" for n, _, _, f in FRAMES])
def test_golden_frame_decodes_to_its_fields_and_reencodes_to_its_bytes(
        name, direction, wire, fields):
    decoder = p.FrameDecoder()
    items = list(decoder.feed(wire))
    assert len(items) == 1 and isinstance(items[0], p.Frame), items
    frame = items[0]
    assert frame.seq == int(fields["seq"])
    decoded_name, decoded = frame.decode()
    assert decoded_name == name
    expected = {k: parse_value(v, decoded[k]) for k, v in fields.items() if k != "seq"}
    assert decoded == expected
    assert p.encode_frame(name, frame.seq, decoded) == wire


@pytest.mark.parametrize("name,direction,wire,fields", REJECTS, ids=[n for n, *_ in REJECTS])
def test_golden_reject_is_refused_for_its_reason(name, direction, wire, fields):
    reason = fields["reason"]
    items = list(p.FrameDecoder().feed(wire))
    assert len(items) == 1
    if reason in ("length", "type"):
        assert isinstance(items[0], p.Frame)
        with pytest.raises(p.ProtocolError,
                           match="unknown type" if reason == "type" else "payload|items"):
            items[0].decode()
    else:
        assert isinstance(items[0], p.Rejected) and items[0].reason == reason


def test_crc_check_value_and_cobs_examples():
    assert p.crc16(b"123456789") == 0x29B1
    assert p.cobs_encode(b"\x00") == b"\x01\x01"
    assert p.cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    run = bytes(range(1, 255))
    assert p.cobs_encode(run) == b"\xff" + run + b"\x01"
    assert p.cobs_decode(b"\x05\xaa\xbb") is None


def test_sequence_rule():
    s = p.SeqTracker()
    assert [s.check(n) for n in (65534, 65535, 0, 0, 3, 2, 4)] == \
        ["in_order", "in_order", "in_order", "duplicate", "gap", "stale", "in_order"]
    assert (s.lost, s.duplicate, s.stale) == (2, 1, 1)


def test_decoder_resynchronises_after_garbage_and_counts_overflow():
    good = p.encode_frame("heartbeat", 1)
    decoder = p.FrameDecoder()
    items = list(decoder.feed(b"\x13\x37\x00" + bytes([0x55]) * 600 + b"\x00" + good))
    assert [type(i).__name__ for i in items] == ["Rejected", "Rejected", "Frame"]
    assert decoder.counters["overflow"] == 1 and decoder.counters["ok"] == 1
    # Split anywhere, the same frame comes out.
    decoder = p.FrameDecoder()
    assert [f for f in decoder.feed(good[:3])] == [] and len(list(decoder.feed(good[3:]))) == 1


def test_encoder_refuses_what_does_not_fit_its_layout():
    with pytest.raises(p.ProtocolError, match="unknown message"):
        p.encode_frame("nope", 0)
    with pytest.raises(p.ProtocolError, match="at most 12"):
        p.encode_frame("duty", 0, {"items": [(0, 0)] * 13})
    with pytest.raises(p.ProtocolError, match="torque"):
        p.encode_frame("torque", 0, {"torque_unm": 2**40})
    with pytest.raises(p.ProtocolError, match="6 values"):
        p.encode_frame("tentacle_sample", 0,
                       {"t_us": 0, "hall": [0] * 5, "duty": [0] * 12, "state": 0})


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_never_crash_the_decoder_and_only_real_frames_come_out(data):
    for frame_type, seq, payload in p.accepted_frames(data):
        body = p.HEADER.pack(p.PROTOCOL_VERSION, frame_type, seq) + payload
        wire = p.cobs_encode(body + struct.pack("<H", p.crc16(body)))
        assert wire in data  # an accepted frame was on the line, byte for byte


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 65535),
       st.lists(st.tuples(st.integers(0, 11), st.integers(0, 65535)), max_size=12),
       st.integers(0, 2**64 - 1))
def test_duty_and_sample_frames_round_trip(seq, items, t_us):
    for name, fields in (("duty", {"items": items}),
                         ("tentacle_sample",
                          {"t_us": t_us, "hall": [seq] * 6, "duty": [seq] * 12, "state": 8})):
        frames = list(p.FrameDecoder().feed(p.encode_frame(name, seq, fields)))
        assert frames[0].seq == seq
        decoded_name, decoded = frames[0].decode()
        assert decoded_name == name
        assert decoded == {k: [tuple(i) for i in v] if k == "items" else v for k,
                           v in fields.items()}


def test_corrupted_stream_at_ber_1e3_accepts_every_intact_frame_and_nothing_else():
    rng = np.random.default_rng(7)
    frames = random_frames(rng, 5000)
    stream = corrupt_frames(frames, rng, ber=1e-3)
    originals = {}
    for wire in frames:
        frame = next(iter(p.FrameDecoder().feed(wire)))
        originals[frame.seq] = (frame.type, frame.seq, frame.payload)
    accepted = p.accepted_frames(stream.data)
    assert all(originals.get(a[1]) == a for a in accepted), "a corrupted frame was accepted"
    accepted_seqs = {a[1] for a in accepted}
    lost = [seq for seq, ok in enumerate(stream.intact) if ok and seq not in accepted_seqs]
    assert not lost, f"intact frames lost: {lost[:10]}"
    # most frames survive 1e-3; the corrupted rest must all be refused
    assert sum(stream.intact) > 2500
