"""
Damaged bags: CRCs checked, damage refused by name, recovery keeps what holds.

Damaged bags: every chunk carries its CRC-32, a reader refuses changed bytes with the bag's
name, and recovery keeps exactly the chunks that hold, says what it dropped and refuses when none
does.
"""

from __future__ import annotations

import struct

import pytest

from tentacle_bag import BagError, BagWriter, read_bag, recover_bag, rosbags_qos, typestore
from tentacle_bag.writer import CHUNK_CRC_OFFSET

STRAIN = "tentacle_msgs/msg/Strain"


def strain_bytes(k: int) -> bytes:
    store = typestore()
    t = store.types
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=k, nanosec=0),
                                      frame_id="bench")
    message = t[STRAIN](header=header, strain=0.01 * k, displacement_m=0.0)
    return bytes(store.serialize_cdr(message, STRAIN))


def write_bag(path, seconds: int = 5) -> None:
    """One message a second for ``seconds`` s: one chunk a second (BagWriter's flush period)."""
    writer = BagWriter(path, {"/bench/strain": (STRAIN, rosbags_qos(reliable=False, depth=10))})
    for k in range(seconds * 4):
        writer.write("/bench/strain", 1_700_000_000_000_000_000 + k * 250_000_000, strain_bytes(k))
    writer.close()


def chunks(data: bytes) -> list[tuple[int, int]]:
    """(offset, length) of the top-level Chunk records of an MCAP file."""
    at, found = 8, []
    while at < len(data):
        opcode, length = data[at], int.from_bytes(data[at + 1:at + 9], "little")
        if opcode == 0x06:
            found.append((at, length))
        if opcode == 0x02:
            break
        at += 9 + length
    return found


def damage(path, edit) -> None:
    mcap = next(path.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    edit(data)
    mcap.write_bytes(bytes(data))


def test_every_chunk_carries_a_crc_that_the_reader_checks(tmp_path):
    write_bag(tmp_path / "bag")
    assert len(read_bag(tmp_path / "bag")["/bench/strain"].messages) == 20
    found = chunks(next((tmp_path / "bag").glob("*.mcap")).read_bytes())
    assert len(found) >= 4

    def flip(data: bytearray) -> None:  # one bit of a message's strain in the second chunk
        at, length = found[1]
        data[at + length - 4] ^= 0x10

    damage(tmp_path / "bag", flip)
    with pytest.raises(BagError, match=r"bag: damaged .*recover"):
        read_bag(tmp_path / "bag")


def test_recover_keeps_the_chunks_whose_crc_holds_and_says_which_it_dropped(tmp_path):
    write_bag(tmp_path / "bag")
    found = chunks(next((tmp_path / "bag").glob("*.mcap")).read_bytes())
    whole = len(read_bag(tmp_path / "bag")["/bench/strain"].messages)

    def flip(data: bytearray) -> None:
        at, length = found[2]
        data[at + length - 3] ^= 0x01

    damage(tmp_path / "bag", flip)
    recovered = recover_bag(tmp_path / "bag", tmp_path / "kept")
    assert len(recovered.dropped) == 1 and "CRC does not match" in recovered.dropped[0]
    kept = read_bag(tmp_path / "kept")["/bench/strain"]
    assert 0 < len(kept.messages) < whole == recovered.messages + (whole - len(kept.messages))
    assert recovered.messages == len(kept.messages)


def test_recover_refuses_when_nothing_readable_remains_and_leaves_no_output(tmp_path):
    write_bag(tmp_path / "bag", seconds=2)
    found = chunks(next((tmp_path / "bag").glob("*.mcap")).read_bytes())

    def flip_all(data: bytearray) -> None:
        for at, length in found:
            stored = int.from_bytes(data[at + CHUNK_CRC_OFFSET:at + CHUNK_CRC_OFFSET + 4],
                                    "little")
            if stored:
                data[at + length - 2] ^= 0xFF

    damage(tmp_path / "bag", flip_all)
    with pytest.raises(BagError, match="nothing readable to recover"):
        recover_bag(tmp_path / "bag", tmp_path / "kept")
    assert not (tmp_path / "kept").exists() and sorted(p.name
                                                       for p in tmp_path.iterdir()) == ["bag"]


def records(data: bytes, opcode: int) -> list[tuple[int, int]]:
    """(offset, length) of an MCAP file's top-level records of ``opcode``, the summary's too."""
    at, found = 8, []
    while at + 9 <= len(data):
        code, length = data[at], int.from_bytes(data[at + 1:at + 9], "little")
        if code == opcode:
            found.append((at, length))
        if code == 0x02:
            break
        at += 9 + length
    return found


def test_a_length_field_flipped_is_a_bag_error_not_a_traceback(tmp_path):
    write_bag(tmp_path / "bag")
    index, _ = records(next((tmp_path / "bag").glob("*.mcap")).read_bytes(),
                       0x08)[1]  # a ChunkIndex

    def huge_size(data: bytearray) -> None:  # its uncompressed size: the record's last 8 bytes
        _, length = records(data, 0x08)[1]
        end = index + 9 + length
        data[end - 8:end] = struct.pack("<Q", 2**63 - 1)

    damage(tmp_path / "bag", huge_size)
    with pytest.raises(BagError, match=r"bag: damaged"):
        read_bag(tmp_path / "bag")


def test_a_chunk_record_cut_short_keeps_every_chunk_before_it(tmp_path):
    write_bag(tmp_path / "bag")
    at, _ = chunks(next((tmp_path / "bag").glob("*.mcap")).read_bytes())[2]

    # the record's own length: runs past the end of the file
    def huge_length(data: bytearray) -> None:
        data[at + 1:at + 9] = struct.pack("<Q", 2**62)

    damage(tmp_path / "bag", huge_length)
    recovered = recover_bag(tmp_path / "bag", tmp_path / "kept")
    assert recovered.messages > 0 and f"record at byte {at} is cut short" in recovered.lost_tail
    assert len(read_bag(tmp_path / "kept")["/bench/strain"].messages) == recovered.messages


def test_a_topic_name_that_is_not_utf8_is_dropped_with_its_chunk_and_said(tmp_path):
    write_bag(tmp_path / "bag")
    data = next((tmp_path / "bag").glob("*.mcap")).read_bytes()
    name = b"/bench/strain"
    at = data.index(name)  # the Channel record, in the first chunk

    def bad_name(raw: bytearray) -> None:
        raw[at + 1] = 0xFF
        first, length = chunks(raw)[0]
        raw[first + CHUNK_CRC_OFFSET:first + CHUNK_CRC_OFFSET
            + 4] = bytes(4)  # as a writer without CRCs

    damage(tmp_path / "bag", bad_name)
    with pytest.raises(BagError, match="nothing readable"):  # the only channel was in that chunk
        recover_bag(tmp_path / "bag", tmp_path / "kept")
