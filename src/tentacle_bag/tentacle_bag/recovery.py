"""
Recovering the MCAP file of a killed or damaged recording into a complete bag.

Only what holds is kept: a chunk whose CRC-32 does not match its bytes (``BagWriter`` stores
real ones), a record cut short or one that does not parse is dropped and said.
"""

from __future__ import annotations

import shutil
import tempfile
from binascii import crc32
from dataclasses import dataclass
from pathlib import Path

from .store import BagError, rosbags_qos, typestore
from .writer import BagWriter, finish_bag


@dataclass(frozen=True)
class Recovered:
    path: Path
    messages: int
    start_ns: int
    end_ns: int
    lost_tail: str  # what ended the readable part: "" (the file ended cleanly) or the damage
    dropped: tuple[str, ...] = ()  # what was left out before the end, and why (a chunk's CRC, ...)


MCAP_MAGIC = b"\x89MCAP0\r\n"


class _Torn(Exception):
    """The bytes end inside a record: the torn end of a killed write."""


class _Damaged(Exception):
    """A record whose bytes are whole but wrong: a CRC that does not match, text not UTF-8."""


class _Cursor:
    """Little-endian reads over bytes (the MCAP format's primitives)."""

    def __init__(self, data: bytes | memoryview) -> None:
        self.data, self.at = memoryview(data), 0

    def take(self, size: int) -> memoryview:
        if self.at + size > len(self.data):
            raise _Torn(f"{size} bytes wanted at {self.at} of {len(self.data)}")
        self.at += size
        return self.data[self.at - size:self.at]

    def uint(self, size: int) -> int:
        return int.from_bytes(self.take(size), "little")

    def string(self) -> str:
        raw = bytes(self.take(self.uint(4)))
        try:
            return raw.decode()
        except UnicodeDecodeError as error:
            raise _Damaged(f"a string that is not UTF-8 ({error})") from None

    def left(self) -> bool:
        return self.at < len(self.data)


def _mcap_records(data: _Cursor, schemas: dict, channels: dict, messages: list, dropped: list[str],
                  origin: int = 0) -> None:
    """
    Yield the Schema, Channel and Message records of an MCAP file, chunks opened.

    Schema (0x03), Channel (0x04) and Message (0x05) records, Chunks (0x06) opened; the rest
    skipped. Only what a record holds whole is kept; a chunk that fails its CRC or does not parse
    is dropped whole and said in ``dropped`` (``origin``: the data's offset in the file, for
    that).
    """
    while data.left():
        at = origin + data.at
        opcode, length = data.uint(1), data.uint(8)
        record = _Cursor(data.take(length))
        if opcode == 0x03:
            schema_id, name = record.uint(2), record.string()
            schemas[schema_id] = name
        elif opcode == 0x04:
            channel_id, schema_id, topic = record.uint(2), record.uint(2), record.string()
            record.string()  # the message encoding: cdr
            entries, metadata = _Cursor(record.take(record.uint(4))), {}
            while entries.left():
                key = entries.string()
                metadata[key] = entries.string()
            channels[channel_id] = (topic, schemas.get(schema_id, ""),
                                    metadata.get("offered_qos_profiles", ""))
        elif opcode == 0x05:
            channel_id = record.uint(2)
            record.uint(4)  # the sequence number
            log_time = record.uint(8)
            record.uint(8)  # the publish time
            messages.append((channel_id, log_time,
                             bytes(record.take(len(record.data) - record.at))))
        elif opcode == 0x06:
            record.take(8 + 8 + 8)  # start, end, uncompressed size
            crc = record.uint(4)
            compression = record.string()
            if compression:
                raise BagError(f"a {compression}-compressed chunk: this recovery reads the "
                               "recorder's "
                               "uncompressed chunks only")
            content = record.take(record.uint(8))
            if crc and crc32(content) != crc:
                dropped.append(f"the chunk at byte {at}: its CRC does not match its bytes")
                continue
            found: tuple[dict, dict, list] = (dict(schemas), dict(channels), [])
            try:
                _mcap_records(_Cursor(content), *found, dropped,
                              at + len(record.data) - len(content))
            except (_Torn, _Damaged) as error:
                dropped.append(f"the chunk at byte {at}: {error}")
                continue
            schemas.update(found[0])
            channels.update(found[1])
            messages.extend(found[2])


def recover_bag(partial: Path, out: Path) -> Recovered:
    """
    Recover a complete rosbag2 bag from an interrupted recording's MCAP file.

    A complete rosbag2 bag at ``out`` (metadata, statistics, summary) from the MCAP file of an
    interrupted recording in ``partial`` (killed: no footer, no metadata.yaml). Every message in
    the complete chunks whose CRC holds is kept, in order, with its topic, type and offered QoS;
    the torn end and every damaged chunk are dropped and said. ``partial`` is left as it was, and
    ``out`` appears only once complete. Nothing readable is a BagError.
    """
    from rosbags.rosbag2.metadata import parse_qos

    files = sorted(partial.glob("*.mcap")) if partial.is_dir() else [partial]
    if not files or not files[0].is_file():
        raise BagError(f"{partial}: no MCAP file to recover")
    if out.exists():
        raise BagError(f"{out}: already exists; a bag is never overwritten")
    if not out.parent.is_dir():
        raise BagError(f"{out.parent}: the recovered bag's folder does not exist")
    source = files[0]
    data = source.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f"{source}: not an MCAP file (no magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []
    dropped: list[str] = []
    lost_tail = ""
    cursor = _Cursor(data)
    cursor.take(len(MCAP_MAGIC))
    while cursor.left():
        at = cursor.at
        try:
            opcode, length = cursor.uint(1), cursor.uint(8)
            if opcode in (0x0F, 0x02):  # data end, footer: the file was finished after all
                break
            one = bytes([opcode]) + length.to_bytes(8, "little") + bytes(cursor.take(length))
            _mcap_records(_Cursor(one), schemas, channels, messages, dropped, at)
        except _Torn as error:
            lost_tail = f"the record at byte {at} is cut short ({error})"
            break
        except _Damaged as error:
            dropped.append(f"the record at byte {at}: {error}")
    known = typestore().fielddefs
    usable = {cid: c for cid, c in channels.items() if c[1] in known}
    for cid, (topic, msgtype, _) in channels.items():
        if cid not in usable:
            dropped.append(f"topic {topic}: type '{msgtype}' is not one this stack reads")
    orphans = sum(1 for cid, _, _ in messages if cid not in usable)
    if orphans:
        dropped.append(f"{orphans} message(s) of channels lost or unreadable")
    kept = [m for m in messages if m[0] in usable]
    if not kept:
        damage = "; ".join(filter(None, [lost_tail, *dropped])) or "empty"
        raise BagError(f"{source}: nothing readable to recover ({damage})")
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        writer = BagWriter(staging / out.name, {
            topic: (msgtype,
                    (parse_qos(qos) if qos else [rosbags_qos(reliable=True, depth=10)])[0])
            for topic, msgtype, qos in usable.values()})
        try:
            for channel_id, log_time, payload in kept:
                writer.write(usable[channel_id][0], log_time, payload)
        finally:
            writer.close()
        finish_bag(staging / out.name, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    times = [t for _, t, _ in kept]
    return Recovered(out, len(kept), min(times), max(times), lost_tail, tuple(dropped))
