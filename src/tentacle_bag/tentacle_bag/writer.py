"""
Writing bags: rosbag2 directories with MCAP storage, crash-safe, never overwritten.

No rclpy: recording nodes hand raw CDR bytes to ``BagWriter``. Every chunk carries its CRC-32
(MCAP's optional chunk CRC, which rosbags' writer leaves 0), so a reader can tell changed bytes
from a good chunk.
"""

from __future__ import annotations

import os
import struct
import sys
import time
from binascii import crc32
from pathlib import Path

import yaml
from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from .store import BagError, typestore

# A recording killed (SIGKILL, a power cut of the host) loses at most this much of its log time:
# the open MCAP chunk is closed and handed to the OS this often. rosbags' own policy is 1 MiB
# chunks, about 35 s of bench data.
FLUSH_PERIOD_S = 1.0
# MCAP's Message record (opcode 0x05): opcode, record length, then channel id, sequence, log time,
# publish time and the data; rosbags' MCAP storage closes a chunk past 1 MiB.
_MESSAGE_RECORD = struct.Struct("<BQHIQQ")
_MESSAGE_RECORD_FIXED = 2 + 4 + 8 + 8
_CHUNK_BYTES = 2**20
# A Chunk record (opcode 0x06): opcode, record length, message start and end time, uncompressed
# size, then the uncompressed data's CRC-32 (0: not computed).
CHUNK_CRC_OFFSET = 1 + 8 + 8 + 8 + 8


class BagWriter:
    """
    A rosbag2 bag (MCAP storage) being written, crash-safe by the second.

    A rosbag2 (MCAP storage) bag being written; ``close`` finalises it. Until then every
    FLUSH_PERIOD_S of log time is on disk as complete chunks, which ``recover_bag`` reads back.
    """

    def __init__(self, path: str | Path, topics: dict[str, tuple[str, Qos]]):
        path = Path(path)
        if path.exists():
            raise BagError(f"{path}: already exists; a bag is never overwritten")
        if not path.parent.is_dir():
            raise BagError(f"{path.parent}: the bag's parent directory does not exist")
        self.path = path
        self._store = typestore()
        try:
            self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except (WriterError,
                OSError) as error:  # another writer took the name since the check above
            raise BagError(f"{path}: cannot be created ({error})") from None
        self.connections = {
            topic: self._writer.add_connection(topic, msgtype, typestore=self._store,
                                               offered_qos_profiles=[qos])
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
            raise BagError(f"{topic}: no message definition for {msgtype} in this tentacle's type "
                           "store")
        self.connections[topic] = self._writer.add_connection(topic, msgtype,
                                                              typestore=self._store,
                                                              offered_qos_profiles=offered)
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """
        One serialised message at log time ``timestamp_ns`` (its publish time too).

        The MCAP Message record goes straight into rosbags' open chunk, with the bookkeeping its
        ``Writer.write`` does: that path builds a BytesIO and six small writes per message, the
        largest single cost of recording a FORC campaign. rosbags is pinned
        (tools/requirements.txt) and a test holds the bytes equal to its own write's, so an upgrade
        that moves its internals fails there, not in a bag.
        """
        if not self._open:
            raise BagError(f"{self.path}: the bag is closed")
        connection = self.connections[topic]
        writer, storage = self._writer, self._writer.storage
        chunk = storage.chunk
        cid = connection.id
        chunk.msgs[cid].append((timestamp_ns, chunk.bio.tell()))
        chunk.bio.write(_MESSAGE_RECORD.pack(0x05, _MESSAGE_RECORD_FIXED + len(data), cid, 0,
                                             timestamp_ns,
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
            self._close_chunk()
        self.counts[topic] += 1
        if self._flushed_ns is None:
            self._flushed_ns = timestamp_ns
        elif timestamp_ns - self._flushed_ns >= FLUSH_PERIOD_S * 1e9:
            self.flush()
            self._flushed_ns = timestamp_ns

    def flush(self) -> None:
        """
        Flush the messages so far to the OS as a complete chunk.

        The messages so far as a complete chunk in the file, handed to the OS (rosbags' MCAP
        storage: ``close_chunk``, then its file's buffer).
        """
        storage = self._writer.storage
        if self._open and storage is not None and storage.chunk.bio.tell():
            self._close_chunk()
            storage.bio.flush()

    def _close_chunk(self) -> None:
        """
        Close the chunk and write its CRC-32 into its record.

        rosbags' ``close_chunk``, then the chunk's CRC-32 written into its record, which
        rosbags' reader and ``recover_bag`` check.
        """
        storage = self._writer.storage
        crc = crc32(storage.chunk.bio.getbuffer())
        start = storage.bio.tell()
        storage.close_chunk()
        end = storage.bio.tell()
        storage.bio.seek(start + CHUNK_CRC_OFFSET)
        storage.bio.write(crc.to_bytes(4, "little"))
        storage.bio.seek(end)

    def close(self) -> None:
        """Write the last chunk (with its CRC), the summary and metadata.yaml: a finished bag."""
        if self._open:
            self.flush()
            self._open = False
            self._writer.close()


def set_aside(path: Path) -> Path:
    """
    Rename a recording or run in the way to ``<name>.<time it was last written>``.

    Rename a recording or run in the way (a stale ``.partial`` of an interrupted run, an older
    run of the same name) to ``<name>.<time it was last written>``, and say so on stderr: nothing
    the runners do deletes a recording.
    """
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
    """
    Move a closed bag from ``partial`` to ``final``, its storage files renamed.

    Move a closed bag from ``partial`` to ``final``, its storage files renamed after ``final``
    (rosbags names them after the directory it wrote: a finished bag must not hold
    ``*.partial.mcap``) and metadata.yaml pointed at them. Refuses to overwrite ``final``.
    """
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
