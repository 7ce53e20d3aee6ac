"""rosbag2/MCAP bags of tentacle experiments: the type store, writing, reading back.

Bags are rosbag2 directories (metadata.yaml + one .mcap) written with rosbags, so that
``ros2 bag``, Foxglove and rosbags all read them; a bare .mcap recorded elsewhere reads
too. No rclpy: recording nodes hand raw CDR bytes to ``BagWriter``.
"""

from __future__ import annotations

import dataclasses
import os
import struct
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from tentacle_model.topics import TENTACLE_AXES

MSG_DIR_IN_SOURCE = Path(__file__).resolve().parents[2] / "tentacle_msgs" / "msg"

# topic -> ROS type name, for every topic of the bench graph (docs/architecture.md).
BENCH_TOPICS: dict[str, str] = {
    "/bench/strain": "tentacle_msgs/msg/Strain",
    "/bench/temperature": "sensor_msgs/msg/Temperature",
    "/bench/power": "sensor_msgs/msg/BatteryState",
    "/bench/encoder": "sensor_msgs/msg/JointState",
    "/bench/strain_reference": "std_msgs/msg/Float64",
    "/bench/strain_model": "tentacle_msgs/msg/Strain",
    "/bench/temperature_estimate": "sensor_msgs/msg/Temperature",
    "/bench/controller_status": "tentacle_msgs/msg/BenchStatus",
    "/bench/load_torque": "std_msgs/msg/Float64",
    "/duty_cycle": "tentacle_msgs/msg/DutyCycle",
    "/duty_cycle/applied": "tentacle_msgs/msg/DutyCycle",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


# topic -> ROS type name, for the tentacle's graph (docs/architecture.md, thesis ch. 4).
TENTACLE_TOPICS: dict[str, str] = {
    "/tentacle/joint_states": "sensor_msgs/msg/JointState",
    "/tentacle/hall_voltage": "tentacle_msgs/msg/HallVoltages",
    **{f"/tentacle/{axis}/reference": "std_msgs/msg/Float64" for axis in TENTACLE_AXES},
    **{f"/tentacle/{axis}/status": "tentacle_msgs/msg/AxisStatus" for axis in TENTACLE_AXES},
    "/duty_cycle": "tentacle_msgs/msg/DutyCycle",
    "/duty_cycle/applied": "tentacle_msgs/msg/DutyCycle",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
KNOWN_TOPICS: dict[str, str] = {**BENCH_TOPICS, **TENTACLE_TOPICS}


class BagError(ValueError):
    """A bag that cannot be read as asked; the message names the bag and the topic."""


def _msg_dir() -> Path:
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("tentacle_msgs")) / "msg"
    except Exception:  # no ROS environment: the source tree's definitions
        return MSG_DIR_IN_SOURCE


def typestore() -> Typestore:
    """Jazzy's types plus tentacle_msgs."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(_msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), f"tentacle_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def rosbags_qos(*, reliable: bool, depth: int, transient_local: bool = False) -> Qos:
    """The offered QoS a recorder stores for a topic (rosbag2 replays with it)."""
    never = QosTime(sec=2147483647, nsec=4294967295)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth,
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               deadline=never, lifespan=never, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=never, avoid_ros_namespace_conventions=False)


# A recording killed (SIGKILL, a power cut of the host) loses at most this much of its log time:
# the open MCAP chunk is closed and handed to the OS this often. rosbags' own policy is 1 MiB
# chunks, about 35 s of bench data.
FLUSH_PERIOD_S = 1.0
# MCAP's Message record (opcode 0x05): opcode, record length, then channel id, sequence, log time,
# publish time and the data; rosbags' MCAP storage closes a chunk past 1 MiB.
_MESSAGE_RECORD = struct.Struct("<BQHIQQ")
_MESSAGE_RECORD_FIXED = 2 + 4 + 8 + 8
_CHUNK_BYTES = 2**20


class BagWriter:
    """A rosbag2 (MCAP storage) bag being written; ``close`` finalises it. Until then every
    FLUSH_PERIOD_S of log time is on disk as complete chunks, which ``recover_bag`` reads back."""

    def __init__(self, path: str | Path, topics: dict[str, tuple[str, Qos]]):
        path = Path(path)
        if path.exists():
            raise BagError(f"{path}: already exists; a bag is never overwritten")
        if not path.parent.is_dir():
            raise BagError(f"{path.parent}: the bag's parent directory does not exist")
        self.path = path
        self._store = typestore()
        self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self.connections = {
            topic: self._writer.add_connection(topic, msgtype, typestore=self._store, offered_qos_profiles=[qos])
            for topic, (msgtype, qos) in topics.items()
        }
        self.counts = dict.fromkeys(topics, 0)
        self._open = True
        self._flushed_ns: int | None = None

    def add_topic(self, topic: str, msgtype: str, offered: list[Qos]) -> None:
        """One more topic, found after the bag was opened (its type must be in ``typestore``)."""
        if topic in self.connections:
            return
        if msgtype not in self._store.fielddefs:
            raise BagError(f"{topic}: no message definition for {msgtype} in this tentacle's type store")
        self.connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self._store,
                                                              offered_qos_profiles=offered)
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """One serialised message at log time ``timestamp_ns`` (its publish time too).

        The MCAP Message record goes straight into rosbags' open chunk, with the bookkeeping its
        ``Writer.write`` does: that path builds a BytesIO and six small writes per message, the
        largest single cost of recording a FORC campaign. rosbags is pinned (tools/requirements.txt) and a test
        holds the bytes equal to its own write's, so an upgrade that moves its internals fails
        there, not in a bag."""
        if not self._open:
            raise BagError(f"{self.path}: the bag is closed")
        connection = self.connections[topic]
        writer, storage = self._writer, self._writer.storage
        chunk = storage.chunk
        cid = connection.id
        chunk.msgs[cid].append((timestamp_ns, chunk.bio.tell()))
        chunk.bio.write(_MESSAGE_RECORD.pack(0x05, _MESSAGE_RECORD_FIXED + len(data), cid, 0, timestamp_ns,
                                             timestamp_ns))
        chunk.bio.write(data)
        if timestamp_ns < chunk.message_start_time:
            chunk.message_start_time = timestamp_ns
            storage.message_start_time = min(timestamp_ns, storage.message_start_time)
            writer.min_timestamp = min(timestamp_ns, writer.min_timestamp)
        if timestamp_ns > chunk.message_end_time:
            chunk.message_end_time = timestamp_ns
            storage.message_end_time = max(timestamp_ns, storage.message_end_time)
            writer.max_timestamp = max(timestamp_ns, writer.max_timestamp)
        storage.channel_stats[cid] += 1
        writer.counts[cid] += 1
        if chunk.bio.tell() > _CHUNK_BYTES:
            storage.close_chunk()
        self.counts[topic] += 1
        if self._flushed_ns is None:
            self._flushed_ns = timestamp_ns
        elif timestamp_ns - self._flushed_ns >= FLUSH_PERIOD_S * 1e9:
            self.flush()
            self._flushed_ns = timestamp_ns

    def flush(self) -> None:
        """The messages so far as a complete chunk in the file, handed to the OS (rosbags' MCAP
        storage: ``close_chunk``, then its file's buffer)."""
        storage = self._writer.storage
        if self._open and storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
            storage.bio.flush()

    def close(self) -> None:
        if self._open:
            self._open = False
            self._writer.close()


def set_aside(path: Path) -> Path:
    """Rename a recording or run in the way (a stale ``.partial`` of an interrupted run, an older
    run of the same name) to ``<name>.<time it was last written>``, and say so on stderr: nothing
    the runners do deletes a recording."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(path.stat().st_mtime))
    aside = path.with_name(f"{path.name}.{stamp}")
    n = 1
    while aside.exists():
        n += 1
        aside = path.with_name(f"{path.name}.{stamp}-{n}")
    path.rename(aside)
    print(f"[tentacle] {path} was in the way: kept as {aside}", file=sys.stderr)
    return aside


def finish_bag(partial: Path, final: Path) -> Path:
    """Move a closed bag from ``partial`` to ``final``, its storage files renamed after ``final``
    (rosbags names them after the directory it wrote: a finished bag must not hold
    ``*.partial.mcap``) and metadata.yaml pointed at them. Refuses to overwrite ``final``."""
    if final.exists():
        raise BagError(f"{final}: already exists; a bag is never overwritten")
    metadata_path = partial / "metadata.yaml"
    metadata = yaml.safe_load(metadata_path.read_text())
    info = metadata["rosbag2_bagfile_information"]
    renamed: dict[str, str] = {}
    for old in info.get("relative_file_paths", []):
        if old.startswith(partial.name):
            renamed[old] = final.name + old[len(partial.name):]
    for old, new in renamed.items():
        (partial / old).rename(partial / new)
    info["relative_file_paths"] = [renamed.get(p, p) for p in info.get("relative_file_paths", [])]
    for entry in info.get("files", []):
        entry["path"] = renamed.get(entry["path"], entry["path"])
    metadata_path.write_text(yaml.safe_dump(metadata, sort_keys=False))
    os.replace(partial, final)
    return final


@dataclass(frozen=True)
class Recovered:
    path: Path
    messages: int
    start_ns: int
    end_ns: int
    lost_tail: str  # what ended the readable part: "" (the file ended cleanly) or the damage


MCAP_MAGIC = b"\x89MCAP0\r\n"


class _Torn(Exception):
    """The bytes end inside a record: the torn end of a killed write."""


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
        return bytes(self.take(self.uint(4))).decode()

    def left(self) -> bool:
        return self.at < len(self.data)


def _mcap_records(data: _Cursor, schemas: dict, channels: dict, messages: list) -> None:
    """Schema (0x03), Channel (0x04) and Message (0x05) records, Chunks (0x06) opened; the rest skipped.
    Only what a record holds whole is kept."""
    while data.left():
        opcode, length = data.uint(1), data.uint(8)
        record = _Cursor(data.take(length))
        if opcode == 0x03:
            schema_id, name = record.uint(2), record.string()
            schemas[schema_id] = name
        elif opcode == 0x04:
            channel_id, schema_id, topic, _encoding = record.uint(2), record.uint(2), record.string(), record.string()
            entries, metadata = _Cursor(record.take(record.uint(4))), {}
            while entries.left():
                key = entries.string()
                metadata[key] = entries.string()
            channels[channel_id] = (topic, schemas.get(schema_id, ""), metadata.get("offered_qos_profiles", ""))
        elif opcode == 0x05:
            channel_id, _sequence, log_time, _publish = record.uint(2), record.uint(4), record.uint(8), record.uint(8)
            messages.append((channel_id, log_time, bytes(record.take(len(record.data) - record.at))))
        elif opcode == 0x06:
            record.take(8 + 8 + 8 + 4)  # start, end, uncompressed size, crc
            compression = record.string()
            if compression:
                raise BagError(f"a {compression}-compressed chunk: this recovery reads the recorder's "
                               "uncompressed chunks only")
            _mcap_records(_Cursor(record.take(record.uint(8))), schemas, channels, messages)


def recover_bag(partial: Path, out: Path) -> Recovered:
    """A complete rosbag2 bag at ``out`` (metadata, statistics, summary) from the MCAP file of an
    interrupted recording in ``partial`` (killed: no footer, no metadata.yaml). Every message in
    the complete chunks is kept, in order, with its topic, type and offered QoS; the torn end is
    dropped and said. ``partial`` is left as it was."""
    from rosbags.rosbag2.metadata import parse_qos

    files = sorted(partial.glob("*.mcap")) if partial.is_dir() else [partial]
    if not files or not files[0].is_file():
        raise BagError(f"{partial}: no MCAP file to recover")
    if out.exists():
        raise BagError(f"{out}: already exists; a bag is never overwritten")
    data = files[0].read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f"{files[0]}: not an MCAP file (no magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []
    lost_tail = ""
    cursor = _Cursor(data)
    cursor.take(len(MCAP_MAGIC))
    while cursor.left():
        kept = len(messages)
        try:
            opcode, length = cursor.uint(1), cursor.uint(8)
            if opcode in (0x0F, 0x02):  # data end, footer: the file was finished after all
                break
            one = bytes([opcode]) + length.to_bytes(8, "little") + bytes(cursor.take(length))
            _mcap_records(_Cursor(one), schemas, channels, messages)
        except _Torn as error:
            del messages[kept:]  # a record cut short keeps nothing of itself
            lost_tail = f"the last record is cut short ({error})"
            break
    if not channels:
        raise BagError(f"{files[0]}: no complete chunk to recover ({lost_tail or 'empty'})")
    writer = BagWriter(out, {topic: (msgtype, (parse_qos(qos) if qos else [rosbags_qos(reliable=True, depth=10)])[0])
                             for topic, msgtype, qos in channels.values()})
    try:
        for channel_id, log_time, payload in messages:
            if channel_id in channels:
                writer.write(channels[channel_id][0], log_time, payload)
    finally:
        writer.close()
    times = [t for _, t, _ in messages]
    return Recovered(out, len(messages), min(times, default=0), max(times, default=0), lost_tail)


def header_stamp_ns(cdr: bytes) -> int:
    """The header stamp of a serialised message that starts with a std_msgs/Header, ns.

    CDR: a 4-byte encapsulation header (byte 1 odd: little endian), then the Header's
    builtin_interfaces/Time (int32 sec, uint32 nanosec)."""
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
    """Finds silences in sampled streams from their stamps (not their arrival: a network outage,
    a driver stall and a dropped burst look the same, and it works under sim time too)."""

    def __init__(self, threshold_s: float) -> None:
        if not threshold_s > 0.0:
            raise ValueError(f"gap threshold must be > 0 s, got {threshold_s}")
        self.threshold_s = threshold_s
        self._last_ns: dict[str, int] = {}
        self.gaps: list[Gap] = []

    def observe(self, topic: str, stamp_ns: int) -> Gap | None:
        """A sample of ``topic`` stamped ``stamp_ns``; the gap it ends, if any (out-of-order ones are ignored)."""
        last = self._last_ns.get(topic)
        if last is not None and stamp_ns <= last:
            return None
        self._last_ns[topic] = stamp_ns
        if last is None or (stamp_ns - last) * 1e-9 <= self.threshold_s:
            return None
        gap = Gap(topic, last * 1e-9, stamp_ns * 1e-9)
        self.gaps.append(gap)
        return gap


# The numbers whose offsets in a CDR message are found by marking them (CdrTemplate, FixedLayout):
# their dtype, a marker value unlikely elsewhere in a message, and the step between markers.
_MARKED = {"float64": ("<f8", 1234.5678901, 0.125), "float32": ("<f4", 4321.375, 0.125),
           "int32": ("<i4", 0x13579BDF, 1), "uint32": ("<u4", 0x2468ACE1, 1),
           "int64": ("<i8", 0x0123456789ABCDEF, 1), "uint64": ("<u8", 0x0FEDCBA987654321, 1)}


class CdrTemplate:
    """Fast CDR for a message whose layout never changes: rosbags' bytes for a prototype,
    with the fields that vary patched in place.

    ``build(**values)`` makes the message from the varying fields (every string and
    sequence length fixed by ``build`` itself); ``formats`` gives each field's struct format
    ('<i', '<I', '<f', '<d'). Offsets are found by serialising the prototype with marker
    values; the template is then checked against rosbags on a second message and refused
    if any byte differs. About ten times faster than ``serialize_cdr`` per message, which
    is most of an in-process experiment's time.
    """

    _MARKERS = {fmt: _MARKED[kind][1] for fmt, kind in
                (("<i", "int32"), ("<I", "uint32"), ("<f", "float32"), ("<d", "float64"))}

    def __init__(self, store: Typestore, msgtype: str, build: Callable[..., object], formats: dict[str, str]):
        self._serialize = lambda **v: bytes(store.serialize_cdr(build(**v), msgtype))
        markers = {}
        for k, (name, fmt) in enumerate(formats.items()):
            base = self._MARKERS[fmt]
            markers[name] = base + k * (1 if fmt in ("<i", "<I") else 0.125)
        template = self._serialize(**markers)
        self._fields = []
        for name, fmt in formats.items():
            # A float field may be stored negated by ``build`` (a message convention's sign).
            placed = []
            for sign in (1, -1) if fmt in ("<f", "<d") else (1,):
                packed = struct.pack(fmt, sign * markers[name])
                offset = template.find(packed)
                if offset >= 0 and template.find(packed, offset + 1) < 0:
                    placed.append((offset, sign))
            if not placed:
                raise BagError(f"{msgtype}: cannot place field '{name}' in its CDR template")
            self._fields.append((name, struct.Struct(fmt), *placed[0]))
        self._template = template
        probe = {name: (7 + k if fmt in ("<i", "<I") else 0.5 + k) for k, (name, fmt) in enumerate(formats.items())}
        if self.serialize(**probe) != self._serialize(**probe):
            raise BagError(f"{msgtype}: its CDR layout depends on the values; no template")

    def serialize(self, **values) -> bytes:
        out = bytearray(self._template)
        for name, packer, offset, sign in self._fields:
            packer.pack_into(out, offset, sign * values[name])
        return bytes(out)


class FixedLayout:
    """The numbers of a topic whose messages share one CDR layout, read with numpy as columns.

    rosbags deserialises a message in tens of microseconds of Python, and a 2-hour FORC bag
    holds over a million. A bench topic's messages differ only in their numbers (frame ids,
    sender names and sequence lengths stay), so the offset of every number is found once, by
    serialising the first message with marker values, and every message is read at those
    offsets. ``decode`` refuses (returns None) a topic whose messages differ anywhere else, in
    length or in any other byte; rosbags then reads it as before."""

    def __init__(self, store: Typestore, msgtype: str, first: bytes):
        self._store = store
        message = store.deserialize_cdr(first, msgtype)
        self._count = 0
        markers: dict[str, tuple[np.ndarray, bool]] = {}  # path -> (marker values, is a sequence)
        marked = self._mark(message, msgtype, "", markers)
        template = bytes(store.serialize_cdr(marked, msgtype))
        if len(template) != len(first) or first[1] != 1:  # little-endian CDR only
            raise BagError(f"{msgtype}: no fixed layout")
        # path -> (offset, dtype, number of values, is a sequence)
        self.fields: dict[str, tuple[int, np.dtype, int, bool]] = {}
        for path, (values, sequence) in markers.items():
            offsets = [template.find(v.tobytes()) for v in values.reshape(-1)]
            if any(o < 0 or template.find(v.tobytes(), o + 1) >= 0 for v, o in zip(values.reshape(-1), offsets)):
                raise BagError(f"{msgtype}: cannot place '{path}'")
            if any(b - a != values.dtype.itemsize for a, b in zip(offsets, offsets[1:])):
                raise BagError(f"{msgtype}: '{path}' is not contiguous")
            self.fields[path] = (offsets[0] if offsets else 0, values.dtype, len(offsets), sequence)
        self._fixed = np.ones(len(first), dtype=bool)
        for offset, dtype, count, _ in self.fields.values():
            self._fixed[offset:offset + dtype.itemsize * count] = False
        # The layout must read the first message exactly as rosbags does.
        for path, column in self.decode([first]).items():
            expected = np.asarray(field_value(message, path), dtype=column.dtype)
            if column[0].tobytes() != expected.tobytes():
                raise BagError(f"{msgtype}: '{path}' reads {column[0]} at its offset, rosbags {expected}")

    def _mark(self, message, msgtype: str, prefix: str, markers: dict) -> object:
        """A copy of ``message`` with every readable number replaced by a distinct marker."""
        changes = {}
        for name, (node, spec) in self._store.fielddefs[msgtype][1]:
            path = f"{prefix}{name}"
            value = getattr(message, name)
            if node == Nodetype.NAME:
                changes[name] = self._mark(value, spec, path + ".", markers)
            elif node == Nodetype.BASE and spec[0] in _MARKED:
                marker = self._markers(spec[0], 1)
                markers[path] = (marker, False)
                changes[name] = marker[0].item()
            elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and spec[0][0] != Nodetype.BASE:
                raise BagError(f"{msgtype}: '{path}' holds messages")
            elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and spec[0][1][0] in _MARKED:
                marker = self._markers(spec[0][1][0], len(value))
                markers[path] = (marker, True)
                changes[name] = marker
        return dataclasses.replace(message, **changes)

    def _markers(self, kind: str, count: int) -> np.ndarray:
        dtype, base, step = _MARKED[kind]
        values = np.array([base + step * (self._count + k) for k in range(count)], dtype=dtype)
        self._count += count
        return values

    def decode(self, payloads: list[bytes]) -> dict[str, np.ndarray] | None:
        """Every number of every payload as columns (n values, or n x count for a sequence),
        or None if a payload differs from the first anywhere but in its numbers."""
        size = len(self._fixed)
        if any(len(p) != size for p in payloads):
            return None
        table = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), size)
        if not (table[:, self._fixed] == table[0, self._fixed]).all():
            return None
        columns = {}
        for path, (offset, dtype, count, sequence) in self.fields.items():
            block = np.ascontiguousarray(table[:, offset:offset + dtype.itemsize * count]).view(dtype)
            columns[path] = block.reshape(len(payloads), count) if sequence else block[:, 0]
        return columns


def field_value(message: object, path: str) -> object:
    """A message's field by its dotted path (``header.stamp.sec``)."""
    for name in path.split("."):
        message = getattr(message, name)
    return message


class LazyMessages(Sequence):
    """A topic's messages, deserialised by rosbags on first use (a fixed layout's columns
    usually make that unnecessary)."""

    def __init__(self, payloads: list[bytes], deserialize: Callable[[bytes], object]):
        self._payloads = payloads
        self._deserialize = deserialize
        self._messages: list | None = None

    def _all(self) -> list:
        if self._messages is None:
            self._messages = [self._deserialize(p) for p in self._payloads]
        return self._messages

    def __len__(self) -> int:
        return len(self._payloads)

    def __getitem__(self, index):
        if self._messages is None and isinstance(index, int):
            return self._deserialize(self._payloads[index])
        return self._all()[index]

    def __iter__(self):
        return iter(self._all())


@dataclass
class Series:
    """One topic's messages: log times (s), header stamps (s, NaN without header), the time of
    each (its stamp, else its log time) in integer ns, messages, and, for a topic of one fixed
    layout, its numbers as columns by field path."""

    log_time_s: np.ndarray
    stamp_s: np.ndarray
    time_ns: np.ndarray  # header stamps, else log times, as int64 ns: what time_s rounds
    messages: Sequence
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def time_s(self) -> np.ndarray:
        """Header stamps where the type has them, else log times."""
        return np.where(np.isfinite(self.stamp_s), self.stamp_s, self.log_time_s)

    def time_since_s(self, origin_ns: int) -> np.ndarray:
        """``time_s`` as seconds after ``origin_ns``, from the integer nanoseconds. Seconds since the
        epoch in float64 are rounded to 2.4e-7 s, differently for every start time, so the numerics
        on them (interpolation weights, steps) came out different for the same recording made on
        another day; after its own origin a recording gives the same numbers whenever it was made."""
        return (self.time_ns - origin_ns) * 1e-9

    def values(self, path: str) -> np.ndarray:
        """Field ``path`` (``strain``, ``header.stamp.sec``, ``duty``) of every message."""
        if path in self.columns:
            return self.columns[path]
        return np.array([field_value(m, path) for m in self.messages])


def first_duty(series: Series, empty: float) -> np.ndarray:
    """Channel 0's duty in every message of a DutyCycle series; ``empty`` where one has none."""
    if "duty" in series.columns:
        duty = series.columns["duty"]
        return duty[:, 0].astype(float) if duty.shape[1] else np.full(len(duty), empty)
    return np.array([m.duty[0] if len(m.duty) else empty for m in series.messages], dtype=float)


def bag_timeline(path: str | Path) -> tuple[float, float]:
    """A bag's start (s since the epoch) and duration (s), from its first to its last log time."""
    try:
        with AnyReader([Path(path)], default_typestore=typestore()) as reader:
            return reader.start_time * 1e-9, (reader.end_time - reader.start_time) * 1e-9
    except Exception as error:
        raise BagError(f"{path}: not a readable rosbag2/MCAP bag ({error})") from None


YEAR_2020_S = 1_577_836_800.0  # a bag that starts before this was logged on a clock that had not started


def timeline_check(path: str | Path, expected_s: float | None, tolerance: float = 0.01) -> dict:
    """A bag's timeline against its experiment's span ``expected_s`` (None: only the start is
    checked): ``problem`` says what is wrong, a start before 2020 (logged on a clock that had
    not started) or a duration more than ``tolerance`` off, or is None."""
    start_s, duration_s = bag_timeline(path)
    problem = None
    if start_s < YEAR_2020_S:
        problem = f"{path}: starts at {start_s:.1f} s since the epoch (a clock that had not started)"
    elif expected_s is not None and abs(duration_s - expected_s) > tolerance * expected_s:
        problem = (f"{path}: lasts {duration_s:.2f} s against the experiment's {expected_s:.2f} s "
                   f"({100 * (duration_s / expected_s - 1):+.1f} %)")
    return {"bag": str(path), "start_s": round(start_s, 3), "duration_s": round(duration_s, 3),
            "expected_s": expected_s, "problem": problem}


def bag_namespace(topics: Iterable[str]) -> str:
    """The namespace a bag's stack topics were recorded in ('' for none): the prefix before every
    docs/architecture.md name in it. A bag of two benches (two namespaces) is refused."""
    found = set()
    for topic in topics:
        for known in KNOWN_TOPICS:
            if topic == known:
                found.add("")
            elif topic.endswith(known) and topic[:-len(known)].startswith("/"):
                found.add(topic[:-len(known)])
    if len(found) > 1:
        raise BagError(f"the bag holds the stack's topics in {len(found)} namespaces "
                       f"({', '.join(repr(n or '/') for n in sorted(found))}): read one with namespace=")
    return found.pop() if found else ""


def read_bag(path: str | Path, topics: list[str] | None = None, *, required: list[str] = (),
             namespace: str | None = None) -> dict[str, Series]:
    """Read a bag directory or a bare .mcap; every topic in ``required`` must be present.

    Topics are keyed by their docs/architecture.md names: a bench recorded in a namespace
    (/lab1/bench/strain) reads as one without (/bench/strain). ``namespace`` picks one when the
    bag holds several; by default the bag's only one (``bag_namespace``)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    store = typestore()
    try:
        reader = AnyReader([path], default_typestore=store)
        reader.open()
    except Exception as error:
        raise BagError(f"{path}: not a readable rosbag2/MCAP bag ({error})") from None
    try:
        if namespace is None:
            try:
                namespace = bag_namespace(c.topic for c in reader.connections)
            except BagError as error:
                raise BagError(f"{path}: {error}") from None
        namespace = namespace.rstrip("/")

        def key(topic: str) -> str:
            return topic[len(namespace):] if namespace and topic.startswith(namespace + "/") else topic

        available = {key(c.topic) for c in reader.connections}
        missing = [t for t in required if t not in available]
        if missing:
            raise BagError(f"{path}: missing topic(s) {', '.join(missing)} (has {', '.join(sorted(available))})")
        wanted = [c for c in reader.connections if topics is None or key(c.topic) in topics]
        raw: dict[str, tuple[str, list, list]] = {}
        for connection, timestamp, data in reader.messages(connections=wanted):
            msgtype, logs, payloads = raw.setdefault(key(connection.topic), (connection.msgtype, [], []))
            logs.append(timestamp)
            payloads.append(bytes(data))
    finally:
        reader.close()
    return {topic: _series(path, topic, store, msgtype, np.array(logs, dtype=np.int64), payloads)
            for topic, (msgtype, logs, payloads) in raw.items()}


def _series(path: Path, topic: str, store: Typestore, msgtype: str, log_time_ns: np.ndarray,
            payloads: list[bytes]) -> Series:
    """One topic's Series: numpy columns where the messages share a fixed layout (every stamp
    from them), else every message deserialised now, so a bad one is named at once."""

    def deserialize(data: bytes) -> object:
        try:
            return store.deserialize_cdr(data, msgtype)
        except Exception as error:
            raise BagError(f"{path}: topic {topic}: a message does not decode ({error})") from None

    try:
        columns = FixedLayout(store, msgtype, payloads[0]).decode(payloads)
    except Exception:  # any reason for no fixed layout (a first message that does not decode, too): rosbags reads it
        columns = None
    if columns is not None:
        messages: Sequence = LazyMessages(payloads, deserialize)
    else:
        messages = [deserialize(p) for p in payloads]
        columns = {}
    if "header.stamp.sec" in columns:
        sec, nanosec = columns["header.stamp.sec"].astype(np.int64), columns["header.stamp.nanosec"].astype(np.int64)
        stamped = np.ones(sec.size, dtype=bool)
    else:
        headers = [(m.header.stamp.sec, m.header.stamp.nanosec) if hasattr(m, "header") else None for m in messages]
        stamped = np.array([h is not None for h in headers], dtype=bool)
        sec, nanosec = (np.array([h[i] if h is not None else 0 for h in headers], dtype=np.int64) for i in (0, 1))
    stamp_ns = sec * 1_000_000_000 + nanosec
    stamp_s = np.where(stamped, sec + nanosec * 1e-9, np.nan)
    return Series(log_time_ns * 1e-9, stamp_s, np.where(stamped, stamp_ns, log_time_ns), messages, columns)
